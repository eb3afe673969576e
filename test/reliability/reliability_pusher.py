"""Publishes one joint velocity impulse on ``push`` when told to, for the namespace tests: run
it with ``ip netns exec`` in the PLANT's namespace, so the push does not cross the faulty link
(a reliable message across a lossy link can reach a reader that has not matched its writer
yet, and be lost or arrive seconds late).

    python test/reliability/reliability_pusher.py --impulse D1,D2 --go FILE --ros-args ...

Once the plant's ``push`` reader has matched and FILE exists, it publishes
std_msgs/Float64MultiArray [D1, D2] [rad/s] once, writes the host's CLOCK_MONOTONIC then to
FILE.sent and exits.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--impulse", required=True, help="D1,D2 [rad/s]")
    parser.add_argument("--go", required=True, help="publish once this file exists")
    options = parser.parse_args(argv[:len(argv) - len(ros_args)])
    impulse = [float(x) for x in options.impulse.split(",")]
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = rclpy.create_node("pusher")
    publisher = node.create_publisher(Float64MultiArray, "push", QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE))
    try:
        while publisher.get_subscription_count() == 0 or not os.path.exists(options.go):
            rclpy.spin_once(node, timeout_sec=0.005)
        publisher.publish(Float64MultiArray(data=impulse))
        sent = time.monotonic()
        with open(options.go + ".sent", "w") as out:
            out.write(f"{sent}\n")
        end = time.monotonic() + 1.0  # let the reliable writer see the sample acknowledged
        while time.monotonic() < end and not publisher.wait_for_all_acked(
                rclpy.duration.Duration(seconds=0.1)):
            rclpy.spin_once(node, timeout_sec=0.01)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
