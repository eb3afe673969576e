"""The floor of the loop benchmark: a bare rclpy relay in the controller's place.

It subscribes ``joint_states`` and, for each sample, publishes a Float64MultiArray on
``joint_acceleration_command`` (data = [0, 0], no math) carrying the sample's stamp in
``layout.dim[0].label`` exactly as the controller does (so the benchmark correlates both the
same way and both pay the same for it). Same QoS profiles, the same ``run()`` (hence the same
executor, chosen by ``$ZMP_BALANCE_EXECUTOR``) and the same process start-up as the
controller node: whatever the controller costs beyond this is its own doing.

With ``subscribe_zmp: true`` it also takes zmp/measured the way the controller does (raw
subscription, x read in place, nothing else): the floor of a node with two inputs.

Run: ``python -m benchmarks.relay`` (with the DDS environment set; see benchmarks.loop).
"""

from __future__ import annotations

import sys
from typing import Any

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from zmp_balance.nodes.common import COMMAND_QOS, SENSOR_SUBSCRIBE_QOS, run
from zmp_balance.nodes.wire import point_stamped_x

__all__ = ["RelayNode", "main"]


class RelayNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("relay", **kwargs)

    def setup(self) -> None:
        # The process options of the package's nodes, so run() treats the relay alike.
        self.declare_parameter("executor", "single")
        self.declare_parameter("thread_priority", 0)
        # subscribe_zmp: also take zmp/measured as the controller does (raw, x read in place),
        # the floor of a node with the controller's two inputs.
        if self.declare_parameter("subscribe_zmp", False).value:
            self.create_subscription(PointStamped, "zmp/measured", self._on_zmp,
                                     SENSOR_SUBSCRIBE_QOS, raw=True)
        self.zmp = 0.0
        self._cmd = Float64MultiArray()
        self._cmd.layout.dim = [MultiArrayDimension(label="joints", size=2, stride=2)]
        self._cmd_dim = self._cmd.layout.dim[0]
        self._cmd.data = [0.0, 0.0]
        self._pub = self.create_publisher(Float64MultiArray, "joint_acceleration_command",
                                          COMMAND_QOS)
        self.create_subscription(JointState, "joint_states", self._on_joint_state,
                                 SENSOR_SUBSCRIBE_QOS)

    def _on_zmp(self, raw: bytes) -> None:
        self.zmp = point_stamped_x(raw)

    def _on_joint_state(self, msg: JointState) -> None:
        stamp = msg.header.stamp
        self._cmd_dim.label = f"joints@{stamp.sec}.{stamp.nanosec:09d}"
        self._pub.publish(self._cmd)


def main(args: list[str] | None = None) -> int:
    return run(RelayNode, "relay", args)


if __name__ == "__main__":
    sys.exit(main())
