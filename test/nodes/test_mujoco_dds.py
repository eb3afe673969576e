"""engine: mujoco over DDS, real processes: the controller with its default parameters takes
the default MuJoCo robot (foot free on the floor) through the 0.1 m ZMP step; foot/wrench
gives the CoP of zmp/measured; a hip push the foot can take is recovered, one it cannot take
tips the foot and is reported (foot/fallen, diagnostics, joint_states stop); a blow-up ends
the node in one line with status 1. Every published number is finite."""

from __future__ import annotations

import math
import time

import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import diagnostic_values, stamp, stamp_key
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64

from zmp_balance.control.wrench import zmp_from_wrench

pytest.importorskip("mujoco")
pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

STEP = 0.1
MUJOCO = {"engine": "mujoco"}
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
ENV = {"MUJOCO_GL": "egl"}


def wrench_zmp(msg: WrenchStamped) -> float:
    w = msg.wrench
    return zmp_from_wrench((w.force.x, w.force.y, w.force.z),
                           (w.torque.x, w.torque.y, w.torque.z), height=0.0)[0]


def foot(items) -> dict[str, str]:
    return {kv.key: kv.value for kv in items[-1][1].status[0].values}


def tilt_deg(msg: PoseStamped) -> float:
    """Angle of the sole normal from the vertical: R[2, 2] = 1 − 2 (qx² + qy²)."""
    q = msg.pose.orientation
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (q.x * q.x + q.y * q.y)))))


