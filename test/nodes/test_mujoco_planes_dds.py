"""engine: mujoco with planes [sagittal, lateral] over DDS, real processes: the controller on
both planes takes the 3-D MuJoCo robot (2-DOF ankle and waist, foot free on the floor) through
the step of the reference to (0.1, 0.03) m; the CoP is on the reference in the sixth second,
the foot stayed flat and put, foot/wrench gives both CoP coordinates; push/hip_lateral moves
the CoP to +y and is recovered."""

from __future__ import annotations

import math

import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from ros_harness import diagnostic_values, stamp, stamp_key
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray

from zmp_balance.control.wrench import zmp_from_wrench

pytest.importorskip("mujoco")
pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

STEP = (0.1, 0.03)
PLANES = {"planes": ["sagittal", "lateral"]}
ENV = {"MUJOCO_GL": "egl"}


def foot(items) -> dict[str, str]:
    return {kv.key: kv.value for kv in items[-1][1].status[0].values}


def wait_or_explain(collector, predicate, timeout, live, what, foot_topic):
    """collector.wait_for, failing with what the plant said (a fall, dropped steps)."""
    try:
        return collector.wait_for(predicate, timeout=timeout, processes=live, what=what)
    except pytest.fail.Exception as error:
        items = foot_topic.items()
        said = foot(items) if items else {}
        keys = ("fallen", "fell_at_s", "max_tilt_deg", "dropped_steps", "physics_steps",
                "commands")
        pytest.fail(f"{str(error).splitlines()[0]}; plant: "
                    f"{ {k: said.get(k) for k in keys} }")


def start(launcher, observer):
    topics = {
        "zmp": observer.collect(PointStamped, "zmp/measured"),
        "states": observer.collect(JointState, "joint_states"),
        "commands": observer.collect(Float64MultiArray, "joint_acceleration_command"),
        "wrenches": observer.collect(WrenchStamped, "foot/wrench"),
        "foot": observer.collect(DiagnosticArray, "plant_simulator/diagnostics"),
    }
    plant = launcher.start("plant_simulator", parameters={**PLANES, "engine": "mujoco"},
                           env=ENV)
    controller = launcher.start("controller", parameters=PLANES)
    live = [plant, controller]
    topics["commands"].wait_for(count=50, processes=live, what="the loop to be live")
    return plant, controller, topics


def test_a_step_to_x_y_is_tracked_on_the_mujoco_robot_in_both_planes(launcher, observer):
    plant, controller, topics = start(launcher, observer)
    live = [plant, controller]
    try:
        assert list(topics["states"].wait_for(processes=live)[-1][1].name) == [
            "ankle_pitch", "waist_pitch", "ankle_roll", "waist_roll"]
        zmp = topics["zmp"]
        rest = zmp.wait_for(count=20, processes=live)[-1][1].point
        # Upright at rest: the CoP under the ankle (the light foot's centre is 7.5 cm ahead).
        assert abs(rest.x) < 1e-3 and abs(rest.y) < 1e-3
        reference = observer.publisher(PointStamped, "zmp/reference")
        observer.wait_for_subscribers("zmp/reference", processes=live)
        msg = PointStamped()
        msg.point.x, msg.point.y = STEP
        reference.publish(msg)

        def moved_at(items) -> float | None:
            return next((stamp(m) for _, m in items if abs(m.point.x - rest.x) > 2e-3 * STEP[0]),
                        None)

        def done(items) -> bool:
            t_move = moved_at(items)
            return t_move is not None and stamp(items[-1][1]) > t_move + 6.0

        items = wait_or_explain(zmp, done, 40.0, live, "6 s after the step", topics["foot"])
        t_move = moved_at(items)
        window = [m.point for _, m in items if t_move + 5.0 <= stamp(m) <= t_move + 6.0]
        assert len(window) > 50
        error_x = max(abs(p.x - STEP[0]) for p in window)
        error_y = max(abs(p.y - STEP[1]) for p in window)
        assert error_x < 0.02 * STEP[0], f"CoP x error {error_x:.4g} m 5-6 s after the step"
        assert error_y < 0.02 * STEP[1], f"CoP y error {error_y:.4g} m 5-6 s after the step"
        # The lateral CoP went the right way (+y) on its way there, never past the foot's edge.
        ys = [m.point.y for _, m in items if stamp(m) >= t_move]
        assert max(ys) > 0.029 and min(ys) > -0.05 and max(ys) < 0.05

        values = foot(topics["foot"].wait_for(
            lambda items: stamp(items[-1][1]) > t_move + 6.0, processes=live))
        assert values["engine"] == "mujoco" and values["fallen"] == "false"
        assert float(values["max_tilt_deg"]) < 0.5, values
        assert float(values["max_slip_m"]) < 0.005, values
        assert values["contact_losses"] == "0"

        # foot/wrench (the ankle F/T, sample for sample) gives both CoP coordinates within 1 mm.
        by_stamp = {stamp_key(m): m.point for _, m in zmp.items()}
        pairs = []
        for _, m in topics["wrenches"].items():
            if stamp_key(m) in by_stamp:
                w = m.wrench
                pairs.append((zmp_from_wrench((w.force.x, w.force.y, w.force.z),
                                              (w.torque.x, w.torque.y, w.torque.z)),
                              by_stamp[stamp_key(m)]))
        assert len(pairs) > 200
        assert max(p.y for _, p in pairs) > 0.025  # the pairs span the step
        assert max(abs(a[0] - p.x) for a, p in pairs) < 1e-3
        assert max(abs(a[1] - p.y) for a, p in pairs) < 1e-3
        for message in topics["commands"].messages():  # finite and within the limits
            u = list(message.data)
            assert len(u) == 4 and all(math.isfinite(v) for v in u)
            assert abs(u[0]) <= 10.0 and abs(u[1]) <= 30.0 and abs(u[2]) <= 10.0 \
                and abs(u[3]) <= 30.0
    finally:
        for process in (controller, plant):
            launcher.stop(process)


def test_a_lateral_hip_push_moves_the_cop_to_plus_y_and_is_recovered(launcher, observer):
    plant, controller, topics = start(launcher, observer)
    live = [plant, controller]
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    try:
        zmp = topics["zmp"]
        zmp.wait_for(count=20, processes=live)
        push = observer.publisher(Float64, "push/hip_lateral")
        observer.wait_for_subscribers("push/hip_lateral", processes=live)
        push.publish(Float64(data=1.0))  # N*s, +y at the hip (offline: 1 recovered, 2 not)

        def pushed_at(items) -> float | None:
            return next((stamp(m) for _, m in items if m.point.y > 2e-3), None)

        def done(items) -> bool:
            t_push = pushed_at(items)
            return t_push is not None and stamp(items[-1][1]) > t_push + 5.0

        items = wait_or_explain(zmp, done, 30.0, live, "5 s after the push", topics["foot"])
        t_push = pushed_at(items)
        after = [m.point for _, m in items if stamp(m) >= t_push]
        assert max(p.y for p in after) > 2e-3  # the CoP went to +y first (the push's side)
        tail = [p for _, m in items if stamp(m) >= t_push + 4.0 for p in [m.point]]
        assert max(abs(p.y) for p in tail) < 2e-3 and max(abs(p.x) for p in tail) < 2e-3
        values = foot(topics["foot"].wait_for(processes=live))
        assert values["fallen"] == "false" and values["contact_losses"] == "0"
        assert values["pushes"] == "1"
        assert diagnostic_values(diagnostics.wait_for(processes=live)[-1][1])[
            "watchdog"] == "active"
    finally:
        for process in (controller, plant):
            launcher.stop(process)
