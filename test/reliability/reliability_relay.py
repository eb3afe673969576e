"""A relay node between the plant simulator and the controller, for the reliability tests.

Run as a process (``python test/reliability/reliability_relay.py [options] --ros-args ...``).
The plant is remapped to ``upstream/...`` topics; the relay forwards

  upstream/joint_states, upstream/zmp/measured  ->  joint_states, zmp/measured   (to controller)
  joint_acceleration_command  ->  upstream/joint_acceleration_command             (to plant)

and on the way can

* delay every message by ``--delay`` seconds (a FIFO released by a 0.5 ms timer, so the real
  delay is ``--delay`` plus up to ~1 ms of timer latency; both directions, so the loop sees
  twice the delay),
* drop each message with probability ``--drop`` (seeded, independently per message),
* ``--reorder``: publish the joint states with the names reversed and two extra joints whose
  values are NaN (the controller must find its joints by name and ignore the others),
* stop forwarding the joint states or the ZMP while ``~/forward_joint_states`` or
  ``~/forward_zmp`` (std_srvs/SetBool) say so (a dead sensor), and
* stop forwarding commands while ``~/forward_commands`` says so (a dead controller link).

At exit it prints one JSON line on stdout: messages in/out/dropped per direction and the
measured delay (mean, max) between receipt and re-publication.

What it does not model: the DDS transport's own behaviour under loss (retransmission of
reliable topics, fragmentation), jitter beyond the timer's, and reordering.
"""

from __future__ import annotations

import argparse
import collections
import json
import random
import sys
import time
from typing import Any

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from zmp_balance.nodes.common import (
    SENSOR_PUBLISH_QOS,
    SENSOR_SUBSCRIBE_QOS,
    run,
)

EXTRA_JOINTS = ("hip_roll", "finger")


class _Lane:
    """One direction of one topic: optional drop, optional delay FIFO, statistics."""

    def __init__(self, node: RelayNode, name: str, publisher: Any, transform=None) -> None:
        self.node = node
        self.name = name
        self.publisher = publisher
        self.transform = transform
        self.enabled = True
        self.queue: collections.deque[tuple[float, float, Any]] = collections.deque()
        self.received = self.sent = self.dropped = self.paused = 0
        self.delay_sum = 0.0
        self.delay_max = 0.0

    def take(self, msg: Any) -> None:
        self.received += 1
        if not self.enabled:
            self.paused += 1
            return
        node = self.node
        if node.drop > 0.0 and node.rng.random() < node.drop:
            self.dropped += 1
            return
        if self.transform is not None:
            msg = self.transform(msg)
        now = time.monotonic()
        if node.delay <= 0.0:
            self._send(now, msg, now)
        else:
            self.queue.append((now + node.delay, now, msg))

    def release(self, now: float) -> None:
        queue = self.queue
        while queue and queue[0][0] <= now:
            _, received, msg = queue.popleft()
            self._send(received, msg, now)

    def _send(self, received: float, msg: Any, now: float) -> None:
        self.publisher.publish(msg)
        self.sent += 1
        delay = now - received
        self.delay_sum += delay
        self.delay_max = max(self.delay_max, delay)

    def stats(self) -> dict[str, Any]:
        return {"received": self.received, "sent": self.sent, "dropped": self.dropped,
                "paused": self.paused,
                "delay_mean_ms": 1e3 * self.delay_sum / self.sent if self.sent else None,
                "delay_max_ms": 1e3 * self.delay_max}


def _reordered(msg: JointState) -> JointState:
    out = JointState()
    out.header = msg.header
    nan = float("nan")
    out.name = [*EXTRA_JOINTS[:1], *reversed(list(msg.name)), *EXTRA_JOINTS[1:]]
    out.position = [nan, *reversed(list(msg.position)), nan]
    out.velocity = [nan, *reversed(list(msg.velocity)), nan]
    return out


class RelayNode(Node):
    def __init__(self, options: argparse.Namespace) -> None:
        super().__init__("relay")
        self.options = options
        self.delay = float(options.delay)
        self.drop = float(options.drop)
        self.rng = random.Random(options.seed)

    def setup(self) -> None:
        pub = self.create_publisher
        self.lanes = {
            "joint_states": _Lane(self, "joint_states",
                                  pub(JointState, "joint_states", SENSOR_PUBLISH_QOS),
                                  _reordered if self.options.reorder else None),
            "zmp": _Lane(self, "zmp", pub(PointStamped, "zmp/measured", SENSOR_PUBLISH_QOS)),
            "commands": _Lane(self, "commands", pub(Float64MultiArray,
                                                    "upstream/joint_acceleration_command",
                                                    SENSOR_PUBLISH_QOS)),
        }
        depth = SENSOR_SUBSCRIBE_QOS
        self.create_subscription(JointState, "upstream/joint_states",
                                 self.lanes["joint_states"].take, depth)
        self.create_subscription(PointStamped, "upstream/zmp/measured", self.lanes["zmp"].take,
                                 depth)
        self.create_subscription(Float64MultiArray, "joint_acceleration_command",
                                 self.lanes["commands"].take, depth)
        for lane in ("joint_states", "zmp", "commands"):
            self.create_service(SetBool, f"~/forward_{'zmp' if lane == 'zmp' else lane}",
                                self._switch(lane))
        if self.delay > 0.0:
            # A thread that slept until the oldest message was due cost half the CPU but, on
            # the loaded machine, held messages 3-8 ms longer on average than this timer.
            self.create_timer(0.0005, self._release)
        else:
            # The executor's wait returns to Python at least this often, so that SIGINT is
            # seen when no message flows (the handler runs only between Python bytecodes of
            # the main thread; without it the relay hung until killed and lost its stats).
            self.create_timer(0.1, lambda: None)
        self.get_logger().info(f"relay: delay {self.delay * 1e3:g} ms each way, drop "
                               f"{self.drop:g}, reorder {self.options.reorder}")

    def _switch(self, lane: str):
        def callback(request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
            self.lanes[lane].enabled = bool(request.data)
            response.success = True
            response.message = f"{lane} forwarding {'on' if request.data else 'off'}"
            return response
        return callback

    def _release(self) -> None:
        now = time.monotonic()
        for lane in self.lanes.values():
            lane.release(now)

    def destroy_node(self) -> None:
        lanes = getattr(self, "lanes", {})
        print(json.dumps({name: lane.stats() for name, lane in lanes.items()}), flush=True)
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = argv[argv.index("--ros-args"):] if "--ros-args" in argv else []
    own = argv[:len(argv) - len(ros_args)]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--delay", type=float, default=0.0, help="seconds, each way")
    parser.add_argument("--drop", type=float, default=0.0, help="probability per message")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--reorder", action="store_true")
    options = parser.parse_args(own)
    return run(lambda: RelayNode(options), "relay", [sys.argv[0], *ros_args])


if __name__ == "__main__":
    raise SystemExit(main())
