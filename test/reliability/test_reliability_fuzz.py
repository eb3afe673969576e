"""Fuzzing (hypothesis) of the controller's message handlers and of parameter validation.

* The Supervisor's joint-state / ZMP / reference handlers and its tick, fed random event
  sequences (random floats including NaN, inf and huge values, random array lengths, random
  joint names): every command is finite and within the limits, the integrators stay finite,
  and each message is accepted or rejected exactly as an independent oracle of the documented
  rules says (length, then names, then finiteness, then range).
* ServoController.step on arbitrary finite inputs: the integrators never become non-finite and
  an unsaturated command is the law −K x itself.
* controller_config on random dicts: only ParameterError / LqDesignError ever
  escapes; an accepted config gives a stable design and finite, limited commands.

Reproducible by default: the gate (CI, ``scripts/test.sh``, a plain ``pytest``) runs each
property on the same derandomised examples every time (hypothesis ``derandomize=True``, 150
examples, no example database), so a red run is a change of the code, never the dice. An
exploratory run is separate and is not the gate: ``ZMP_FUZZ=explore`` draws fresh random
examples (``ZMP_FUZZ_EXAMPLES``, default 2000, per property) and prints the seed and a
``@reproduce_failure`` blob for what it finds; whatever it finds becomes a plain regression
test here (as the ones below), e.g.

    export ZMP_FUZZ=explore ZMP_FUZZ_EXAMPLES=5000
    python -m pytest -q -p no:cacheprovider test/reliability/test_reliability_fuzz.py
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.one_plane import OnePlane

from zmp_balance.config import controller_config, plant_config
from zmp_balance.config.schema import CONTROLLER, SCHEMA_BY_NAME, specs_for
from zmp_balance.control.controller import design_for
from zmp_balance.control.design import LqDesignError
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import RobotParameters
from zmp_balance.control.supervisor import MAX_JOINT_ANGLE, MAX_JOINT_RATE, Mode
from zmp_balance.errors import ParameterError

NAMES = ("ankle_pitch", "waist_pitch")
CONFIG = controller_config({})
DESIGN = design_for(CONFIG)
EXPLORE = os.environ.get("ZMP_FUZZ", "gate") == "explore"
EXAMPLES = int(os.environ.get("ZMP_FUZZ_EXAMPLES", "2000" if EXPLORE else "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=not EXPLORE,
                database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# Floats a sensor driver could put in a message: ordinary, huge, tiny, NaN, ±inf.
wild = st.one_of(
    st.floats(min_value=-2.0, max_value=2.0),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e200, 5e-324, 4.0, -4.0]),
)
joint_name = st.one_of(st.sampled_from([*NAMES, "hip_roll", "finger", ""]),
                       st.text(max_size=6))


@st.composite
def joint_state(draw):
    names = draw(st.lists(joint_name, max_size=5))
    if draw(st.booleans()):  # often a complete message, in any order, with extras
        names = draw(st.permutations([*NAMES, *draw(st.lists(st.sampled_from(
            ["hip_roll", "neck", "finger"]), max_size=2, unique=True))]))
    n = len(names)
    n_pos = n if draw(st.integers(0, 4)) else draw(st.integers(0, 6))
    n_vel = n if draw(st.integers(0, 4)) else draw(st.integers(0, 6))
    positions = draw(st.lists(wild, min_size=n_pos, max_size=n_pos))
    velocities = draw(st.lists(wild, min_size=n_vel, max_size=n_vel))
    return names, positions, velocities


def oracle(names, positions, velocities) -> str | None:
    """Why the documented rules reject a joint state (None: accepted), in their order."""
    if len(positions) != len(names) or len(velocities) != len(names):
        return "length_mismatch"
    if any(j not in names for j in NAMES):
        return "missing_joint"
    idx = [names.index(j) for j in NAMES]  # first occurrence, like list.index
    values = [positions[i] for i in idx] + [velocities[i] for i in idx]
    if not all(math.isfinite(x) for x in values):
        return "non_finite"
    if max(abs(values[0]), abs(values[1])) > MAX_JOINT_ANGLE or max(
            abs(values[2]), abs(values[3])) > MAX_JOINT_RATE:
        return "out_of_range"
    return None


event = st.one_of(
    st.tuples(st.just("state"), joint_state()),
    st.tuples(st.just("zmp"), wild),
    st.tuples(st.just("reference"), wild),
    st.tuples(st.just("tick"), st.floats(min_value=0.0, max_value=0.3)),
)


@FUZZ
@given(events=st.lists(event, min_size=1, max_size=60))
def test_supervisor_handlers_never_let_garbage_reach_the_command(events):
    sup = OnePlane(CONFIG, ServoController(DESIGN.K, CONFIG.sagittal.acceleration_limits))
    lim1, lim2 = CONFIG.sagittal.acceleration_limits
    low, high = sup.reference_bounds
    now = 0.0
    expected_rejections = dict.fromkeys(sup.counters.joint_state_rejected, 0)
    expected_zmp_rejected = expected_ref_rejected = 0
    for kind, payload in events:
        now += 0.001
        if kind == "state":
            reason = oracle(*payload)
            got = sup.on_joint_state(*payload, now)
            assert (None if got is None else got.value) == reason, payload
            if reason is not None:
                expected_rejections[reason] += 1
        elif kind == "zmp":
            got = sup.on_zmp(payload, now)
            assert (got is None) == math.isfinite(payload)
            expected_zmp_rejected += not math.isfinite(payload)
        elif kind == "reference":
            got = sup.on_reference(payload)
            assert (got is None) == math.isfinite(payload)
            expected_ref_rejected += not math.isfinite(payload)
            if sup.reference is not None:
                assert low <= sup.reference <= high
        else:
            v_before = sup.controller.v
            previous = sup.last_tick if math.isfinite(sup.last_tick) else now
            now += payload
            u = sup.tick(now)
            if u is None:
                assert sup.mode is Mode.WAITING
                continue
            assert all(math.isfinite(x) for x in u), u
            assert abs(u[0]) <= lim1 and abs(u[1]) <= lim2, u
            assert math.isfinite(sup.controller.z) and math.isfinite(sup.controller.v)
            # v = ∫θ2 dt moves by at most dt·|θ2| with an accepted θ2 (|θ2| <= MAX_JOINT_ANGLE).
            assert abs(sup.controller.v - v_before) <= (now - previous) * MAX_JOINT_ANGLE + 1e-12
    assert sup.counters.joint_state_rejected == expected_rejections
    assert sup.counters.zmp_rejected == expected_zmp_rejected
    assert sup.counters.reference_rejected == expected_ref_rejected
    assert sup.counters.unsafe_commands == 0


finite = st.one_of(st.floats(min_value=-10.0, max_value=10.0),
                   st.floats(allow_nan=False, allow_infinity=False))


@FUZZ
@given(inputs=st.lists(st.tuples(finite, finite, finite, finite, finite, finite,
                                 st.floats(min_value=0.0, max_value=0.05)), min_size=1,
                       max_size=20))
def test_servo_step_never_poisons_its_integrators(inputs):
    servo = ServoController(DESIGN.K, CONFIG.sagittal.acceleration_limits)
    lim1, lim2 = CONFIG.sagittal.acceleration_limits
    for t1, t2, w1, w2, p, p_ref, dt in inputs:
        z, v = servo.z, servo.v
        out = servo.step(t1, t2, w1, w2, p, p_ref, dt)
        assert math.isfinite(servo.z) and math.isfinite(servo.v)
        if math.isfinite(out.u1) and math.isfinite(out.u2):
            assert abs(out.u1) <= lim1 and abs(out.u2) <= lim2
        else:
            assert out.saturated  # the supervisor's last check then replaces it
        if not out.saturated:
            assert (out.u1, out.u2) == pytest.approx(
                servo.law(t1, t2, w1, w2, servo.z, servo.v), rel=1e-12, abs=1e-12)
        if not out.integrating:
            assert (servo.z, servo.v) == (z, v)


def test_an_overflowing_law_does_not_move_the_integrators():
    """A regression case the fuzzer found: θ1 = 1e308, θ2 = −1e308 make −K x = inf − inf =
    NaN, which compared False against the limits, so the integrators took v += dt·θ2."""
    servo = ServoController(DESIGN.K, CONFIG.sagittal.acceleration_limits)
    out = servo.step(1e308, -1e308, 0.0, 0.0, 0.0, 0.0, 0.002)
    assert (servo.z, servo.v) == (0.0, 0.0) and not out.integrating and out.saturated


def test_one_huge_joint_angle_does_not_pin_the_command_at_its_limit():
    """A regression case: θ2 = 1e200 once gave v = 2e197, so u sat at its limits for good."""
    sup = OnePlane(CONFIG, ServoController(DESIGN.K, CONFIG.sagittal.acceleration_limits))
    sup.on_joint_state(list(NAMES), [0.0, 0.0], [0.0, 0.0], 0.0)
    sup.on_zmp(0.0, 0.0)
    sup.tick(0.0)
    assert sup.on_joint_state(list(NAMES), [0.0, 1e200], [0.0, 0.0], 0.002).value == \
        "out_of_range"
    t = 0.002
    for _ in range(50):
        sup.on_joint_state(list(NAMES), [0.0, 0.0], [0.0, 0.0], t)
        sup.on_zmp(0.0, t)
        u = sup.tick(t)
        t += 0.002
    assert u == (0.0, 0.0) and sup.controller.v == 0.0


# -- parameter validation ------------------------------------------------------------------


def _value_for(kind: str):
    number = st.one_of(st.floats(min_value=-5.0, max_value=2000.0),
                       st.floats(allow_nan=True, allow_infinity=True),
                       st.integers(-3, 3))
    weight_list = st.lists(st.one_of(st.floats(min_value=-0.5, max_value=1e4),
                                     st.sampled_from([0.0, math.nan, math.inf, 1e300])),
                           min_size=0, max_size=37)
    junk = st.one_of(st.none(), st.text(max_size=5), st.booleans(),
                     st.lists(st.text(max_size=3), max_size=3))
    by_kind = {
        "double": number,
        "integer": st.integers(-5, 5),
        "bool": st.booleans(),
        "string": st.one_of(st.sampled_from(["discrete", "continuous", "timer", "on_state",
                                             ""]), st.text(max_size=8)),
        "double_array": weight_list,
        "string_array": st.lists(st.sampled_from([*NAMES, "", "x"]), max_size=3),
        "integer_array": st.lists(st.integers(-2, 4), max_size=3),
    }
    return st.one_of(by_kind[kind], junk) if kind != "double_array" else st.one_of(
        by_kind[kind], junk, st.lists(st.lists(number, max_size=3), max_size=3))


CONTROLLER_SPECS = specs_for(CONTROLLER)
parameter_dict = st.dictionaries(
    st.one_of(st.sampled_from([s.name for s in CONTROLLER_SPECS]),
              st.sampled_from(["weights.Wx", "robot.mass", "rate"])),
    st.none(), max_size=6).flatmap(lambda keys: st.fixed_dictionaries({
        k: _value_for(SCHEMA_BY_NAME[k].kind) if k in SCHEMA_BY_NAME else st.floats()
        for k in keys}))


@FUZZ
@given(values=parameter_dict, seed=st.integers(0, 2**16))
def test_controller_parameters_raise_only_parameter_errors_and_any_accepted_set_works(values,
                                                                                      seed):
    try:
        config = controller_config(values)
    except ParameterError as error:
        text = str(error)
        assert "\n" not in text and text.startswith(f"parameter '{error.name}' = ")
        return
    try:
        design = design_for(config)
    except (LqDesignError, ParameterError) as error:
        assert "\n" not in str(error)
        return
    assert design.is_stable and np.all(np.isfinite(design.K))
    servo = ServoController(design.K, config.sagittal.acceleration_limits)
    sup = OnePlane(config, servo)
    rng = np.random.default_rng(seed)
    lim1, lim2 = config.sagittal.acceleration_limits
    dt = 1.0 / config.control_rate_hz
    names = list(config.joint_names)
    for k in range(50):
        t = k * dt
        pos, vel = rng.normal(0.0, 0.3, 2), rng.normal(0.0, 2.0, 2)
        sup.on_joint_state(names, pos.tolist(), vel.tolist(), t)
        sup.on_zmp(float(rng.normal(0.05, 0.1)), t)
        u = sup.tick(t)
        assert u is not None and all(math.isfinite(x) for x in u)
        assert abs(u[0]) <= lim1 and abs(u[1]) <= lim2


# -- regression: parameters out of scale (found by the parameter fuzz above) -----------------
# Every value below is a valid positive finite number, and each overflows double precision
# (largest finite 1.8e308) somewhere in eq. (7) or eq. (11)-(12), by hand:
OUT_OF_SCALE = [
    # The fuzzer's find: D's m1 l1² = 30 · 1e308 = inf (traceback and exit 1 before).
    ("robot.l1", 1e154, ("robot.l1",), "two-mass model of eq. (7)"),
    # D finite (d1 ≈ -1.4e200), but W d1² = 1e3 · 2e400 = inf in R = Dᵀ W D + R̃.
    ("robot.l1", 1e100, ("robot.l1",), "cost Q, R, S of eq. (11)"),
    # (l1 + l2)² = 1e400 (Python's ** raised OverflowError here).
    ("robot.l2", 1e200, ("robot.l2",), "two-mass model of eq. (7)"),
    # Huge masses: m2 (l1 + l2)² = 2.25e308 = inf.
    ("robot.m2", 1e308, ("robot.m2",), "two-mass model of eq. (7)"),
    # Tiny g: (m g) = 70 · 5e-324 rounds to 3.5e-322 and d1 = -112.5 / 3.5e-322 = -inf.
    ("robot.g", 5e-324, ("robot.g",), "two-mass model of eq. (7)"),
    # Tiny g, model finite (d1 ≈ -1.6e300), but W d1² = inf (an eigvalsh LinAlgError before).
    ("robot.g", 1e-300, ("robot.g",), "cost Q, R, S of eq. (11)"),
    # A period of 1e300 s: the ZOH of the double integrators (dt², dt³ in Bd, Qd) = inf.
    ("control_rate_hz", 1e-300, ("control_rate_hz",), "sampled cost"),
    # Q̃ = 1e300 I: integrated over one period, the sampled cost overflows.
    ("weights.Q_tilde", [1e300] * 6, ("weights.Q_tilde",), "sampled cost"),
]


def _shape_of_the_line(error: ParameterError, names: tuple[str, ...]) -> None:
    text = str(error)
    assert "\n" not in text and error.name in names, text
    assert text.startswith(f"parameter '{error.name}' = "), text
    assert "out of scale" in text and "the default is" in text, text


@pytest.mark.parametrize(("name", "value", "names", "where"), OUT_OF_SCALE,
                         ids=[f"{n}={v if not isinstance(v, list) else v[0]:g}"
                              for n, v, _, _ in OUT_OF_SCALE])
def test_a_parameter_that_overflows_the_model_or_design_is_a_parameter_error(name, value,
                                                                            names, where):
    """Out of scale is a ParameterError naming the parameter, never a ValueError,
    LinAlgError or OverflowError (which the nodes turned into a traceback and exit 1)."""
    with pytest.raises(ParameterError) as caught:
        design_for(controller_config({name: value}))
    _shape_of_the_line(caught.value, names)
    assert where in str(caught.value)


def test_huge_masses_together_name_a_mass():
    """m1 = m2 = 1e308: m1 + m2 = inf (C1 = inf/inf = NaN); either mass alone put back to its
    default gives a finite model? Only m2: with m2 = 40, m g = 9.8e309 = inf and D = 0, but
    with m1 = 30, m2 (l1 + l2)² = inf still. So robot.m2 is named."""
    with pytest.raises(ParameterError) as caught:
        RobotParameters(m1=1e308, m2=1e308)
    _shape_of_the_line(caught.value, ("robot.m2",))


def test_the_model_check_is_where_robot_parameters_are_built():
    """The plant's config (which builds no LQ design) refuses a model overflow too."""
    with pytest.raises(ParameterError, match=r"^parameter 'robot\.l1' = 1e\+154: out of scale"):
        plant_config({"robot.l1": 1e154})


def test_extreme_but_representable_robots_still_design():
    """The check refuses only what overflows: these extremes give finite stable designs."""
    for values in ({"robot.l1": 1e-300}, {"robot.m1": 1e308}, {"robot.g": 1e300},
                   {"robot.m1": 5e-324}):
        design = design_for(controller_config(values))
        assert design.is_stable and np.all(np.isfinite(design.K)), values


def test_zmp_analysis_gives_the_one_line_and_status_2(tmp_path, capsys):
    from zmp_balance.analysis.cli import main

    params = tmp_path / "huge.yaml"
    params.write_text("controller:\n  ros__parameters:\n    robot:\n      l1: 1.0e+154\n")
    # --params goes through the schema; --l1 meets the CLI's own physical bound first.
    for command, message in (
            (["design", "--params", str(params)], "parameter 'robot.l1' = 1e+154: out of scale"),
            (["zeros", "--model", "two-mass", "--l1", "1e154"],
             "argument --l1: '1e154' is above the bound 100 m")):
        assert main(command) == 2, command
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, err
        assert message in err, err
