"""The benchmark's observer: a separate process that records, with DDS timestamps, every
``joint_states`` and ``joint_acceleration_command`` sample of the loop under test.

Run by :mod:`benchmarks.loop` as ``python -m benchmarks.observer OUT.npz [PRIORITY]``
(PRIORITY > 0: its DDS receive threads run SCHED_FIFO at it, so receive times are the
samples' arrival, not this process's turn on a busy CPU); it prints
``first-command`` once a command has arrived, records until SIGINT/SIGTERM, then writes the
arrays and exits 0.

Why DDS timestamps: taking a sample gives the middleware's message info.
``source_timestamp`` is stamped by the writer inside ``publish()`` (so command periods taken
from it are the controller's own publishing periods, without transport or observer delays);
``received_timestamp`` is stamped by this process's DDS receive thread when the sample
arrives (so periods taken from it include the transport, as any receiver would see them).
Both are CLOCK_REALTIME of this one host, like the plant's header stamps. The observer does
not spin an executor: it drains its subscriptions every POLL_PERIOD (raw, undeserialised
bytes; deserialised after the run), so it costs little CPU on the machine it measures.
Subscriptions are best-effort (like the plant's, so the publishers do no extra reliable-
protocol work for the observer) with a deep history, so no sample is lost between drains.
"""

from __future__ import annotations

import json
import os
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

OBSERVER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                          history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)

POLL_PERIOD = 0.02
"""Seconds between two drains of the subscriptions (the history holds 1000 samples)."""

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


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) not in (1, 2):
        print("usage: python -m benchmarks.observer OUT.npz [SCHED_FIFO_PRIORITY]",
              file=sys.stderr)
        return 2
    out = argv[0]
    priority = int(argv[1]) if len(argv) > 1 else 0
    if priority > 0:  # before rclpy.init and the node: the DDS threads inherit it
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    # A flag, never an exception: a KeyboardInterrupt raised inside a drain (a subscription
    # handle held) left destroy_node() waiting for that handle forever.
    stop = []
    signal.signal(signal.SIGINT, lambda signum, frame: stop.append(signum))
    signal.signal(signal.SIGTERM, lambda signum, frame: stop.append(signum))
    node = rclpy.create_node("benchmark_observer")
    commands: list[tuple[bytes, int, int, int, int]] = []
    states: list[tuple[bytes, int, int]] = []
    diagnostics: list[tuple[int, bytes]] = []
    unused = print  # the subscriptions are drained below, never dispatched by an executor
    command_sub = node.create_subscription(Float64MultiArray, "joint_acceleration_command",
                                           unused, OBSERVER_QOS, raw=True)
    state_sub = node.create_subscription(JointState, "joint_states", unused, OBSERVER_QOS,
                                         raw=True)
    diagnostics_sub = node.create_subscription(
        DiagnosticArray, "diagnostics", unused,
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE), raw=True)
    if priority > 0:
        # The DDS receive threads (which stamp received_timestamp) keep SCHED_FIFO; this
        # thread's draining goes back to normal scheduling, so it never delays the loop.
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))

    def drain(subscription) -> list[tuple[bytes, dict]]:
        taken_all = []
        with subscription.handle:
            while (taken := subscription.handle.take_message(subscription.msg_type, True)):
                taken_all.append(taken)
        return taken_all

    announced = False
    try:
        while not stop:
            # Poll, do not spin: the samples wait in the deep DDS history with their
            # timestamps, so waking up once per POLL_PERIOD costs a fraction of a wake-up per
            # sample and the observer barely loads the machine it measures.
            time.sleep(POLL_PERIOD)
            for raw, info in drain(command_sub):
                commands.append((raw, info["source_timestamp"], info["received_timestamp"],
                                 time.time_ns(), info["publication_sequence_number"]))
            for raw, info in drain(state_sub):
                states.append((raw, info["source_timestamp"], info["received_timestamp"]))
            for raw, _ in drain(diagnostics_sub):
                diagnostics.append((time.time_ns(), raw))
            if commands and not announced:
                announced = True
                print("first-command", flush=True)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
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
