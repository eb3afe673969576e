"""Messages on the wire: reading the controller's inputs straight from their CDR bytes, and
writing the plant simulator's outputs into a serialized template.

The controller subscribes to zmp/measured and the foot wrenches raw and reads the few numbers
it needs in place (:func:`point_stamped_x`, :func:`point_stamped_xy`,
:func:`wrench_stamped_fields`); the plant simulator publishes its high-rate messages as a
:class:`CdrTemplate` re-stamped and re-filled in place. Both skip rclpy's conversion of every
field between Python and C, a third to a half of those callbacks' cost
(docs/performance.md). The readers are ROS-free; the template serializes its message once
with rclpy.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

__all__ = ["CdrTemplate", "field_setter", "point_stamped_x", "point_stamped_xy",
           "wrench_stamped_fields"]

_CDR_UINT32 = {0: struct.Struct(">I"), 1: struct.Struct("<I")}
_CDR_FLOAT64 = {0: struct.Struct(">d"), 1: struct.Struct("<d")}


def point_stamped_x(raw: bytes) -> float:
    """``point.x`` of a serialized geometry_msgs/PointStamped, read in place.

    Plain CDR (XCDR1, as rmw_fastrtps writes it): a 4-byte encapsulation header (bytes 0x00
    0x00 big-, 0x00 0x01 little-endian), header.stamp (int32 sec, uint32 nanosec),
    header.frame_id (uint32 length including the NUL, then the bytes), point.x, y, z
    (float64, 8-byte aligned counting from the end of the encapsulation header). Reading one
    double instead of building PointStamped, Header, Time, str and Point takes about 1.5 % of
    a core off the controller at 1 kHz (docs/performance.md). ValueError for any other
    encoding or a short buffer: the caller then deserializes the message.
    """
    little, offset = _point_offset(raw)
    return _CDR_FLOAT64[little].unpack_from(raw, offset)[0]


def _header_end(raw: bytes) -> tuple[int, int]:
    """(byte order, offset just past header.frame_id's bytes) of a plain CDR stamped message;
    ValueError for another encoding."""
    if len(raw) < 16 or raw[0] != 0 or raw[1] > 1:
        raise ValueError("not a plain CDR buffer")
    little = raw[1]
    (length,) = _CDR_UINT32[little].unpack_from(raw, 12)
    return little, 16 + length


def _aligned(offset: int) -> int:
    """``offset`` rounded up to a float64 boundary (counted from the end of the 4-byte
    encapsulation header)."""
    return offset + (-(offset - 4) % 8)


def _point_offset(raw: bytes) -> tuple[int, int]:
    """(byte order, offset of point.x) of a serialized PointStamped; ValueError if short."""
    little, end = _header_end(raw)
    offset = _aligned(end)
    if offset + 24 > len(raw):
        raise ValueError("buffer too short for a PointStamped")
    return little, offset


_CDR_XY = {0: struct.Struct(">2d"), 1: struct.Struct("<2d")}


def point_stamped_xy(raw: bytes) -> tuple[float, float]:
    """(point.x, point.y) of a serialized PointStamped, read in place (the layout of
    :func:`point_stamped_x`); ValueError as there."""
    little, offset = _point_offset(raw)
    return _CDR_XY[little].unpack_from(raw, offset)


_CDR_SIX = {0: struct.Struct(">6d"), 1: struct.Struct("<6d")}
_CDR_STAMP = {0: struct.Struct(">iI"), 1: struct.Struct("<iI")}


def wrench_stamped_fields(raw: bytes) -> tuple[int, int, str, tuple[float, ...]]:
    """(stamp sec, nanosec, header.frame_id, (f_x, f_y, f_z, τ_x, τ_y, τ_z)) of a serialized
    geometry_msgs/WrenchStamped, read in place (the layout of :func:`point_stamped_x`, with
    six float64 after the header). ValueError for another encoding, a short buffer or a
    frame_id that is not NUL-terminated UTF-8: the caller then deserializes the message."""
    little, offset = _header_end(raw)
    sec, nanosec = _CDR_STAMP[little].unpack_from(raw, 4)
    if offset == 16 or offset > len(raw) or raw[offset - 1] != 0:
        raise ValueError("bad frame_id string")
    frame_id = raw[16:offset - 1].decode()
    offset = _aligned(offset)
    if offset + 48 > len(raw):
        raise ValueError("buffer too short for a WrenchStamped")
    return sec, nanosec, frame_id, _CDR_SIX[little].unpack_from(raw, offset)


class CdrTemplate:
    """A message serialized once by rclpy, then re-stamped and re-filled in place.

    ``slots`` are setters: each one stores a sentinel double into the message; the offsets of
    the sentinels in rclpy's serialization are where :meth:`pack` writes the values (in the
    buffer's own byte order). The stamp is the first field of a stamped message: int32 sec,
    uint32 nanosec right after the 4-byte encapsulation header. Publishing these bytes costs
    a third of publishing the message (no Python-to-C conversion of every field).
    """

    def __init__(self, msg: Any, slots: Sequence[Any]) -> None:
        sentinels = [float.fromhex(f"0x1.5a5a5a5a5a5a{i:x}p-1000") for i in range(len(slots))]
        for slot, value in zip(slots, sentinels, strict=True):
            slot(msg, value)
        from rclpy.serialization import serialize_message

        raw = serialize_message(msg)
        if raw[0] != 0 or raw[1] > 1:
            raise ValueError("not a plain CDR buffer")
        order = "<" if raw[1] else ">"
        self._stamp = struct.Struct(order + "iI")
        self._double = struct.Struct(order + "d")
        self.offsets = []
        for value in sentinels:
            pattern = self._double.pack(value)
            offset = raw.find(pattern)
            if offset < 0 or raw.find(pattern, offset + 1) >= 0:
                raise ValueError("sentinel not found exactly once")
            self.offsets.append(offset)
        self.buffer = bytearray(raw)

    def pack(self, sec: int, nanosec: int, values: Sequence[float]) -> bytes:
        buffer, pack = self.buffer, self._double.pack_into
        self._stamp.pack_into(buffer, 4, sec, nanosec)
        for offset, value in zip(self.offsets, values, strict=True):
            pack(buffer, offset, value)
        return bytes(buffer)


def field_setter(*path: str | int):
    """A setter of the message field at ``path`` (attribute names, an index last), the slots
    of a :class:`CdrTemplate`: ``field_setter("wrench", "force", "x")``,
    ``field_setter("position", 0)``."""
    def set_slot(msg: Any, value: float) -> None:
        target = msg
        for part in path[:-1]:
            target = getattr(target, part)
        last = path[-1]
        if isinstance(last, int):
            target[last] = value
        else:
            setattr(target, last, value)
    return set_slot
