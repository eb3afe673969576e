"""A relay node between the plant simulator and the controller, for the reliability tests.

Run as a process (``python test/reliability/reliability_relay.py [options] --ros-args ...``).
The plant is remapped to ``upstream/...`` topics; the relay forwards

  upstream/joint_states, upstream/zmp/measured  ->  joint_states, zmp/measured   (to controller)
  joint_acceleration_command  ->  upstream/joint_acceleration_command             (to plant)

and on the way can

* delay every message by ``--delay`` seconds (one FIFO per direction and topic, released by
  a thread that sleeps until the oldest message is due, so the real delay is ``--delay`` plus
  the thread's wake-up latency, ~0.1 ms when the machine is idle; both directions, so the
  loop sees twice the delay. It used to be a 0.5 ms rclpy timer, which cost ~45 % of a core
  on its own and, on a loaded machine, held messages back by up to 70 ms more),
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
import threading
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
            with node.wake:
                self.queue.append((now + node.delay, now, msg))
                if len(self.queue) == 1:  # else an earlier message already sets the wake-up
                    node.wake.notify()

    def release(self, now: float) -> float:
        """Publish every message due by ``now``; the time the next one is due (inf if none).
        Called with ``node.wake`` held."""
        queue = self.queue
        while queue and queue[0][0] <= now:
            _, received, msg = queue.popleft()
            self._send(received, msg, time.monotonic())
        return queue[0][0] if queue else float("inf")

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
        self.wake = threading.Condition()
        self.stopping = False
        self._releaser: threading.Thread | None = None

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
        # The executor's wait returns to Python at least this often, so that SIGINT is seen
        # when no message flows (the other processes stop first; the handler runs only between
        # Python bytecodes of the main thread).
        self.create_timer(0.1, lambda: None)
        if self.delay > 0.0:
            # The releaser waits for the GIL when it wakes while a callback runs: hand it over
            # within 0.5 ms instead of Python's default 5 ms.
            sys.setswitchinterval(0.0005)
            self._releaser = threading.Thread(target=self._release, name="release",
                                              daemon=True)
            self._releaser.start()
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
        # Sleeps until the oldest queued message is due (or a new one arrives) and publishes
        # whatever is due: no polling, so the delay costs no CPU between messages.
        with self.wake:
            while not self.stopping:
                now = time.monotonic()
                due = min(lane.release(now) for lane in self.lanes.values())
                self.wake.wait(None if due == float("inf") else max(0.0, due - now))

    def destroy_node(self) -> None:
        if self._releaser is not None:
            with self.wake:
                self.stopping = True
                self.wake.notify()
            self._releaser.join(timeout=2.0)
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
