"""``planes: [sagittal, lateral]`` over DDS, real processes (plant_simulator + controller): a
step of the reference to (0.1, 0.03) m is tracked in both planes, each as the offline
simulation of that plane alone predicts (its own robot parameters: the lateral ones differ
here, so a lateral plane run on the sagittal parameters fails); a lateral push is recovered
as the offline simulation of the lateral plane predicts; the default is still one plane."""

from __future__ import annotations

import math

import numpy as np
import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from ros_harness import diagnostic_values, point, stamp
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from zmp_balance.analysis.simulation import simulate_sampled, step_metrics
from zmp_balance.control.design import LqWeights, two_mass_servo_design
from zmp_balance.control.model import RobotParameters
from zmp_balance.control.reference import ReferenceProfile

pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

STEP = (0.1, 0.03)
LATERAL_ROBOT = {"lateral.robot.m1": 35.0, "lateral.robot.m2": 35.0, "lateral.robot.l1": 0.9,
                 "lateral.robot.l2": 0.35}
"""Not the sagittal robot's (30, 40, 1.0, 0.5): each plane must use its own parameters."""
PLANES = {"planes": ["sagittal", "lateral"], **LATERAL_ROBOT}
CONTROL_RATE, PHYSICS_RATE = 500.0, 1000.0  # config/zmp_balance.yaml


def xy(x: float, y: float) -> PointStamped:
    msg = point(x)
    msg.point.y = y
    return msg


def plane_designs():
    """(design, robot, limits) of each plane, from the numbers (config/zmp_balance.yaml: the
    paper's robot and weights, limits [10, 30]; LATERAL_ROBOT), not from the node's parsing."""
    lateral = RobotParameters(*(LATERAL_ROBOT[f"lateral.robot.{k}"]
                                for k in ("m1", "m2", "l1", "l2")), g=9.81)
    return [(two_mass_servo_design(robot, LqWeights(), CONTROL_RATE), robot, (10.0, 30.0))
            for robot in (RobotParameters(30.0, 40.0, 1.0, 0.5, 9.81), lateral)]


def moved_at(t: np.ndarray, p: np.ndarray, step: float) -> float:
    """When the ZMP first leaves the rest by 0.1 % of the step (as the other DDS tests)."""
    return float(t[np.nonzero(np.abs(p) > 1e-3 * abs(step))[0][0]])


def offline_metrics(design, robot, limits, step: float, disturbance=None, duration=5.0):
    """The plane alone, offline (analysis.simulation, the same sampled loop and nonlinear ZMP
    as the point-mass plant), timed from when its ZMP moved."""
    result = simulate_sampled(design, robot, ReferenceProfile("step", amplitude=step,
                                                              step_time=0.5),
                              duration=duration + 0.5, rate_hz=CONTROL_RATE,
                              physics_rate_hz=PHYSICS_RATE, limits=limits,
                              disturbance=disturbance)
    t0 = moved_at(result.t, result.p, step)
    keep = result.t >= t0 - 0.5
    t, p = result.t[keep] - t0, result.p[keep]
    return step_metrics(t, p, np.zeros((t.size, 2)), np.zeros((t.size, 2)), step), (t, p)


def step_run(launcher, observer):
    """Plant + controller on both planes, the step to STEP; (t, {x, y}, diagnostics)."""
    zmp = observer.collect(PointStamped, "zmp/measured")
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    states = observer.collect(JointState, "joint_states")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    reference = observer.publisher(PointStamped, "zmp/reference")
    plant = launcher.start("plant_simulator", parameters=PLANES)
    controller = launcher.start("controller", parameters=PLANES)
    live = [plant, controller]
    try:
        commands.wait_for(count=50, processes=live, what="the loop to be live")
        assert list(states.wait_for(processes=live)[-1][1].name) == [
            "ankle_pitch", "waist_pitch", "ankle_roll", "waist_roll"]
        observer.node.destroy_subscription(states.subscription)
        rest = zmp.wait_for(count=20, processes=live)[-1][1].point
        assert abs(rest.x) < 1e-3 and abs(rest.y) < 1e-3
        observer.wait_for(lambda: reference.get_subscription_count() >= 1, processes=live,
                          what="the controller on zmp/reference")
        reference.publish(xy(*STEP))
        moved: list[float] = []  # the stamp the ZMP moved at, found once (cheap predicate)

        def done(items) -> bool:
            if not moved:
                moved.extend(stamp(m) for _, m in items[-50:]
                             if abs(m.point.x) > 1e-3 * STEP[0])
            return bool(moved) and stamp(items[-1][1]) > moved[0] + 4.6

        items = zmp.wait_for(done, timeout=30.0, processes=live, what="4.6 s after the step")
        t = np.array([stamp(m) for _, m in items])
        measured = {"x": np.array([m.point.x for _, m in items]),
                    "y": np.array([m.point.y for _, m in items])}
        for message in commands.messages():  # finite and within each plane's limits
            u = list(message.data)
            assert len(u) == 4 and all(math.isfinite(v) for v in u)
            assert abs(u[0]) <= 10.0 and abs(u[1]) <= 30.0 and abs(u[2]) <= 10.0 \
                and abs(u[3]) <= 30.0
        values = diagnostic_values(diagnostics.wait_for(processes=live)[-1][1])
    finally:
        for process in (controller, plant):
            launcher.stop(process)
        for collector in (zmp, commands, diagnostics):
            observer.node.destroy_subscription(collector.subscription)
        observer.node.destroy_publisher(reference)
    return t, measured, values


