"""The nodes as real processes over DDS: closed-loop step, gains from files and at run time,
namespaces, pushes, bad start parameters, clean SIGINT exits ."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import ALTERNATE_CONFIG, CONFIG, diagnostic_values, parse_gain, point, stamp
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger

from zmp_balance.config import controller_config
from zmp_balance.config.files import load_parameter_file
from zmp_balance.control.design import two_mass_servo_design

pytestmark = [pytest.mark.dds, pytest.mark.slow]
# The harness's fixtures, bound here so pytest finds them (see test/ros_harness.py).
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

STEP = 0.1
LIMITS = (10.0, 30.0)  # acceleration_limits of config/zmp_balance.yaml


def expected_gain(path, **overrides) -> np.ndarray:
    """K the core design gives for the controller section of ``path`` (+ overrides)."""
    values = load_parameter_file(path, "controller")
    values.update(overrides)
    config = controller_config(values)
    return two_mass_servo_design(config.sagittal.robot, config.sagittal.weights,
                                 config.control_rate_hz).K


def test_closed_loop_tracks_a_step_from_the_setpoint_node(launcher, observer):
    zmp = observer.collect(PointStamped, "zmp/measured")
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    references = observer.collect(PointStamped, "zmp/reference")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    plant = launcher.start("plant_simulator")
    controller = launcher.start("controller")
    live = [plant, controller]
    commands.wait_for(count=20, processes=live, what="the loop to be live")
    start = zmp.wait_for(count=20, processes=live)[-1][1].point.x
    assert abs(start) < 1e-3, "the loop must start from the upright rest"

    setpoint_started = time.time()  # the stamps below are this host's system clock
    setpoint = launcher.start("setpoint")  # config: profile constant, value 0.1
    first_reference = references.wait_for(processes=[*live, setpoint])[0][1]
    assert first_reference.point.x == pytest.approx(STEP)

    # Times are the header stamps (plant and setpoint share this host's clock), so a late
    # discovery between the observer and a node does not shift them. The step starts when the
    # loop starts moving the ZMP (the controller got the reference): the first sample 0.1 %
    # of the step away from the start (the plant is noise-free: at rest the ZMP is exactly 0).
    def moved_at(items) -> float | None:
        return next((stamp(m) for _, m in items if abs(m.point.x - start) > 1e-3 * STEP), None)

    def done(items) -> bool:
        t_move = moved_at(items)
        return t_move is not None and stamp(items[-1][1]) > t_move + 4.5

    items = zmp.wait_for(done, timeout=20.0, processes=live, what="4.5 s after the step")
    t_move = moved_at(items)
    # The setpoint caused it. (The observer may discover the setpoint after the controller
    # did: the first reference it sees can be a later one, so compare with the start.)
    assert setpoint_started <= t_move
    window = [m.point.x for _, m in items if t_move + 4.0 <= stamp(m) <= t_move + 4.5]
    assert len(window) > 100  # ~1 kHz: the samples are there, not a stale single value
    error = max(abs(x - STEP) for x in window)
    assert error < 0.02 * STEP, f"ZMP error {error:.4g} m 4 s after the step"

    for msg in commands.messages():  # every published command finite and within the limits
        u = list(msg.data)
        assert len(u) == 2 and all(math.isfinite(x) for x in u)
        assert abs(u[0]) <= LIMITS[0] and abs(u[1]) <= LIMITS[1]
    diagnostics.wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                         == "active", processes=live)
    values = diagnostic_values(diagnostics.latest())
    assert values["unsafe_commands"] == "0" and values["rejected_messages"] == "0"
    assert float(values["reference"]) == pytest.approx(STEP)
    assert 350.0 < float(values["loop_rate_hz"]) < 650.0  # 500 Hz, loosely (shared CPU)


def test_a_different_parameter_file_gives_a_different_gain(launcher, observer):
    default = observer.collect(DiagnosticArray, "/paper/diagnostics")
    alternate = observer.collect(DiagnosticArray, "/alternate/diagnostics")
    a = launcher.start("controller", namespace="/paper")
    b = launcher.start("controller", namespace="/alternate", params_file=ALTERNATE_CONFIG)
    k_default = np.array(parse_gain(diagnostic_values(
        default.wait_for(processes=[a, b])[0][1])["gain_K"]))
    k_alternate = np.array(parse_gain(diagnostic_values(
        alternate.wait_for(processes=[a, b])[0][1])["gain_K"]))
    assert np.allclose(k_default, expected_gain(CONFIG), rtol=1e-6)
    assert np.allclose(k_alternate, expected_gain(ALTERNATE_CONFIG), rtol=1e-6)
    assert np.max(np.abs(k_default - k_alternate)) > 1.0
    assert diagnostic_values(default.latest())["watchdog"] == "waiting"  # no plant: no data


def test_runtime_parameter_update_redesigns_and_an_invalid_one_is_refused(launcher, observer):
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    controller = launcher.start("controller")
    live = [controller]
    k0 = parse_gain(diagnostic_values(diagnostics.wait_for(processes=live)[0][1])["gain_K"])
    # Discovery done both ways before "no command" can mean the controller sent none.
    observer.wait_for_match(commands, processes=live)

    results = observer.set_parameters("controller", {"weights.W": 2000.0}, processes=live)
    assert results[0].successful, results[0].reason
    updated = diagnostics.wait_for(
        lambda items: diagnostic_values(items[-1][1]).get("gain_updates") == "1",
        processes=live, what="the re-designed gain")
    k1 = np.array(parse_gain(diagnostic_values(updated[-1][1])["gain_K"]))
    assert np.allclose(k1, expected_gain(CONFIG, **{"weights.W": 2000.0}), rtol=1e-6)
    assert not np.allclose(k1, k0, rtol=1e-3)

    refused = {
        "weights.Q_tilde": ([1.0, -1.0, 0.01, 0.01, 5000.0, 1.0], "positive semidefinite"),
        "weights.R_tilde": ([0.0, 0.0], "positive definite"),  # R = D'WD singular
        "robot.l2": (0.0, "one-mass"),
        "control_rate_hz": (1000.0, "read-only"),
    }
    for name, (value, rule) in refused.items():
        result = observer.set_parameters("controller", {name: value}, processes=live)[0]
        assert not result.successful, name
        assert rule in result.reason, (name, result.reason)
        if name != "control_rate_hz":
            assert name in result.reason, result.reason

    current = observer.get_parameters("controller", ["weights.W", "weights.R_tilde",
                                                     "robot.l2"], processes=live)
    assert current["weights.W"] == 2000.0
    assert list(current["weights.R_tilde"]) == [1.0, 0.01]
    assert current["robot.l2"] == 0.5
    diagnostics.clear()
    after = diagnostic_values(diagnostics.wait_for(processes=live)[0][1])
    assert after["gain_updates"] == "1"
    assert np.allclose(parse_gain(after["gain_K"]), k1, rtol=0, atol=0)
    # Matched since k0 (seconds of redesigns, refusals, diagnostics): no joint state or ZMP
    # yet, so the controller published nothing.
    assert commands.subscription.get_publisher_count() == 1
    assert commands.count == 0


def test_two_robots_in_two_namespaces_do_not_talk_to_each_other(launcher, observer):
    targets = {"/robot_a": 0.1, "/robot_b": 0.05}
    # robot_b runs in loop_mode on_state (a command per joint state, so its design rate is the
    # plant's publish rate); both at 250 Hz: four nodes share two cores.
    extra = {"/robot_a": {"control_rate_hz": 250.0},
             "/robot_b": {"control_rate_hz": 250.0, "loop_mode": "on_state"}}
    zmp, commands, processes = {}, {}, []
    for ns in targets:
        zmp[ns] = observer.collect(PointStamped, f"{ns}/zmp/measured")
        commands[ns] = observer.collect(Float64MultiArray, f"{ns}/joint_acceleration_command")
        processes.append(launcher.start("plant_simulator", namespace=ns,
                                        parameters={"publish_rate_hz": 250.0}))
        processes.append(launcher.start("controller", namespace=ns, parameters=extra[ns]))
    for ns in targets:
        commands[ns].wait_for(count=10, processes=processes, what=f"{ns} loop live")
    publishers = {}
    for ns in targets:
        publishers[ns] = observer.publisher(PointStamped, f"{ns}/zmp/reference")
        observer.wait_for_subscribers(f"{ns}/zmp/reference", processes=processes)
    t_ref = time.monotonic()
    timer = observer.node.create_timer(
        0.1, lambda: [publishers[ns].publish(point(x)) for ns, x in targets.items()])
    try:
        for ns in targets:
            zmp[ns].wait_for(lambda items: items[-1][0] > t_ref + 5.5, timeout=15.0,
                             processes=processes, what=f"{ns} 5.5 s after the reference")
    finally:
        observer.node.destroy_timer(timer)
    for ns, target in targets.items():
        window = [m.point.x for t, m in zmp[ns].items() if t > t_ref + 5.0]
        assert window and max(abs(x - target) for x in window) < 0.02 * STEP, (ns, window[-1])
    names = observer.topic_names()
    assert "/joint_states" not in names and "/joint_acceleration_command" not in names
    for ns in targets:
        # One publisher and one subscriber per robot topic: nobody listens across namespaces.
        assert observer.node.count_publishers(f"{ns}/joint_acceleration_command") == 1
        assert observer.node.count_subscribers(f"{ns}/joint_states") == 1


def test_push_service_and_topic_move_the_plant_and_raise_the_edge_flag(launcher, observer):
    states = observer.collect(JointState, "joint_states")
    edge = observer.collect(Bool, "zmp/at_support_edge", QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    plant = launcher.start("plant_simulator")  # no controller: command timeout → damping
    states.wait_for(count=10, processes=[plant])
    assert edge.wait_for(processes=[plant])[0][1].data is False  # latched initial value

    response = observer.call(Trigger, "plant_simulator/push", Trigger.Request(),
                             processes=[plant])
    assert response.success, response.message
    pushed = states.wait_for(lambda items: abs(items[-1][1].velocity[0]) > 0.05,
                             processes=[plant], what="the pushed velocity")
    peak = max(m.velocity[0] for _, m in pushed)
    # push.impulse is [0.1, 0.0]; damping (4/s) has taken at most a few ms off it.
    assert 0.09 < peak <= 0.1 + 1e-9
    # The timeout damping then brings the joint to rest: θ̇1 decays like exp(-4 t).
    rested = states.wait_for(lambda items: abs(items[-1][1].velocity[0]) < 0.005,
                             timeout=5.0, processes=[plant])
    assert abs(rested[-1][1].velocity[1]) < 1e-9  # the push was on the ankle only

    push = observer.publisher(Float64MultiArray, "push")
    observer.wait_for_subscribers("push", processes=[plant])
    push.publish(Float64MultiArray(data=[0.6, 0.0]))  # a hard push: ZMP past the toe
    flags = edge.wait_for(lambda items: any(m.data for _, m in items), processes=[plant],
                          what="zmp/at_support_edge true")
    assert flags[-1][1].data is True
    assert "edge of the support interval" in plant.stderr + plant.stdout


BAD_STARTS = [
    ("controller", ["-p", "weights.W:=-1.0"], "weights.W", "-1.0"),
    ("controller", ["-p", "weights.Wx:=1.0"], "weights.Wx", "unknown parameter"),
    ("controller", ["-p", "design:=fast"], "design", "must be one of"),
    ("controller", ["-p", "weights.Q_tilde:=[1.0, 1.0, 0.01]"], "weights.Q_tilde", "6"),
    ("controller", ["-p", "control_rate_hz:=fast"], "control_rate_hz", "must be a number"),
    ("plant_simulator", ["-p", "joint_position_limits:=[0.5, -0.5, -1.5, 1.5]"],
     "joint_position_limits", "min < max"),
    ("setpoint", ["-p", "profile:=ramp"], "profile", "must be one of"),
]


def test_bad_start_parameters_exit_non_zero_with_one_line_and_no_traceback(launcher, tmp_path):
    typo = tmp_path / "typo.yaml"
    typo.write_text("/**/controller:\n  ros__parameters:\n    wieghts:\n      W: 10.0\n")
    # -p alone (no --params-file): a node-specific file key would take precedence over -p.
    cases = [(node, args, None, name, rule) for node, args, name, rule in BAD_STARTS]
    cases.append(("controller", [], typo, "wieghts.W", "unknown parameter"))
    started = [launcher.start(node, *args, params_file=params, expect_failure=True)
               for node, args, params, _, _ in cases]
    for process, (node, args, _, name, rule) in zip(started, cases, strict=True):
        status = launcher.wait_exit(process)
        stderr = process.stderr
        assert status == 2, (node, args, status, stderr)
        assert "Traceback" not in stderr
        lines = [line for line in stderr.splitlines() if line.strip()]
        assert len(lines) == 1, lines
        assert f"parameter '{name}'" in lines[0] and rule in lines[0], lines[0]
        assert "FATAL" in lines[0]


def test_all_nodes_exit_cleanly_on_sigint(launcher, observer):
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    references = observer.collect(PointStamped, "zmp/reference")
    nodes = [launcher.start(n) for n in ("plant_simulator", "controller", "setpoint")]
    commands.wait_for(count=10, processes=nodes)
    references.wait_for(processes=nodes)
    for process in nodes:
        began = time.monotonic()
        assert launcher.stop(process) == 0, process.stderr
        assert time.monotonic() - began < 5.0
        assert "Traceback" not in process.stderr
        assert "KeyboardInterrupt" not in process.stderr
