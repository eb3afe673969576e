"""Bad parameters: at start the real process exits non-zero with one line naming the parameter,
value and rule (no traceback); at run time SetParameters refuses them with the reason and the
running gain stays. Plus why eq. (12)'s check (Q − S R⁻¹ Sᵀ ≥ 0) cannot fire after the earlier
checks."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from hypothesis import given, settings
from hypothesis import strategies as st
from ros_harness import diagnostic_values, parse_gain, tail

from zmp_balance.config import controller_config
from zmp_balance.control.design import (
    LqDesignError,
    LqWeights,
    augment_servo,
    existence_min_eigenvalue,
    lq_servo,
    output_weighted_cost,
    two_mass_servo_design,
)
from zmp_balance.control.model import RobotParameters, two_mass_model

domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer


INDEFINITE_Q = np.eye(6)
INDEFINITE_Q[0, 1] = INDEFINITE_Q[1, 0] = 2.0  # eigenvalues 3, -1, 1, 1, 1, 1
NON_SYMMETRIC_R = [1.0, 0.5, 0.0, 1.0]

# (node, parameter, value, text the one line must contain besides the name). Values as YAML
# writes them; each case runs as its own process with a parameter file (or -p, see below).
START_CASES = [
    ("controller", "robot.m1", 0.0, "must be > 0 (a mass in kg)"),
    ("controller", "robot.m2", -40.0, "must be > 0 (a mass in kg)"),
    ("controller", "robot.l1", 0.0, "must be > 0 (a length in m)"),
    ("controller", "robot.l2", -0.5, "must be >= 0 (a length in m)"),
    ("controller", "robot.l2", 0.0, "right-half-plane zero"),
    ("controller", "robot.g", 0.0, "must be > 0"),
    ("controller", "robot.m1", math.nan, "must be a finite number"),
    ("controller", "weights.W", math.inf, "must be a finite number"),
    ("controller", "weights.W", -1.0, "must be >= 0"),
    ("controller", "weights.Q_tilde", [1.0, 1.0, 0.01, 0.01, 5000.0], "must have 6 (diagonal)"),
    ("controller", "weights.Q_tilde", INDEFINITE_Q.ravel().tolist(), "positive semidefinite"),
    ("controller", "weights.Q_tilde", [1.0, -1.0, 0.01, 0.01, 5000.0, 1.0],
     "positive semidefinite"),
    ("controller", "weights.Q_tilde", [1.0, math.nan, 0.01, 0.01, 5000.0, 1.0],
     "every element must be finite"),
    ("controller", "weights.R_tilde", [1.0, 0.01, 1.0], "must have 2 (diagonal) or 4"),
    ("controller", "weights.R_tilde", NON_SYMMETRIC_R, "must be symmetric"),
    ("controller", "weights.R_tilde", [-1.0, 0.01], "positive semidefinite"),
    # R̃ = 0 is a valid PSD weight, but R = DᵀWD + R̃ (rank 1) is then singular: the design
    # refuses it; the line names R̃ and the rule of eq. (12).
    ("controller", "weights.R_tilde", [0.0, 0.0],
     "R = D^T W D + R_tilde must be positive definite"),
    ("controller", "control_rate_hz", 0.0, "must be > 0"),
    ("controller", "control_rate_hz", -500.0, "must be > 0"),
    ("controller", "control_rate_hz", 1e9, "must be <= 2000 Hz: a rclpy control loop"),
    ("controller", "diagnostics_rate_hz", 1e6, "must be <= 50 Hz"),
    ("controller", "diagnostics_rate_hz", 0.0, "must be > 0"),
    ("controller", "state_timeout", 0.0, "must be > 0"),
    ("controller", "resume_blend_time", -0.1, "must be >= 0"),
    ("controller", "acceleration_limits", [10.0, 0.0], "every limit must be > 0"),
    ("controller", "support_interval", [0.2, -0.05], "low < high"),
    ("controller", "weights.Wx", 1.0, "unknown parameter (did you mean 'weights.W'?)"),
    # Valid numbers that overflow eq. (7) or the design in double precision (found by the
    # parameter fuzz of test_reliability_fuzz.py: a traceback and exit 1 before).
    ("controller", "robot.l1", 1e154, "out of scale: the two-mass model of eq. (7)"),
    ("controller", "robot.m2", 1e308, "out of scale: the two-mass model of eq. (7)"),
    ("controller", "robot.g", 1e-300, "out of scale: the cost Q, R, S of eq. (11)"),
    ("controller", "control_rate_hz", 1e-300, "out of scale: the sampled cost"),
    ("plant_simulator", "robot.l1", 1e154, "out of scale: the two-mass model of eq. (7)"),
    ("controller", "gains", 1.0, "unknown parameter"),
    ("plant_simulator", "robot.m1", 0.0, "must be > 0 (a mass in kg)"),
    ("plant_simulator", "robot.l1", -1.0, "must be > 0 (a length in m)"),
    ("plant_simulator", "robot.l2", 0.0, "right-half-plane zero"),
    ("plant_simulator", "robot.g", math.nan, "must be a finite number"),
    ("plant_simulator", "physics_rate_hz", 0.0, "must be > 0"),
    ("plant_simulator", "publish_rate_hz", -1.0, "must be > 0"),
    ("plant_simulator", "physics_rate_hz", 1e9, "must be <= 10000 Hz"),
    ("plant_simulator", "publish_rate_hz", 5000.0, "must be <= 2000 Hz"),
    ("plant_simulator", "command_timeout", 0.0, "must be > 0"),
    ("plant_simulator", "acceleration_limits", [10.0, 30.0, 5.0], "must have 2 elements"),
    ("plant_simulator", "initial_state", [0.9, 0.0, 0.0, 0.0], "within joint_position_limits"),
    ("plant_simulator", "noise.zmp_std", -0.01, "must be >= 0"),
    ("plant_simulator", "physics_rate", 1000.0,
     "unknown parameter (did you mean 'physics_rate_hz'?)"),
    ("setpoint", "rate_hz", 1e5, "must be <= 1000 Hz"),
    # Command interfaces (docs/command_interfaces.md).
    ("controller", "command_interface", "torque", "must be one of acceleration, velocity, "
                                                  "position"),
    ("plant_simulator", "command_interface", "effort", "must be one of acceleration, velocity"),
    ("controller", "velocity_limits", [2.0, 0.0], "every limit must be > 0"),
    ("controller", "setpoint_leak_time_constant", 0.0, "must be > 0 s (.inf: no leak)"),
    ("controller", "joint_position_limits", [0.5, -0.5, -1.5, 1.5], "min < max"),
    ("plant_simulator", "servo.bandwidth_hz", [20.0, -1.0], "every bandwidth must be > 0 Hz"),
]
# These go in with -p instead of a file (both paths must give the same one line).
BY_COMMAND_LINE = {("controller", "robot.m1", "nan"), ("controller", "state_timeout", "0.0"),
                   ("controller", "control_rate_hz", "1e9"),
                   ("plant_simulator", "physics_rate_hz", "0.0"),
                   ("controller", "robot.l1", "1e+154")}  # as -p robot.l1:=1e+154


def _shown(value) -> str:
    """How the one-line message shows the value (repr of the float or list)."""
    return repr(value)


def _case_id(case) -> str:
    node, name, value, _ = case
    return f"{node}-{name}={str(value)[:24]}"


@pytest.fixture(scope="module")
def start_results(domain_id, tmp_path_factory):
    """Every START_CASES process, run 6 at a time; {case id: (status, stderr, stdout)}."""
    logs = tmp_path_factory.mktemp("bad_starts")
    nodes = ros_harness.Launcher(domain_id, logs)
    results = {}
    pending = list(START_CASES)
    try:
        while pending:
            batch, pending = pending[:6], pending[6:]
            running = []
            for case in batch:
                node, name, value, _ = case
                if (node, name, str(value)) in BY_COMMAND_LINE:
                    text = "nan" if isinstance(value, float) and math.isnan(value) else value
                    process = nodes.start(node, "-p", f"{name}:={text}", params_file=None,
                                          expect_failure=True)
                else:
                    process = nodes.start(node, params_file=None, expect_failure=True,
                                          parameters={name: value})
                running.append((case, process))
            for case, process in running:
                status = nodes.wait_exit(process, timeout=60.0)
                results[_case_id(case)] = (status, process.stderr, process.stdout)
    finally:
        nodes.shutdown(check=False)
    return results


@pytest.mark.dds
@pytest.mark.parametrize("case", START_CASES, ids=_case_id)
def test_a_bad_start_parameter_stops_the_process_with_one_line(case, start_results):
    node, name, value, rule = case
    status, stderr, stdout = start_results[_case_id(case)]
    assert status == 2, (status, tail(stderr))
    assert "Traceback" not in stderr + stdout
    lines = [line for line in (stderr + stdout).splitlines() if line.strip()]
    assert len(lines) == 1, lines
    line = lines[0]
    assert "[FATAL]" in line and f"[{node}]" in line, line
    assert f"parameter '{name}' = " in line, line
    shown = _shown(value)
    if isinstance(value, float) and math.isnan(value):
        shown = "nan"
    assert f"parameter '{name}' = {shown[:60]}" in line, line  # long values are cut
    assert rule in line, line


@pytest.mark.dds
def test_l2_zero_message_explains_the_non_minimum_phase_model(start_results):
    _, stderr, _ = start_results[_case_id(("controller", "robot.l2", 0.0, ""))]
    for words in ("one-mass pendulum", "right-half-plane zero", "undershoot", "waterbed",
                  "allow_l2_zero: true"):
        assert words in stderr, stderr


@pytest.mark.dds
def test_l2_zero_with_allow_l2_zero_starts_both_nodes(launcher):
    overrides = {"robot.l2": 0.0, "allow_l2_zero": True}
    started = [launcher.start(node, params_file=None, parameters=overrides)
               for node in ("controller", "plant_simulator")]
    deadline = time.monotonic() + 30.0
    for process in started:
        word = "LQ servo" if process.node == "controller" else "simulating"
        while word not in process.stderr:
            assert process.running, tail(process.stderr)
            assert time.monotonic() < deadline, tail(process.stderr)
            time.sleep(0.1)
    # teardown: both stopped with SIGINT, exit 0, no traceback


# -- run time --------------------------------------------------------------------------------

# (values, name the reason must contain, fragments of which one must be in the reason). Our
# rules run in the node's callback; rclpy checks the declared type, read-only flag and range
# (the SCHEMA's min_value) first and then says "Parameter X out of range Min: ..., value: V".
RANGE = "out of range Min: 0.0"
RUNTIME_CASES = [
    ({"robot.m1": 0.0}, "robot.m1", ("must be > 0",)),
    ({"robot.l2": 0.0}, "robot.l2", ("right-half-plane zero",)),
    ({"robot.l2": -0.5}, "robot.l2", ("must be >= 0", RANGE)),
    ({"robot.g": math.nan}, "robot.g", ("must be a finite number", RANGE)),
    ({"weights.W": -1.0}, "weights.W", ("must be >= 0", RANGE)),
    ({"weights.W": math.inf}, "weights.W", ("must be a finite number",)),
    ({"weights.Q_tilde": [1.0, 1.0, 0.01, 0.01, 5000.0]}, "weights.Q_tilde", ("must have 6",)),
    ({"weights.Q_tilde": INDEFINITE_Q.ravel().tolist()}, "weights.Q_tilde",
     ("positive semidefinite",)),
    ({"weights.R_tilde": NON_SYMMETRIC_R}, "weights.R_tilde", ("must be symmetric",)),
    ({"weights.R_tilde": [0.0, 0.0]}, "weights.R_tilde", ("must be positive definite",)),
    ({"weights.R_tilde": [1.0, 0.01, 1.0]}, "weights.R_tilde", ("must have 2",)),
    ({"state_timeout": 0.0}, "state_timeout", ("must be > 0",)),
    ({"acceleration_limits": [0.0, 30.0]}, "acceleration_limits", ("every limit must be > 0",)),
    ({"resume_blend_time": -0.1}, "resume_blend_time", ("must be >= 0", RANGE)),
    ({"support_interval": [0.2, -0.05]}, "support_interval", ("low < high",)),
    ({"reference_margin": 0.2}, "reference_margin", ("non-empty interval",)),
    ({"control_rate_hz": 1000.0}, "", ("read-only",)),
    ({"loop_mode": "on_state"}, "", ("read-only",)),
    ({"joint_names": ["a", "b"]}, "", ("read-only",)),
    ({"weights.W": "heavy"}, "", ("type",)),
]


@pytest.mark.dds
def test_runtime_updates_obey_the_same_rules_and_keep_the_gain(launcher, observer):
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    controller = launcher.start("controller")
    live = [controller]
    first = diagnostic_values(diagnostics.wait_for(processes=live)[0][1])
    k0 = parse_gain(first["gain_K"])
    failures = []
    for values, name, rules in RUNTIME_CASES:
        result = observer.set_parameters("controller", values, processes=live)[0]
        if (result.successful or name not in result.reason
                or not any(rule in result.reason for rule in rules)):
            failures.append((values, result.successful, result.reason))
    assert not failures, failures
    # The refused values were not applied: parameters and the running gain are the old ones.
    current = observer.get_parameters("controller", ["robot.m1", "weights.W", "state_timeout"],
                                      processes=live)
    assert current == {"robot.m1": 30.0, "weights.W": 1000.0, "state_timeout": 0.1}
    diagnostics.clear()
    after = diagnostic_values(diagnostics.wait_for(processes=live)[0][1])
    assert after["gain_updates"] == "0" and parse_gain(after["gain_K"]) == k0
    # Not vacuous: a valid update in the same way is applied and re-designs K. SetParameters
    # applies its list one by one, so the override goes first (each step is then valid).
    results = observer.set_parameters("controller", {"allow_l2_zero": True, "robot.l2": 0.0},
                                      processes=live)
    assert all(r.successful for r in results), [r.reason for r in results]
    updated = diagnostics.wait_for(
        lambda items: diagnostic_values(items[-1][1]).get("gain_updates") == "2",
        processes=live, what="the re-designed gain")
    k1 = np.array(parse_gain(diagnostic_values(updated[-1][1])["gain_K"]))
    one_mass = controller_config({"robot.l2": 0.0, "allow_l2_zero": True})
    plane = one_mass.sagittal
    assert np.allclose(k1, two_mass_servo_design(plane.robot, plane.weights, 500.0).K,
                       rtol=1e-6)
    assert "Traceback" not in controller.stderr


@pytest.mark.dds
def test_plant_runtime_push_impulse_is_checked(launcher, observer):
    plant = launcher.start("plant_simulator")
    live = [plant]
    for value, rule in (([math.nan, 0.0], "every element must be finite"),
                        ([0.1, 0.0, 0.0], "must have 2 elements")):
        result = observer.set_parameters("plant_simulator", {"push.impulse": value},
                                         processes=live)[0]
        assert not result.successful and "push.impulse" in result.reason, result.reason
        assert rule in result.reason, result.reason
    for name, value in (("physics_rate_hz", 10.0), ("robot.m1", 1.0)):
        result = observer.set_parameters("plant_simulator", {name: value}, processes=live)[0]
        assert not result.successful and "read-only" in result.reason, result.reason
    result = observer.set_parameters("plant_simulator", {"push.impulse": [0.15, 0.0]},
                                     processes=live)[0]
    assert result.successful, result.reason
    assert observer.get_parameters("plant_simulator", ["push.impulse"], processes=live) == {
        "push.impulse": [0.15, 0.0]}


# -- eq. (12): what can reach the Q − S R⁻¹ Sᵀ ≥ 0 check ---------------------------------------

SERVO = augment_servo(two_mass_model(RobotParameters()), angle_index=1)


@st.composite
def psd(draw, n: int, rank_max: int | None = None):
    """A random symmetric PSD n×n matrix L Lᵀ (rank <= rank_max), scaled over decades."""
    rank = draw(st.integers(0, rank_max if rank_max is not None else n))
    entries = draw(st.lists(st.floats(-3.0, 3.0), min_size=n * rank, max_size=n * rank))
    factor = np.array(entries).reshape(n, rank) if rank else np.zeros((n, 0))
    scale = 10.0 ** draw(st.integers(-3, 4))
    return scale * factor @ factor.T


@settings(max_examples=200, deadline=None, derandomize=True)  # the same 200 cases every run
@given(q=psd(6), r=psd(2), w=st.floats(0.0, 1e5))
def test_eq12_holds_whenever_the_earlier_checks_pass(q, r, w):
    """Every (W ≥ 0, Q̃ ≥ 0, R̃ ≥ 0) the parameter checks accept gives Q − S R⁻¹ Sᵀ ≥ 0 once
    R > 0, because [[Q, S], [Sᵀ, R]] = [C D]ᵀ W [C D] + diag(Q̃, R̃) ≥ 0 and the Schur complement
    of a PSD block matrix over a definite block is PSD. So the eq. (12) check is defence in
    depth: no parameter file reaches it; the R > 0 check (or the weight checks) fire first."""
    q = 0.5 * (q + q.T)
    r = 0.5 * (r + r.T)
    weights = LqWeights(W=w, Q_tilde=q.ravel().tolist(), R_tilde=r.ravel().tolist())
    try:
        Q, R, S = output_weighted_cost(SERVO, weights)
    except LqDesignError as error:
        assert "R = D^T W D + R_tilde must be positive definite" in str(error)
        return
    scale = max(1.0, float(np.max(np.abs(Q))))
    assert existence_min_eigenvalue(Q, R, S) >= -1e-9 * scale


def test_eq12_check_fires_when_a_weight_bypasses_validation():
    """Only code that builds an LqWeights around the checks (here object.__setattr__) reaches
    eq. (12)'s check; it then refuses with the rule instead of designing from a bad cost."""
    weights = LqWeights()
    bad = np.diag([-1e6, 1.0, 0.01, 0.01, 5000.0, 1.0])
    object.__setattr__(weights, "Q_tilde", bad)
    with pytest.raises(LqDesignError, match=r"Q - S R\^-1 S\^T must be positive semidefinite"):
        lq_servo(SERVO, weights)


def test_a_singular_r_tilde_is_accepted_when_r_is_definite():
    """R̃ = diag[0, 0.01] is PSD; R = DᵀWD + R̃ is definite because D has an ankle entry. The
    design then exists (eq. 12 holds by the argument above) and is stable."""
    config = controller_config({"weights.R_tilde": [0.0, 0.01]})
    design = two_mass_servo_design(config.sagittal.robot, config.sagittal.weights, 500.0)
    assert design.is_stable and design.existence_min_eig >= -1e-9
