"""A recording node for tests whose nodes run in network namespaces (the test process cannot
join them): run it with ``ip netns exec``. It publishes a ZMP reference, records commands,
diagnostics and the measured ZMP with arrival times, and writes them as one JSON document.

    python test/reliability/reliability_probe.py --out FILE --duration S [--reference X] \
        [--go FILE] --ros-args ...

It writes FILE.ready once it sees both ends of the loop: commands from the controller and
measured ZMP samples from the plant side (its own ZMP subscription has matched across the
link: under packet loss that can take seconds longer than the controller's). With ``--go`` it
then waits until that file exists (the caller creates it once the plant follows the commands:
a step sent before then winds the controller's integrators up against a plant that does not
move). Then it publishes the reference, writes FILE.stepped and records for ``--duration``
seconds from that moment.

Each command's ``layout.dim[0].label`` (``joints@<sec>.<nanosec>``, the stamp of the joint
state it was computed from) gives ``command_age``: its arrival wall time here minus that stamp
(plant and probe share the host's clock): the sensor-to-command latency of the loop plus this
probe's own lateness (a stalled probe reads a backlog of commands late), so an upper bound.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--duration", type=float, required=True)
    parser.add_argument("--reference", type=float, default=None)
    parser.add_argument("--go", default=None, help="publish the reference once this file exists")
    options = parser.parse_args(argv[:len(argv) - len(ros_args)])
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = rclpy.create_node("probe")
    record: dict = {"commands": [], "command_age": [], "diagnostics": [], "zmp": [],
                    "zmp_stamp": []}
    start = time.monotonic()
    record["wall_start"] = time.time()  # to place the other processes' log lines
    record["monotonic_start"] = start  # the host's CLOCK_MONOTONIC: to place the caller's events

    def stamp() -> float:
        return time.monotonic() - start

    def on_command(msg: Float64MultiArray) -> None:
        now = stamp()
        record["commands"].append([now, *msg.data])
        label = msg.layout.dim[0].label if msg.layout.dim else ""
        if label.startswith("joints@"):
            sec, _, nanosec = label[len("joints@"):].partition(".")
            try:
                age = time.time() - (int(sec) + int(nanosec) * 1e-9)
            except ValueError:
                return
            record["command_age"].append([now, age])

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(Float64MultiArray, "joint_acceleration_command", on_command, qos)
    # Best effort for the ZMP (as the controller takes it): under loss a reliable reader gets
    # repaired samples late, and their arrival times would misplace the response in time.
    def on_zmp(msg: PointStamped) -> None:
        record["zmp"].append([stamp(), msg.point.x])
        # the plant's stamp: tells a sample held up on the way (arrival gap, stamps continuous)
        # from one never sent or lost (stamps jump)
        record["zmp_stamp"].append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)

    node.create_subscription(PointStamped, "zmp/measured", on_zmp,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(
        DiagnosticArray, "diagnostics",
        lambda m: record["diagnostics"].append(
            [stamp(), {kv.key: kv.value for kv in m.status[0].values}]) if m.status else None,
        qos)
    reference = node.create_publisher(PointStamped, "zmp/reference", 10)

    def publish_reference() -> None:
        if "loop_seen" not in record:
            if not (record["commands"] and len(record["zmp"]) >= 10):
                return
            record["loop_seen"] = stamp()
            with open(options.out + ".ready", "w") as ready:
                ready.write(f"{record['loop_seen']}\n")
        if options.go is not None and not os.path.exists(options.go):
            return
        if options.reference is not None:
            msg = PointStamped()
            msg.header.frame_id = "base_footprint"
            msg.point.x = options.reference
            reference.publish(msg)
        if "reference_sent" not in record:
            record["reference_sent"] = stamp()
            with open(options.out + ".stepped", "w") as stepped:  # the caller times from it
                stepped.write(f"{record['reference_sent']}\n")

    node.create_timer(0.1, publish_reference)  # repeated: survives loss and late matching
    try:
        while "reference_sent" not in record or stamp() < record["reference_sent"] + \
                options.duration:
            rclpy.spin_once(node, timeout_sec=0.05)
    except KeyboardInterrupt:
        pass
    finally:
        with open(options.out, "w") as out:
            json.dump(record, out)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
