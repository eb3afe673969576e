"""The plant publishes joint_states, zmp/measured and foot/wrench as CDR bytes re-filled in
place (CdrTemplate): rclpy's own deserialization must read back every stamp and number, for
every frame_id length (the alignment of the doubles depends on it) and any joint names."""

from __future__ import annotations

import math

import pytest
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from zmp_balance.nodes.wire import CdrTemplate, field_setter

VALUES = (0.0, -0.0, 0.1234567890123, -686.7, 1e300, -1e-300, 3.0e-5, math.pi)
STAMPS = ((0, 0), (1_797_286_338, 123_456_789), (2**31 - 1, 999_999_999))


@pytest.mark.parametrize("length", range(0, 12))
def test_wrench_bytes_read_back_by_rclpy(length: int) -> None:
    msg = WrenchStamped()
    msg.header.frame_id = "f" * length
    template = CdrTemplate(msg, [field_setter("wrench", p, a) for p in ("force", "torque")
                                 for a in "xyz"])
    for sec, nanosec in STAMPS:
        values = VALUES[:3] + VALUES[-3:]
        out = deserialize_message(template.pack(sec, nanosec, values), WrenchStamped)
        assert (out.header.stamp.sec, out.header.stamp.nanosec) == (sec, nanosec)
        assert out.header.frame_id == "f" * length
        w = out.wrench
        got = (w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z)
        assert got == values  # bit for bit: the same doubles


@pytest.mark.parametrize("names", [("ankle_pitch", "waist_pitch"), ("a", "bc"),
                                   ("left_ankle_pitch_joint", "w")])
def test_joint_state_bytes_read_back_by_rclpy(names) -> None:
    msg = JointState()
    msg.name = list(names)
    msg.position = [0.0, 0.0]
    msg.velocity = [0.0, 0.0]
    template = CdrTemplate(msg, [field_setter("position", 0), field_setter("position", 1),
                                 field_setter("velocity", 0), field_setter("velocity", 1)])
    for sec, nanosec in STAMPS:
        for k in range(len(VALUES) - 3):
            values = VALUES[k:k + 4]
            out = deserialize_message(template.pack(sec, nanosec, values), JointState)
            assert (out.header.stamp.sec, out.header.stamp.nanosec) == (sec, nanosec)
            assert list(out.name) == list(names)
            assert (*out.position, *out.velocity) == values
            assert len(out.effort) == 0


@pytest.mark.parametrize("length", range(0, 10))
def test_point_bytes_read_back_by_rclpy(length: int) -> None:
    msg = PointStamped()
    msg.header.frame_id = "b" * length
    template = CdrTemplate(msg, [field_setter("point", "x")])
    for x in VALUES:
        out = deserialize_message(template.pack(5, 6, (x,)), PointStamped)
        assert out.point.x == x and out.point.y == 0.0 and out.point.z == 0.0
        assert (out.header.stamp.sec, out.header.stamp.nanosec) == (5, 6)