def step_mismatches(t, measured) -> tuple[list[str], dict]:
    """What differs between the run and each plane's offline simulation."""
    problems, report = [], {}
    for (design, robot, limits), axis, step in zip(plane_designs(), "xy", STEP, strict=True):
        p = measured[axis]
        t0 = moved_at(t, p, step)
        keep = (t >= t0 - 0.5) & (t <= t0 + 4.5)
        got = step_metrics(t[keep] - t0, p[keep], np.zeros((keep.sum(), 2)),
                           np.zeros((keep.sum(), 2)), step)
        want, _ = offline_metrics(design, robot, limits, step, duration=4.5)
        report[axis] = (got.rise_time, got.settling_time, got.undershoot, want.rise_time,
                        want.settling_time, want.undershoot)
        if got.settling_time is None:
            problems.append(f"{axis}: not settled in 4.5 s")
            continue
        if abs(got.rise_time - want.rise_time) > 0.03:
            problems.append(f"{axis}: rise {got.rise_time:.3f} s, offline {want.rise_time:.3f}")
        if abs(got.settling_time - want.settling_time) > 0.1:
            problems.append(f"{axis}: settling {got.settling_time:.3f} s, offline "
                            f"{want.settling_time:.3f}")
        if abs(got.undershoot - want.undershoot) > 0.15 * want.undershoot + 2e-4:
            problems.append(f"{axis}: undershoot {got.undershoot:.4g} m, offline "
                            f"{want.undershoot:.4g}")
    return problems, report


ATTEMPTS = 3
"""Runs at most. On the shared 2-core machine a run is now and then disturbed by the load (the
loop misses ticks while the step starts: rise 0.35 s late, seen once in five); every plane of
an undisturbed run matches its offline simulation to a few ms (docs/planes.md)."""


def test_a_step_to_x_y_is_tracked_in_both_planes_as_each_plane_alone(launcher, observer):
    # Each plane's offline response differs (own robot parameters), so matching them tells a
    # lateral plane on the sagittal parameters from one on its own.
    (dx, rx, lx), (dy, ry, ly) = plane_designs()
    want_x = offline_metrics(dx, rx, lx, STEP[0], duration=4.5)[0]
    want_y = offline_metrics(dy, ry, ly, STEP[1], duration=4.5)[0]
    assert want_x.settling_time is not None and want_y.settling_time is not None
    assert abs(want_x.settling_time - want_y.settling_time) > 0.3
    failures = []
    for _ in range(ATTEMPTS):
        try:
            t, measured, values = step_run(launcher, observer)
        except pytest.fail.Exception as error:  # a starved run (the harness timed out)
            failures.append([str(error).splitlines()[0]])
            continue
        assert values["watchdog"] == "active" and values["rejected_messages"] == "0"
        assert values["planes"] == "sagittal,lateral"
        assert float(values["reference"]) == pytest.approx(STEP[0])
        assert float(values["lateral.reference"]) == pytest.approx(STEP[1])
        problems, report = step_mismatches(t, measured)
        print(report)
        if not problems:
            break
        failures.append(problems)
    else:
        pytest.fail(f"no run of {ATTEMPTS} matched the offline simulations: {failures}")


IMPULSE = 0.05
"""rad/s on the ankle roll: the body moves towards -y (REP 103)."""


