"""``zmp_source: wrench`` over DDS, real processes: the controller fed by foot/wrench tracks the
0.1 m step as it does fed by zmp/measured (same metrics within 5 %, both runs measured here);
two feet give the combined ZMP derived by hand on zmp/estimated; bad wrenches are rejected and
counted; no foot in contact puts the controller in safe mode."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_harness import diagnostic_values, point, stamp, stamp_key
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from zmp_balance.analysis.simulation import step_metrics

pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

STEP = 0.1
SENSOR_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
WEIGHT = (30.0 + 40.0) * 9.81  # config/zmp_balance.yaml: m1 + m2, g


def wrench(frame: str, force, torque) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.frame_id = frame
    (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z) = force
    (msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z) = torque
    return msg


def step_run(launcher, observer, source: str, estimates: bool = False):
    """Plant + controller with ``zmp_source``; the 0.1 m step; the metrics of the plant's ZMP
    (zmp/measured, the true ZMP of the noise-free point masses) over 4.5 s after it moved,
    and, if ``estimates``, the controller's zmp/estimated (best effort: a reliable subscriber
    at 1 kHz loads the controller, which then misses ticks)."""
    zmp = observer.collect(PointStamped, "zmp/measured")
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    estimated = observer.collect(PointStamped, "zmp/estimated" if estimates else "unused",
                                 SENSOR_QOS)
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    plant = launcher.start("plant_simulator")
    controller = launcher.start("controller", parameters={"zmp_source": source})
    live = [plant, controller]
    commands.wait_for(count=50, processes=live, what="the loop to be live")
    observer.node.destroy_subscription(commands.subscription)  # less load on the observer
    observer.wait_for_match(zmp, processes=live)
    assert abs(zmp.wait_for(count=20, processes=live)[-1][1].point.x) < 1e-3  # at rest
    reference = observer.publisher(PointStamped, "zmp/reference")
    # Matched with this run's controller (the graph may still list the previous one).
    observer.wait_for(lambda: reference.get_subscription_count() >= 1, processes=live,
                      what="the controller on zmp/reference")
    reference.publish(point(STEP))

    def moved_at(items) -> float | None:
        return next((stamp(m) for _, m in items if abs(m.point.x) > 1e-3 * STEP), None)

    def done(items) -> bool:
        t_move = moved_at(items)
        return t_move is not None and stamp(items[-1][1]) > t_move + 4.5

    items = zmp.wait_for(done, timeout=30.0, processes=live, what="4.5 s after the step")
    t_move = moved_at(items)
    t = np.array([stamp(m) for _, m in items]) - t_move
    p = np.array([m.point.x for _, m in items])
    keep = t >= -0.5
    metrics = step_metrics(t[keep], p[keep], np.zeros((keep.sum(), 2)), np.zeros((keep.sum(), 2)),
                           STEP)
    values = diagnostic_values(diagnostics.wait_for(processes=live)[-1][1])
    measured = {stamp_key(m): m.point.x for _, m in items}
    pairs = [(m.point.x, measured[stamp_key(m)]) for _, m in estimated.items()
             if stamp_key(m) in measured]
    for process in (controller, plant):
        launcher.stop(process)
    for collector in (zmp, estimated, diagnostics):
        observer.node.destroy_subscription(collector.subscription)
    observer.node.destroy_publisher(reference)
    return metrics, values, pairs, estimated.count


REPEATS = 3
"""Runs per source, interleaved. On the shared 2-core machine one run in four or five is
disturbed by the load (a loop that misses ticks while the step starts): its undershoot is
15-27 mm instead of 13.8 mm, its rise time 5 % off, once not settled in 4.5 s; seen with
both sources. So the undershoot compared is each source's least (its least disturbed run),
rise and settling times are each source's median (robust to one disturbed run of three)."""


