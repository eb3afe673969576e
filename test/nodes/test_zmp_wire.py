"""The controller reads zmp/measured's x straight from the CDR bytes (point_stamped_x):
it must agree with rclpy's own deserialization for every frame_id length (the alignment of x
depends on it) and refuse what it cannot read, so the node falls back to deserializing."""

from __future__ import annotations

import math
import struct

import pytest
from geometry_msgs.msg import PointStamped
from rclpy.serialization import deserialize_message, serialize_message

from zmp_balance.nodes.wire import point_stamped_x

VALUES = (0.0, -0.0, 0.1234567890123, -0.05, 1e300, -1e-300, math.inf, -math.inf)


def _message(frame_id: str, x: float) -> PointStamped:
    msg = PointStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_797_286_338, 123_456_789
    msg.header.frame_id = frame_id
    msg.point.x, msg.point.y, msg.point.z = x, 7.0, -3.0
    return msg


@pytest.mark.parametrize("length", range(0, 18))
def test_x_agrees_with_rclpy_for_every_frame_id_length(length: int) -> None:
    for x in VALUES:
        raw = serialize_message(_message("f" * length, x))
        expected = deserialize_message(raw, PointStamped).point.x
        got = point_stamped_x(raw)
        assert struct.pack("<d", got) == struct.pack("<d", expected)  # bit-exact, -0.0 too


def test_nan_comes_through_as_nan() -> None:
    assert math.isnan(point_stamped_x(serialize_message(_message("base_footprint", math.nan))))


def test_big_endian_buffer_built_by_hand() -> None:
    # Encapsulation CDR_BE, stamp, frame_id "ab" (length 3 with the NUL), then padding to the
    # 8-byte boundary counted after the 4-byte header: 4 + 8 + 4 + 3 = 19 -> 24 (5 bytes pad).
    body = struct.pack(">iI", 5, 6) + struct.pack(">I", 3) + b"ab\0"
    body += b"\0" * (-len(body) % 8)
    raw = b"\x00\x00\x00\x00" + body + struct.pack(">ddd", 0.075, 1.0, 2.0)
    assert point_stamped_x(raw) == 0.075


@pytest.mark.parametrize("raw", [
    b"",
    b"\x00\x01\x00\x00",
    b"\x00\x07\x00\x00" + bytes(40),  # XCDR2 little-endian: another alignment rule
    serialize_message(_message("base_footprint", 0.1))[:-20],  # truncated
])
def test_refuses_what_it_cannot_read(raw: bytes) -> None:
    with pytest.raises(ValueError):
        point_stamped_x(raw)
