"""A recording node for tests whose nodes run in network namespaces (the test process cannot
join them): run it with ``ip netns exec``. It publishes a ZMP reference, records commands,
diagnostics and the measured ZMP with arrival times, and writes them as one JSON document.

    python test/reliability/reliability_probe.py --out FILE --duration S [--reference X] \
        --ros-args ...

It starts publishing the reference once commands arrive (the loop is live), writes FILE.ready
then, and records for ``--duration`` seconds from that moment.
"""

from __future__ import annotations

import argparse
import json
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
    options = parser.parse_args(argv[:len(argv) - len(ros_args)])
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = rclpy.create_node("probe")
    record: dict[str, list] = {"commands": [], "diagnostics": [], "zmp": []}
    start = time.monotonic()

    def stamp() -> float:
        return time.monotonic() - start

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(Float64MultiArray, "joint_acceleration_command",
                             lambda m: record["commands"].append([stamp(), *m.data]), qos)
    # Best effort for the ZMP (as the controller takes it): under loss a reliable reader gets
    # repaired samples late, and their arrival times would misplace the response in time.
    node.create_subscription(PointStamped, "zmp/measured",
                             lambda m: record["zmp"].append([stamp(), m.point.x]),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(
        DiagnosticArray, "diagnostics",
        lambda m: record["diagnostics"].append(
            [stamp(), {kv.key: kv.value for kv in m.status[0].values}]) if m.status else None,
        qos)
    reference = node.create_publisher(PointStamped, "zmp/reference", 10)

    def publish_reference() -> None:
        if options.reference is not None and record["commands"]:
            msg = PointStamped()
            msg.header.frame_id = "base_footprint"
            msg.point.x = options.reference
            reference.publish(msg)
            if "reference_sent" not in record:
                record["reference_sent"] = stamp()
                with open(options.out + ".ready", "w") as ready:
                    ready.write(f"{record['reference_sent']}\n")

    node.create_timer(0.1, publish_reference)  # repeated: survives loss and late matching
    try:
        while stamp() < record.get("reference_sent", stamp()) + options.duration:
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