def test_wrench_source_tracks_the_step_as_well_as_the_point_source(launcher, observer):
    runs: dict[str, list] = {"point": [], "wrench": []}
    for i in range(REPEATS):
        for source, results in runs.items():
            results.append(step_run(launcher, observer, source, estimates=i == REPEATS - 1))
    assert all(values["zmp_source"] == "point" for _, values, _, _ in runs["point"])
    assert runs["point"][-1][3] == 0  # no zmp/estimated from a point-source controller
    for _, values, _, _ in runs["wrench"]:
        assert values["zmp_source"] == "wrench"
        assert values["rejected_messages"] == "0" and values["watchdog"] == "active"
        assert int(values["wrenches"]) > 2000  # ~1 kHz for > 4.5 s
        assert float(values["zmp_measured_y"]) == 0.0  # the sagittal point masses
    # The controller's ZMP from foot/wrench is the plant's ZMP, sample for sample (same stamp;
    # the point-mass wrench is exact: docs/plant_simulator.md).
    pairs = runs["wrench"][-1][2]
    assert len(pairs) > 500
    assert max(abs(a - b) for a, b in pairs) < 1e-12
    assert max(abs(b) for _, b in pairs) > 0.05  # through the step, not only at rest
    summary = {}
    for source, results in runs.items():
        metrics = [r[0] for r in results]
        # A run still outside the 2 % band after 4.5 s counts as settling at infinity.
        settling = [math.inf if m.settling_time is None else m.settling_time for m in metrics]
        summary[source] = {
            "rise_time": float(np.median([m.rise_time for m in metrics])),
            "settling_time": float(np.median(settling)),
            "undershoot": min(m.undershoot for m in metrics)}
        print(f"{source}: {summary[source]} (undershoots "
              f"{[round(m.undershoot * 1000, 2) for m in metrics]} mm; safe mode entries "
              f"{[r[1]['safe_mode_entries'] for r in results]})")
    final = float(np.median([r[0].zmp_final for r in runs["wrench"]]))
    assert abs(final - STEP) < 0.02 * STEP, final
    for name, a in summary["point"].items():
        b = summary["wrench"][name]
        assert abs(b - a) <= 0.05 * a, (name, a, b)


def test_double_support_gives_the_combined_zmp_derived_by_hand(launcher, observer):
    estimated = observer.collect(PointStamped, "zmp/estimated")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    controller = launcher.start("controller", parameters={
        "zmp_source": "wrench", "wrench.topics": ["left_foot/wrench", "right_foot/wrench"],
        "wrench.frame_ids": ["l_ft", "r_ft"], "wrench.positions": [0.02, 0.1, -0.01, -0.1],
        "wrench.heights": [0.05, 0.03], "diagnostics_rate_hz": 10.0, "frame_id": "odom"})
    live = [controller]
    left = observer.publisher(WrenchStamped, "left_foot/wrench")
    right = observer.publisher(WrenchStamped, "right_foot/wrench")
    observer.wait_for_subscribers("left_foot/wrench", processes=live)
    observer.wait_for_subscribers("right_foot/wrench", processes=live)
    observer.wait_for_match(estimated, processes=live)
    # Left: 300 N pressing at (0.05, 0.12), sensor at (0.02, 0.1), 0.05 m up: the moment about
    # the sensor r x f, r = (0.03, 0.02, -0.05), f = (0, 0, 300): (6, -9, 0) N*m.
    # Right: 100 N at (0.0, -0.1) with 20 N of forward friction, sensor (-0.01, -0.1), 0.03 m
    # up: r = (0.01, 0, -0.03), f = (20, 0, 100): (0, -0.03*20 - 0.01*100, 0) = (0, -1.6, 0).
    # Combined (normal-force weighted): x = 300*0.05/400 = 0.0375, y = (36 - 10)/400 = 0.065.
    messages = {"left": wrench("l_ft", (0.0, 0.0, 300.0), (6.0, -9.0, 0.0)),
                "right": wrench("r_ft", (20.0, 0.0, 100.0), (0.0, -1.6, 0.0))}

    def both() -> None:  # both feet at 50 Hz
        left.publish(messages["left"])
        right.publish(messages["right"])

    def latest_at(x: float, y: float):
        def check(items) -> bool:
            m = items[-1][1]
            return abs(m.point.x - x) < 1e-12 and abs(m.point.y - y) < 1e-12
        return check

    timer = observer.node.create_timer(0.02, both)
    try:
        msg = estimated.wait_for(latest_at(0.0375, 0.065), processes=live,
                                 what="the combined ZMP")[-1][1]
        assert msg.header.frame_id == "odom" and msg.point.z == 0.0
        values = diagnostic_values(diagnostics.wait_for(
            lambda items: diagnostic_values(items[-1][1]).get("feet_in_contact") == "2",
            processes=live)[-1][1])
        assert float(values["zmp_measured"]) == pytest.approx(0.0375, abs=1e-6)
        assert float(values["zmp_measured_y"]) == pytest.approx(0.065, abs=1e-6)
        # The right foot lifts (10 N <= min_normal_force 20 N): the left foot's CoP alone.
        messages["right"] = wrench("r_ft", (0.0, 0.0, 10.0), (0.3, 0.2, 0.0))
        estimated.wait_for(latest_at(0.05, 0.12), processes=live, what="the left foot's CoP")
        diagnostics.wait_for(
            lambda items: diagnostic_values(items[-1][1]).get("feet_in_contact") == "1",
            processes=live)
        # Sensor positions change at run time (the left one 1 cm forward: its CoP too); a
        # list that does not fit the two topics is refused, naming the parameter.
        result = observer.set_parameters("controller", {
            "wrench.positions": [0.03, 0.1, -0.01, -0.1]}, processes=live)[0]
        assert result.successful, result.reason
        estimated.wait_for(latest_at(0.06, 0.12), processes=live, what="the moved sensor")
        result = observer.set_parameters("controller", {"wrench.positions": [0.0, 0.0]},
                                         processes=live)[0]
        assert not result.successful and "wrench.positions" in result.reason
        result = observer.set_parameters("controller", {"wrench.topics": ["a/wrench"]},
                                         processes=live)[0]
        assert not result.successful  # read-only: the subscriptions are made at start
    finally:
        observer.node.destroy_timer(timer)


