"""The benchmark's observer: a separate process that records, with DDS timestamps, every
``joint_states`` and ``joint_acceleration_command`` sample of the loop under test.

Run by :mod:`benchmarks.loop` as ``python -m benchmarks.observer OUT.npz``; it prints
``first-command`` once a command has arrived, records until SIGINT/SIGTERM, then writes the
arrays and exits 0.

Why DDS timestamps: rclpy hands a subscription callback the middleware's message info.
``source_timestamp`` is stamped by the writer inside ``publish()`` (so command periods taken
from it are the controller's own publishing periods, without transport or observer delays);
``received_timestamp`` is stamped by this process's DDS receive thread when the sample
arrives (so periods taken from it include the transport, as any receiver would see them).
Both are CLOCK_REALTIME of this one host, like the plant's header stamps. The callbacks do
nothing but append (raw, undeserialised bytes): the observer must not be the bottleneck.
Subscriptions are best-effort (like the plant's, so the publishers do no extra reliable-
protocol work for the observer) with a deep history, so a late observer loses no sample.
"""

from __future__ import annotations

import json
import signal
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from zmp_balance.nodes.common import make_executor

OBSERVER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                          history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)

STAMP_SEPARATOR = "@"
"""The controller's command label is ``joints@<sec>.<nanosec>``: the header stamp of the
joint_states sample the command was computed from (see zmp_balance.nodes.controller)."""


def parse_label_stamp(label: str) -> int:
    """The stamp in a command's ``layout.dim[0].label`` in ns, or -1 if it carries none."""
    _, sep, stamp = label.partition(STAMP_SEPARATOR)
    if not sep:
        return -1
    sec, _, nanosec = stamp.partition(".")
    try:
        return int(sec) * 1_000_000_000 + int(nanosec)
    except ValueError:
        return -1


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m benchmarks.observer OUT.npz", file=sys.stderr)
        return 2
    out = argv[0]
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, _interrupt)
    node = rclpy.create_node("benchmark_observer")
    commands: list[tuple[bytes, int, int, int, int]] = []
    states: list[tuple[bytes, int, int]] = []
    now = time.time_ns
    announced = []

    def on_command(raw: bytes, info: dict) -> None:
        commands.append((raw, info["source_timestamp"], info["received_timestamp"], now(),
                         info["publication_sequence_number"]))
        if not announced:
            announced.append(True)
            print("first-command", flush=True)

    def on_state(raw: bytes, info: dict) -> None:
        states.append((raw, info["source_timestamp"], info["received_timestamp"]))

    node.create_subscription(Float64MultiArray, "joint_acceleration_command", on_command,
                             OBSERVER_QOS, raw=True)
    node.create_subscription(JointState, "joint_states", on_state, OBSERVER_QOS, raw=True)
    diagnostics: list[tuple[int, bytes]] = []
    node.create_subscription(DiagnosticArray, "diagnostics",
                             lambda raw: diagnostics.append((now(), raw)),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
                             raw=True)
    executor = make_executor()  # $ZMP_BALANCE_EXECUTOR, like the nodes under test
    executor.add_node(node)
    try:
        executor.spin()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    cmd_stamp = np.empty(len(commands), dtype=np.int64)
    cmd_u = np.empty((len(commands), 2))
    for i, (raw, *_rest) in enumerate(commands):
        msg = deserialize_message(raw, Float64MultiArray)
        cmd_stamp[i] = parse_label_stamp(msg.layout.dim[0].label) if msg.layout.dim else -1
        cmd_u[i] = list(msg.data[:2]) if len(msg.data) >= 2 else (np.nan, np.nan)
    js_stamp = np.empty(len(states), dtype=np.int64)
    for i, (raw, *_rest) in enumerate(states):
        stamp = deserialize_message(raw, JointState).header.stamp
        js_stamp[i] = stamp.sec * 1_000_000_000 + stamp.nanosec

    def column(rows, index):
        return np.array([r[index] for r in rows], dtype=np.int64)

    diag_rows = []
    for received, raw in diagnostics:
        msg = deserialize_message(raw, DiagnosticArray)
        if msg.status:
            diag_rows.append(json.dumps({"received": received, **{
                kv.key: kv.value for kv in msg.status[0].values}}))
    np.savez(out, diagnostics=np.array(diag_rows, dtype=str),
             cmd_source=column(commands, 1), cmd_received=column(commands, 2),
             cmd_python=column(commands, 3), cmd_seq=column(commands, 4), cmd_stamp=cmd_stamp,
             cmd_u=cmd_u, js_source=column(states, 1), js_received=column(states, 2),
             js_stamp=js_stamp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
