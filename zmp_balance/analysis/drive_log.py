"""A drive identification recording read from an MCAP or a CSV file (``zmp_analysis identify``).

**MCAP** (ros2 bag ``-s mcap``, the demo's ``closed_loop.mcap``, or any ``ros2`` profile
file): the joint states on ``/joint_states`` (sensor_msgs/msg/JointState, joints by name) and
the command on one topic (std_msgs/msg/Float64MultiArray, ``data`` one entry per commanded
joint, in the command's order; default ``/joint_position_command`` or
``/joint_velocity_command``). The payloads are CDR, read with rclpy's
``deserialize_message``. The commanded joints' names are ``joints`` if given, else the first
joint state's names, whose count must then be the command's. Times: a command at its log time
(when the recorder received it: Float64MultiArray has no stamp); a joint state at its header
stamp (when it was sampled) when the stamps are on the recorder's clock (log time − stamp
between −0.1 and 1 s in the median), else at its log time too (stamps of zero or from a
simulated clock). A directory (what ``ros2 bag record`` writes) is read through its one
``.mcap`` file; a file cut short (a recorder killed before it wrote the summary) gives the
messages before the cut.

**CSV**: a header row, then one row per sample; columns ``t`` [s], then per joint
``<joint>.position`` [rad], ``<joint>.velocity`` [rad/s] and ``<joint>.command`` [rad or
rad/s: the setpoint sent at t]; other columns are ignored. An empty cell is no sample: a row
may hold a joint state, a command or both, so states and commands may come at their own
times. The joints are those with a ``.command`` column, in column order, or ``joints``.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from zmp_balance.analysis.identify import DriveLog, IdentificationError

__all__ = ["CSV_COLUMNS", "DEFAULT_COMMAND_TOPICS", "STATE_TOPIC", "read_csv", "read_drive_log",
           "read_mcap"]

STATE_TOPIC = "/joint_states"
DEFAULT_COMMAND_TOPICS = {"position": "/joint_position_command",
                          "velocity": "/joint_velocity_command"}
CSV_COLUMNS = ("position", "velocity", "command")
_STATE_TYPE = "sensor_msgs/msg/JointState"
_COMMAND_TYPE = "std_msgs/msg/Float64MultiArray"
_CSV_LAYOUT = ("t, then per joint <joint>.position, <joint>.velocity, <joint>.command "
               "(docs/command_interfaces.md)")


def read_drive_log(path: str | Path, interface: str, joints: Sequence[str] | None = None,
                   command_topic: str | None = None, joints_option: str = "--joints"
                   ) -> DriveLog:
    """The recording at ``path`` (.mcap or a directory holding one, or .csv); errors name
    ``joints_option`` for ``joints`` (where the names came from)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"--input '{path}' does not exist")
    if path.is_dir():
        found = sorted(path.glob("*.mcap"))
        if len(found) != 1:
            raise IdentificationError(f"--input '{path}': a directory must hold exactly one "
                                      f".mcap file (a ros2 bag), found {len(found)}")
        path = found[0]
    suffix = path.suffix.lower()
    if suffix == ".csv":
        if command_topic is not None:
            raise IdentificationError(f"--command-topic {command_topic!r}: only for an MCAP "
                                      f"input, '{path}' is a CSV")
        return read_csv(path, joints, joints_option)
    if suffix == ".mcap":
        return read_mcap(path, command_topic or DEFAULT_COMMAND_TOPICS[interface], joints,
                         joints_option=joints_option)
    raise IdentificationError(f"--input '{path}': must be an .mcap file (or a ros2 bag "
                              f"directory) or a .csv file")


# --------------------------------------------------------------------------------------------
# MCAP


