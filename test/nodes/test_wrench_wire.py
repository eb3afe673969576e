"""The controller reads foot wrenches straight from the CDR bytes (wrench_stamped_fields): it
must agree with rclpy's own deserialization for every frame_id length (the alignment of the
doubles depends on it) and refuse what it cannot read, so the node falls back to
deserializing."""

from __future__ import annotations

import math
import struct

import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message

from zmp_balance.nodes.wire import wrench_stamped_fields

VALUES = (0.0, -0.0, 0.1234567890123, -686.7, 1e300, -1e-300, math.inf, -math.inf)


def _message(frame_id: str, values) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_797_286_338, 123_456_789
    msg.header.frame_id = frame_id
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = values
    return msg


@pytest.mark.parametrize("length", range(0, 18))
def test_fields_agree_with_rclpy_for_every_frame_id_length(length: int) -> None:
    for i in range(len(VALUES)):
        values = tuple(VALUES[(i + k) % len(VALUES)] for k in range(6))
        raw = serialize_message(_message("f" * length, values))
        msg = deserialize_message(raw, WrenchStamped)
        f, t = msg.wrench.force, msg.wrench.torque
        sec, nanosec, frame, got = wrench_stamped_fields(raw)
        assert (sec, nanosec, frame) == (msg.header.stamp.sec, msg.header.stamp.nanosec,
                                         msg.header.frame_id)
        want = (f.x, f.y, f.z, t.x, t.y, t.z)
        assert struct.pack("<6d", *got) == struct.pack("<6d", *want)  # bit-exact, -0.0 too


def test_nan_and_a_non_ascii_frame_come_through() -> None:
    _, _, frame, got = wrench_stamped_fields(serialize_message(
        _message("fuß_ft", (math.nan, 0.0, 1.0, 0.0, 0.0, 0.0))))
    assert frame == "fuß_ft" and math.isnan(got[0])


def test_big_endian_buffer_built_by_hand() -> None:
    # CDR_BE, stamp, frame_id "ab" (3 bytes with the NUL), padding to the 8-byte boundary
    # counted after the 4-byte header: 4 + 8 + 4 + 3 = 19 -> 24, then six doubles.
    body = struct.pack(">iI", 5, 6) + struct.pack(">I", 3) + b"ab\0"
    body += b"\0" * (-len(body) % 8)
    raw = b"\x00\x00\x00\x00" + body + struct.pack(">6d", 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert wrench_stamped_fields(raw) == (5, 6, "ab", (1.0, 2.0, 3.0, 4.0, 5.0, 6.0))


@pytest.mark.parametrize("raw", [
    b"",
    b"\x00\x01\x00\x00",
    b"\x00\x07\x00\x00" + bytes(80),  # XCDR2 little-endian: another alignment rule
    b"\x00\x01\x00\x00" + bytes(8) + struct.pack("<I", 1000) + bytes(60),  # string too long
    serialize_message(_message("foot_ft", (0.0,) * 6))[:-20],  # truncated
])
def test_refuses_what_it_cannot_read(raw: bytes) -> None:
    with pytest.raises(ValueError):
        wrench_stamped_fields(raw)