def test_bad_wrenches_are_rejected_and_no_contact_is_safe_mode(launcher, observer):
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    controller = launcher.start("controller", parameters={
        "zmp_source": "wrench", "state_timeout": 1.0, "diagnostics_rate_hz": 10.0})
    live = [controller]
    joints = observer.publisher(JointState, "joint_states")
    feet = observer.publisher(WrenchStamped, "foot/wrench")
    observer.wait_for_subscribers("foot/wrench", processes=live)
    observer.wait_for_subscribers("joint_states", processes=live)
    normal = {"fz": WEIGHT, "paused": False}
    lock = threading.Lock()

    def publish() -> None:  # a standing robot at 50 Hz
        state = JointState(name=["ankle_pitch", "waist_pitch"], position=[0.0, 0.0],
                           velocity=[0.0, 0.0])
        joints.publish(state)
        with lock:
            if not normal["paused"]:
                feet.publish(wrench("foot_ft", (0.0, 0.0, normal["fz"]), (0.0, 0.0, 0.0)))

    timer = observer.node.create_timer(0.02, publish)
    try:
        def watchdog(mode: str):
            return lambda items: diagnostic_values(items[-1][1]).get("watchdog") == mode

        diagnostics.wait_for(watchdog("active"), processes=live, what="active")
        bad = {"non_finite": wrench("foot_ft", (0.0, math.nan, WEIGHT), (0.0, 0.0, 0.0)),
               "wrong_frame": wrench("base_link", (0.0, 0.0, WEIGHT), (0.0, 0.0, 0.0)),
               "negative_normal_force": wrench("foot_ft", (0.0, 0.0, -300.0), (0.0, 0.0, 0.0))}
        # The controller keeps one wrench (best effort, depth 1): the good stream pauses and
        # the bad ones go 50 ms apart, so that none overwrites another before it is read.
        with lock:
            normal["paused"] = True
        for _ in range(3):
            for msg in bad.values():
                feet.publish(msg)
                time.sleep(0.05)
        with lock:
            normal["paused"] = False

        def counted(items) -> bool:
            values = diagnostic_values(items[-1][1])
            return all(values.get(f"rejected_wrenches.{k}") == "3" for k in bad)

        values = diagnostic_values(diagnostics.wait_for(counted, processes=live,
                                                        what="3 rejections of each")[-1][1])
        assert values["rejected_wrenches"] == "9" and values["rejected_messages"] == "9"
        assert values["watchdog"] == "active" and values["safe_mode_entries"] == "0"
        for kind in bad:
            assert f"({kind}:" in controller.stderr
        # The foot leaves the floor (5 N <= min_normal_force): no ZMP, safe mode.
        normal["fz"] = 5.0
        msg = diagnostics.wait_for(watchdog("safe"), processes=live, what="safe mode")[-1][1]
        assert "no foot in contact" in msg.status[0].message
        values = diagnostic_values(msg)
        assert values["in_contact"] == "false" and int(values["no_contact_wrenches"]) > 0
        assert values["rejected_messages"] == "9"  # out of contact is no bad message
        normal["fz"] = WEIGHT  # back on the floor: the controller resumes
        diagnostics.wait_for(watchdog("active"), processes=live, what="active again")
    finally:
        observer.node.destroy_timer(timer)