def _topic(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def read_mcap(path: str | Path, command_topic: str, joints: Sequence[str] | None = None,
              state_topic: str = STATE_TOPIC, joints_option: str = "--joints") -> DriveLog:
    """Joint states and commands of an MCAP file (module docstring)."""
    import struct

    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader

    try:
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
    except ImportError as error:  # pragma: no cover - the package depends on rclpy
        raise IdentificationError(f"--input '{path}': reading CDR needs rclpy and the ROS 2 "
                                  f"messages ({error}); or give a CSV") from None
    command_topic, state_topic = _topic(command_topic), _topic(state_topic)
    topics: dict[str, str] = {}
    raw: dict[str, list[tuple[int, bytes]]] = {state_topic: [], command_topic: []}
    damage = ""
    try:
        # Record by record from the start: a recording cut short (a killed recorder, no
        # summary at the end) still gives what it holds.
        with open(path, "rb") as stream:
            reader = NonSeekingReader(stream)
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                topics[channel.topic] = schema.name if schema is not None else ""
                if channel.topic in raw:
                    raw[channel.topic].append((message.log_time, message.data))
    except (McapError, EOFError, OSError, struct.error, ValueError) as error:
        damage = " ".join(str(error).split()) or type(error).__name__
        if not topics:
            raise IdentificationError(f"--input '{path}': not a readable MCAP file ({damage})"
                                      ) from None
    for topic, option, wanted in ((state_topic, "--input", _STATE_TYPE),
                                  (command_topic, "--command-topic", _COMMAND_TYPE)):
        found = topics.get(topic, "")
        if found and found != wanted:
            raise IdentificationError(f"{option} {topic!r}: {found} in '{path}', must be "
                                      f"{wanted}")
    states: list[tuple[int, int, list[str], Sequence[float], Sequence[float]]] = []
    commands: list[tuple[int, Sequence[float]]] = []
    try:
        for log_time, data in raw[state_topic]:
            msg = deserialize_message(data, JointState)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            states.append((log_time, stamp, list(msg.name), msg.position, msg.velocity))
        for log_time, data in raw[command_topic]:
            commands.append((log_time, deserialize_message(data, Float64MultiArray).data))
    except (RuntimeError, ValueError, TypeError) as error:
        raise IdentificationError(f"--input '{path}': a message is not valid CDR of its type "
                                  f"({' '.join(str(error).split())})") from None
    listed = ", ".join(sorted(topics)) or "none"
    if not commands:
        raise IdentificationError(f"--command-topic {command_topic!r}: no message on it in "
                                  f"'{path}' (topics: {listed})")
    if not states:
        raise IdentificationError(f"--input '{path}': no message on {state_topic} "
                                  f"(topics: {listed})")
    width = len(commands[0][1])
    if joints is None:
        names = tuple(states[0][2])
        if len(names) != width:
            raise IdentificationError(
                f"--joints: not given, and {state_topic} names {len(names)} joints "
                f"({', '.join(names)}) while {command_topic} has {width} values: give the "
                f"commanded joints in the command's order (--joints a,b,...) or --params")
    else:
        names = tuple(joints)
        if len(names) != width:
            raise IdentificationError(f"{joints_option} {','.join(names)!r}: {len(names)} joints, "
                                      f"but {command_topic} has {width} values per message")
    bad = next((i for i, (_, data) in enumerate(commands) if len(data) != width), None)
    if bad is not None:
        raise IdentificationError(f"--command-topic {command_topic!r}: message {bad} has "
                                  f"{len(commands[bad][1])} values, the first had {width}")
    seen = set().union(*(set(s[2]) for s in states))
    missing = [n for n in names if n not in seen]
    if missing:
        raise IdentificationError(f"{joints_option} {','.join(names)!r}: {', '.join(missing)} not "
                                  f"in {state_topic} (it names {', '.join(sorted(seen))})")

    log_ns = np.array([s[0] for s in states], dtype=np.int64)
    stamp_ns = np.array([s[1] for s in states], dtype=np.int64)
    lag = float(np.median(log_ns - stamp_ns)) * 1e-9
    if np.all(stamp_ns > 0) and -0.1 <= lag <= 1.0:
        state_ns, base = stamp_ns, f"at their header stamps (received {lag * 1e3:.3g} ms later)"
    else:
        state_ns, base = log_ns, "at their log (receive) time: header stamps not on its clock"
    command_ns = np.array([c[0] for c in commands], dtype=np.int64)
    origin = int(min(state_ns.min(), command_ns.min()))
    position = np.full((len(states), len(names)), np.nan)
    velocity = np.full_like(position, np.nan)
    for row, (_, _, msg_names, pos, vel) in enumerate(states):
        index = {name: i for i, name in enumerate(msg_names)}
        for j, name in enumerate(names):
            i = index.get(name)
            if i is None:
                continue
            if i < len(pos):
                position[row, j] = pos[i]
            if i < len(vel):
                velocity[row, j] = vel[i]
    command = np.array([list(data) for _, data in commands], dtype=float)
    return DriveLog(
        names=names, state_time=(state_ns - origin) * 1e-9, position=position,
        velocity=velocity, command_time=(command_ns - origin) * 1e-9, command=command,
        source=str(path),
        notes=(f"{state_topic}: {len(states)} joint states, {base}",
               f"{command_topic}: {len(commands)} commands, at their log time",
               *([f"cut short or damaged ({damage}): what came before it"] if damage else [])))


# --------------------------------------------------------------------------------------------
# CSV


def read_csv(path: str | Path, joints: Sequence[str] | None = None,
             joints_option: str = "--joints") -> DriveLog:
    """Joint states and commands of a CSV file (module docstring)."""
    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8-sig") as stream:
            rows = list(csv.reader(stream))
    except (UnicodeDecodeError, csv.Error) as error:
        raise IdentificationError(f"--input '{path}': not a readable CSV text file "
                                  f"({' '.join(str(error).split())})") from None
    if not rows:
        raise IdentificationError(f"--input '{path}': empty; the CSV layout: {_CSV_LAYOUT}")
    header = [cell.strip() for cell in rows[0]]
    if "t" not in header:
        raise IdentificationError(f"--input '{path}': no column 't'; the CSV layout: "
                                  f"{_CSV_LAYOUT}")
    column = {name: i for i, name in enumerate(header)}
    commanded = [name[:-len(".command")] for name in header if name.endswith(".command")]
    names = tuple(joints) if joints is not None else tuple(commanded)
    if not names:
        raise IdentificationError(f"--input '{path}': no '<joint>.command' column; the CSV "
                                  f"layout: {_CSV_LAYOUT}")
    absent = [f"{n}.{kind}" for n in names for kind in CSV_COLUMNS if f"{n}.{kind}" not in column]
    if absent:
        option = joints_option if joints is not None else "--input"
        value = ",".join(names) if joints is not None else str(path)
        raise IdentificationError(f"{option} {value!r}: no column {', '.join(absent)}; the CSV "
                                  f"layout: {_CSV_LAYOUT}")
    wanted = ["t"] + [f"{n}.{kind}" for kind in CSV_COLUMNS for n in names]
    data = np.full((len(rows) - 1, len(wanted)), np.nan)
    for r, row in enumerate(rows[1:]):
        for k, name in enumerate(wanted):
            i = column[name]
            cell = row[i].strip() if i < len(row) else ""
            if not cell:
                continue
            try:
                value = float(cell)
            except ValueError:
                raise IdentificationError(f"--input '{path}': row {r + 2}, column '{name}': "
                                          f"{cell!r} is not a number") from None
            if not math.isfinite(value):
                raise IdentificationError(f"--input '{path}': row {r + 2}, column '{name}': "
                                          f"{cell!r} is not finite")
            data[r, k] = value
    t = data[:, 0]
    if np.any(np.isnan(t)):
        row = int(np.flatnonzero(np.isnan(t))[0]) + 2
        raise IdentificationError(f"--input '{path}': row {row} has no time 't'")
    if np.any(np.diff(t) < 0.0):
        row = int(np.flatnonzero(np.diff(t) < 0.0)[0]) + 3
        raise IdentificationError(f"--input '{path}': row {row}: 't' must not decrease")
    j = len(names)
    return DriveLog(names=names, state_time=t, position=data[:, 1:1 + j],
                    velocity=data[:, 1 + j:1 + 2 * j], command_time=t,
                    command=data[:, 1 + 2 * j:1 + 3 * j],
                    source=str(path),
                    notes=(f"{len(t)} rows; joints {', '.join(names)}",))
