"""MCAP recording of ROS 2 topics, readable by Foxglove and PlotJuggler (ROS-free part).

Messages arrive already CDR-serialized (an rclpy ``raw=True`` subscription), so recording is
a copy. Each channel carries a ``ros2msg`` schema: the message definition followed by the
definitions of every nested type, in the layout rosbag2 writes, found from the ``.msg`` files
installed under ``share/<package>/msg``.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import BinaryIO

__all__ = ["message_definition", "McapRecorder", "share_directories"]

_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}
_SEPARATOR = "=" * 80


def share_directories() -> list[Path]:
    """Where ``share/<package>/msg`` may live: AMENT_PREFIX_PATH entries, then this Python's
    prefix (the PyPI wheels install there)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    return [Path(p) / "share" for p in dict.fromkeys(prefixes)]


def _find_msg(package: str, name: str, roots: Iterable[Path]) -> Path:
    for root in roots:
        candidate = root / package / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"no definition of {package}/msg/{name} under share/ "
                            f"(searched {[str(r) for r in roots]})")


def _nested_types(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text, as 'pkg/Name'."""
    found: list[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if "=" in line.replace("<=", ""):
            continue  # a constant: TYPE NAME=VALUE
        field_type = line.split()[0]
        base = re.sub(r"\[.*\]$", "", field_type)
        base = re.sub(r"<=\d+$", "", base)
        if base in _PRIMITIVES or base.startswith("string<=") or base.startswith("wstring<="):
            continue
        if "/" not in base:
            base = "std_msgs/Header" if base == "Header" else f"{package}/{base}"
        found.append(base)
    return found


def message_definition(type_name: str, roots: Iterable[Path] | None = None) -> str:
    """ros2msg schema text for e.g. 'geometry_msgs/msg/PointStamped'."""
    roots = list(roots) if roots is not None else share_directories()
    package, _, name = type_name.partition("/msg/")
    if not name:
        raise ValueError(f"type name must look like pkg/msg/Name, got {type_name!r}")
    main = _find_msg(package, name, roots).read_text()
    parts = [main.rstrip("\n")]
    seen: set[str] = set()
    queue = _nested_types(main, package)
    while queue:
        nested = queue.pop(0)
        if nested in seen:
            continue
        seen.add(nested)
        pkg, sub = nested.split("/", 1)
        text = _find_msg(pkg, sub, roots).read_text()
        parts.append(f"{_SEPARATOR}\nMSG: {pkg}/{sub}\n{text.rstrip(chr(10))}")
        queue.extend(_nested_types(text, pkg))
    return "\n".join(parts) + "\n"


class McapRecorder:
    """Write CDR-serialized ROS 2 messages to an MCAP file (profile ros2)."""

    def __init__(self, stream: BinaryIO) -> None:
        from mcap.writer import Writer

        self._writer = Writer(stream)
        self._writer.start(profile="ros2", library="zmp_balance")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}

    def add_channel(self, topic: str, type_name: str) -> int:
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())
        channel = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self._schemas[type_name])
        self._channels[topic] = channel
        self._sequence[channel] = 0
        return channel

    def write(self, channel: int, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        sequence = self._sequence[channel]
        self._sequence[channel] = sequence + 1
        self._writer.add_message(channel_id=channel, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=sequence)

    def close(self) -> None:
        self._writer.finish()