def all_finite(states, zmp, wrenches) -> bool:
    numbers = []
    for _, m in states.items():
        numbers += [*m.position, *m.velocity]
    numbers += [m.point.x for _, m in zmp.items()]
    for _, m in wrenches.items():
        w = m.wrench
        numbers += [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
    return bool(numbers) and all(math.isfinite(x) for x in numbers)


def start_loop(launcher, observer):
    topics = {
        "zmp": observer.collect(PointStamped, "zmp/measured"),
        "states": observer.collect(JointState, "joint_states"),
        "wrenches": observer.collect(WrenchStamped, "foot/wrench"),
        "control": observer.collect(DiagnosticArray, "diagnostics"),
        "foot": observer.collect(DiagnosticArray, "plant_simulator/diagnostics"),
        "fallen": observer.collect(Bool, "foot/fallen", LATCHED),
        "pose": observer.collect(PoseStamped, "foot/pose"),
    }
    plant = launcher.start("plant_simulator", parameters=MUJOCO, env=ENV)
    controller = launcher.start("controller")
    live = [plant, controller]
    topics["foot"].wait_for(lambda items: foot(items)["commands"] != "0", processes=live,
                            what="the loop to be live")
    return plant, controller, topics


def test_the_controller_takes_the_mujoco_robot_through_the_step(launcher, observer):
    plant, controller, topics = start_loop(launcher, observer)
    live = [plant, controller]
    zmp = topics["zmp"]
    start = zmp.wait_for(count=20, processes=live)[-1][1].point.x
    assert abs(start) < 1e-3  # upright at rest: the CoP under the ankle (+ the light foot)
    reference = observer.publisher(PointStamped, "zmp/reference")
    observer.wait_for_subscribers("zmp/reference", processes=live)
    msg = PointStamped()
    msg.point.x = STEP
    reference.publish(msg)

    def moved_at(items) -> float | None:
        return next((stamp(m) for _, m in items if abs(m.point.x - start) > 2e-3 * STEP), None)

    def done(items) -> bool:
        t_move = moved_at(items)
        return t_move is not None and stamp(items[-1][1]) > t_move + 6.0

    items = zmp.wait_for(done, timeout=30.0, processes=live, what="6 s after the step")
    t_move = moved_at(items)
    # Settled (2 % settling time 3.0 s offline and in the demo; a loaded machine delays the
    # loop's commands and the tail converges slowly): the sixth second. The observer may lose
    # samples on a busy machine (depth-1 publishers), so only some of the ~1000 are needed.
    window = [m.point.x for _, m in items if t_move + 5.0 <= stamp(m) <= t_move + 6.0]
    assert len(window) > 50
    error = max(abs(x - STEP) for x in window)
    assert error < 0.02 * STEP, f"CoP error {error:.4g} m 5-6 s after the step"

    # The foot stayed flat and put throughout (the worst values since the start).
    values = foot(topics["foot"].wait_for(lambda items: stamp(items[-1][1]) > t_move + 6.0,
                                          processes=live))
    assert values["engine"] == "mujoco" and values["fallen"] == "false"
    assert float(values["max_tilt_deg"]) < 0.5, values
    assert float(values["max_slip_m"]) < 0.005, values
    assert values["contact_losses"] == "0"

    # foot/wrench, sample for sample (same stamp), gives the CoP of zmp/measured within 1 mm
    # (the F/T sensor sits above the 0.2 kg foot; the foot has not moved: slip < 5 mm above).
    by_stamp = {stamp_key(m): m.point.x for _, m in zmp.items()}
    pairs = [(wrench_zmp(m), by_stamp[stamp_key(m)]) for _, m in topics["wrenches"].items()
             if stamp_key(m) in by_stamp]
    assert len(pairs) > 200
    assert max(p for _, p in pairs) > 0.09  # the pairs span the step
    assert max(abs(a - b) for a, b in pairs) < 1e-3
    assert topics["wrenches"].latest().header.frame_id == "foot_ft"
    assert all_finite(topics["states"], zmp, topics["wrenches"])
    assert topics["fallen"].latest().data is False
    # foot/pose (50 Hz) agrees: the sole stayed flat and put, in frame_id.
    poses = [m for _, m in topics["pose"].items() if stamp(m) > t_move]
    assert len(poses) > 3.0 * 50 and poses[-1].header.frame_id == "base_footprint"
    assert max(tilt_deg(m) for m in poses) < 0.5
    assert max(math.hypot(m.pose.position.x, m.pose.position.y) for m in poses) < 0.005


def test_a_hip_push_is_recovered_and_a_harder_one_tips_the_foot_and_is_reported(
        launcher, observer):
    plant, controller, topics = start_loop(launcher, observer)
    live = [plant, controller]
    zmp, states = topics["zmp"], topics["states"]
    zmp.wait_for(count=20, processes=live)
    push = observer.publisher(Float64, "push/hip")
    observer.wait_for_subscribers("push/hip", processes=live)

    pushed = time.time()
    push.publish(Float64(data=10.0))  # N*s forward: the offline study recovers up to ~20
    # 4 s: the LQ servo settles in about 3 s; a starved controller on a loaded machine
    # (load 5) was still 5 mm off at 3 s.
    items = zmp.wait_for(lambda items: stamp(items[-1][1]) > pushed + 4.0, processes=live,
                         what="4 s after the push")
    after = [m.point.x for _, m in items if stamp(m) > pushed]
    assert max(after) > 0.02, "the push must move the CoP"
    assert max(abs(x) for x in after[-200:]) < 0.005, "back near the reference (0) in 4 s"
    values = foot(topics["foot"].wait_for(lambda items: stamp(items[-1][1]) > pushed + 4.0,
                                          processes=live))
    assert values["fallen"] == "false" and values["pushes"] == "1"
    assert float(values["max_tilt_deg"]) < 0.5 and float(values["max_slip_m"]) < 0.005
    assert topics["fallen"].latest().data is False

    shoved = time.time()
    push.publish(Float64(data=80.0))  # far beyond what the ankle torque can hold
    topics["fallen"].wait_for(lambda items: items[-1][1].data is True, processes=live,
                              what="foot/fallen true")
    values = foot(topics["foot"].wait_for(lambda items: foot(items)["fallen"] == "true",
                                          processes=live))
    assert topics["foot"].latest().status[0].level == DiagnosticStatus.ERROR
    assert float(values["max_tilt_deg"]) > 10.0  # the foot tipped
    assert tilt_deg(topics["pose"].latest()) > 5.0  # and foot/pose showed it tipping
    assert "has fallen" in plant.stderr + plant.stdout
    # No longer simulated: joint_states stop, so the controller's watchdog goes to safe mode.
    topics["control"].wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                                == "safe", processes=live, what="the controller in safe mode")
    fell_seen = time.time()
    # A loaded observer may still be working off a backlog of samples published before the
    # fall: wait until nothing more arrives, then none may be stamped after the fall was seen.
    count, deadline = -1, time.time() + 10.0
    while states.count != count and time.time() < deadline:
        count = states.count
        time.sleep(0.5)
    assert states.count == count, "joint_states must stop once fallen"
    assert shoved < stamp(states.latest()) < fell_seen  # the last one: just before the fall
    assert all_finite(states, zmp, topics["wrenches"])


def test_a_blow_up_ends_the_node_with_one_line_and_status_1(launcher, observer):
    states = observer.collect(JointState, "joint_states")
    zmp = observer.collect(PointStamped, "zmp/measured")
    wrenches = observer.collect(WrenchStamped, "foot/wrench")
    plant = launcher.start("plant_simulator", parameters=MUJOCO, env=ENV, expect_failure=True)
    states.wait_for(count=20, processes=[plant])
    push = observer.publisher(Float64, "push/hip")
    observer.wait_for_subscribers("push/hip", processes=[plant])
    push.publish(Float64(data=1e13))  # finite, but no integrator survives it
    assert launcher.wait_exit(plant) == 1
    stderr = plant.stderr
    assert "Traceback" not in stderr
    fatal = [line for line in stderr.splitlines() if "FATAL" in line]
    assert len(fatal) == 1 and "diverged" in fatal[0], stderr
    assert all_finite(states, zmp, wrenches)
