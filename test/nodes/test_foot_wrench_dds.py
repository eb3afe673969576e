"""foot/wrench of the point-mass plant over DDS: published at the publish rate in
``wrench_frame_id``, the weight at rest, and, sample for sample (same stamp), the same ZMP as
zmp/measured through zmp_from_wrench while the loop tracks a step; the foot diagnostics and
the latched foot/fallen."""

from __future__ import annotations

import time

import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import stamp, stamp_key
from std_msgs.msg import Bool, Float64

from zmp_balance.control.wrench import zmp_from_wrench

pytestmark = [pytest.mark.dds]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

RATE = 250.0
WEIGHT = (30.0 + 40.0) * 9.81  # config/zmp_balance.yaml: m1 + m2, g
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def foot_status(msg: DiagnosticArray) -> dict[str, str] | None:
    for status in msg.status:
        if status.name == "plant_simulator: foot":
            return {kv.key: kv.value for kv in status.values}
    return None


def test_point_mass_wrench_gives_the_measured_zmp_sample_for_sample(launcher, observer):
    wrenches = observer.collect(WrenchStamped, "foot/wrench")
    zmp = observer.collect(PointStamped, "zmp/measured")
    fallen = observer.collect(Bool, "foot/fallen", LATCHED)
    diagnostics = observer.collect(DiagnosticArray, "plant_simulator/diagnostics")
    # 250 Hz: the in-test observer (Python, three topics) then keeps every sample.
    plant = launcher.start("plant_simulator", parameters={"wrench_frame_id": "my_ft",
                                                          "publish_rate_hz": RATE})
    controller = launcher.start("controller", parameters={"control_rate_hz": RATE})
    live = [plant, controller]
    rest = wrenches.wait_for(count=50, processes=live)[-1][1]
    assert rest.header.frame_id == "my_ft"
    assert rest.wrench.force.z == pytest.approx(WEIGHT, rel=1e-12)
    assert (rest.wrench.force.x, rest.wrench.torque.y) == (0.0, 0.0)  # upright, at rest

    reference = observer.publisher(PointStamped, "zmp/reference")
    observer.wait_for_subscribers("zmp/reference", processes=live)
    t0 = time.monotonic()
    msg = PointStamped()
    msg.point.x = 0.1
    reference.publish(msg)
    zmp.wait_for(lambda items: items[-1][0] > t0 + 2.0, processes=live, what="2 s of the step")
    by_stamp = {stamp_key(m): m.point.x for _, m in zmp.items()}
    pairs = [(zmp_from_wrench((m.wrench.force.x, m.wrench.force.y, m.wrench.force.z),
                              (m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z))[0],
              by_stamp[stamp_key(m)]) for _, m in wrenches.items() if stamp_key(m) in by_stamp]
    # Matched by stamp; a loaded observer drops some samples (best effort), not the test.
    assert len(pairs) > 0.4 * RATE
    moving = [p for p in pairs if abs(p[1]) > 0.01]
    assert moving, "the ZMP must have moved with the step"
    assert max(abs(a - b) for a, b in pairs) < 1e-12  # noise-free: the same ZMP
    # At the publish rate: one wrench per zmp/measured sample (the same ticks), and the ticks
    # near the timer's rate (a starved timer skips some on a busy machine: loosely). The
    # observer drops samples of each topic on its own (551 of 614 matched once), so a pair is
    # lost when either side is: (1 - p)^2, 0.8 for a drop rate p of 10 %.
    assert len(pairs) >= 0.8 * min(wrenches.count, zmp.count)
    stamps = sorted(stamp(m) for _, m in wrenches.items())
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    assert 0.5 * RATE < rate < 1.05 * RATE

    assert fallen.wait_for(processes=live)[-1][1].data is False
    values = foot_status(diagnostics.wait_for(processes=live)[-1][1])
    assert values is not None
    assert values["engine"] == "point_mass" and values["fallen"] == "false"
    assert values["in_contact"] == "true" and float(values["max_tilt_deg"]) == 0.0
    assert int(values["physics_steps"]) > 2000  # physics at 1 kHz, > 2 s
    assert observer.node.count_publishers("foot/pose") == 0  # a bolted foot has no pose

    # The point masses have no hip to push: refused with a warning, nothing changes.
    push = observer.publisher(Float64, "push/hip")
    observer.wait_for_subscribers("push/hip", processes=live)
    push.publish(Float64(data=10.0))
    observer.wait_for(lambda: "has no hip to push" in plant.stderr, processes=live,
                      what="the refusal")
    assert foot_status(diagnostics.wait_for(processes=live)[-1][1])["pushes"] == "0"