def push_run(launcher, observer):
    """Both planes at rest, a push/lateral of IMPULSE; (t, roll, pitch, [(t, y)], diagnostics),
    the times from the push."""
    zmp = observer.collect(PointStamped, "zmp/measured")
    states = observer.collect(JointState, "joint_states")
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    push = observer.publisher(Float64MultiArray, "push/lateral")
    plant = launcher.start("plant_simulator", parameters=PLANES)
    controller = launcher.start("controller", parameters=PLANES)
    live = [plant, controller]
    try:
        commands.wait_for(count=50, processes=live, what="the loop to be live")
        zmp.wait_for(count=20, processes=live)
        observer.wait_for(lambda: push.get_subscription_count() >= 1, processes=live,
                          what="the plant on push/lateral")
        push.publish(Float64MultiArray(data=[IMPULSE, 0.0]))
        pushed: list[float] = []

        def done(items) -> bool:
            if not pushed:
                pushed.extend(stamp(m) for _, m in items[-50:] if abs(m.velocity[2]) > 1e-3)
            return bool(pushed) and stamp(items[-1][1]) > pushed[0] + 4.0

        items = states.wait_for(done, timeout=30.0, processes=live, what="4 s after the push")
        t0 = pushed[0]
        t = np.array([stamp(m) for _, m in items]) - t0
        roll = np.array([m.position[2] for _, m in items])
        pitch = np.array([m.position[0] for _, m in items])
        y = [(stamp(m) - t0, m.point.y) for _, m in zmp.items()]
        values = diagnostic_values(diagnostics.wait_for(processes=live)[-1][1])
    finally:
        for process in (controller, plant):
            launcher.stop(process)
        for collector in (zmp, states, commands, diagnostics):
            observer.node.destroy_subscription(collector.subscription)
        observer.node.destroy_publisher(push)
    return t, roll, pitch, y, values


def test_a_lateral_push_is_recovered_as_the_lateral_plane_alone_predicts(launcher, observer):
    # Offline: the lateral plane alone, the impulse as one physics step of acceleration.
    design, robot, limits = plane_designs()[1]
    h = 1.0 / PHYSICS_RATE
    result = simulate_sampled(design, robot, ReferenceProfile("constant", value=0.0),
                              duration=4.0, rate_hz=CONTROL_RATE, physics_rate_hz=PHYSICS_RATE,
                              limits=limits,
                              disturbance=lambda s: (IMPULSE / h, 0.0) if s < h / 2 else
                              (0.0, 0.0))
    want = result.theta[:, 0]
    k_want = int(np.argmax(np.abs(want)))
    assert abs(want[k_want]) > 5e-3
    failures = []
    for _ in range(ATTEMPTS):  # as the step test: a disturbed run is run again
        try:
            t, roll, pitch, y, values = push_run(launcher, observer)
        except pytest.fail.Exception as error:
            failures.append(str(error).splitlines()[0])
            continue
        # Both planes, every run: decoupled, recovered, nothing unsafe.
        assert np.all(np.abs(pitch) < 1e-9), "the lateral push moved the sagittal plane"
        late = [v for s, v in y if 3.5 <= s <= 4.0]
        assert len(late) > 100 and max(abs(v) for v in late) < 1e-3, "not recovered"
        assert min(v for s, v in y if s >= 0.0) < -5e-3  # the ZMP was pushed (towards -y)
        assert values["watchdog"] == "active" and values["lateral.unsafe_commands"] == "0"
        k_got = int(np.argmax(np.abs(roll)))
        print({"peak_roll": roll[k_got], "at": t[k_got], "offline": want[k_want],
               "offline_at": result.t[k_want]})
        if (abs(roll[k_got] - want[k_want]) <= 0.05 * abs(want[k_want])
                and abs(t[k_got] - result.t[k_want]) <= 0.05):
            break
        failures.append(f"peak roll {roll[k_got]:.5f} rad at {t[k_got]:.3f} s, offline "
                        f"{want[k_want]:.5f} at {result.t[k_want]:.3f}")
    else:
        pytest.fail(f"no run of {ATTEMPTS} matched the offline simulation: {failures}")


def test_the_default_is_still_one_plane(launcher, observer):
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    states = observer.collect(JointState, "joint_states")
    zmp = observer.collect(PointStamped, "zmp/measured")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    plant = launcher.start("plant_simulator")
    controller = launcher.start("controller")
    live = [plant, controller]
    commands.wait_for(count=20, processes=live, what="the loop to be live")
    assert list(states.wait_for(processes=live)[-1][1].name) == ["ankle_pitch", "waist_pitch"]
    assert all(len(m.data) == 2 for m in commands.messages())
    assert zmp.wait_for(count=5, processes=live)[-1][1].point.y == 0.0
    values = diagnostic_values(diagnostics.wait_for(processes=live)[-1][1])
    assert not any(k.startswith("lateral.") for k in values) and values["planes"] == "sagittal"
    assert "push/lateral" not in observer.topic_names()
