"""The setpoint node: publishes the ZMP reference ``zmp/reference`` (geometry_msgs/PointStamped).

x = p_ref(t) [m] in ``frame_id`` at ``rate_hz``, from ``zmp_balance.control.reference``: one value
(``--ros-args -p value:=0.1``, profile ``constant``) or a profile ``step``, ``square`` or
``sine`` (``amplitude``, ``offset``, ``period``, ``step_time``; t counts from the node's
start). QoS: reliable, transient-local, depth 1 (a controller started later gets the current
value at once; volatile subscribers match too). The node validates its parameters but does not
clamp: the controller clamps to the support interval less its margin; a warning at start says
when the profile leaves ``support_interval``.
"""

from __future__ import annotations

import time
from typing import Any

from geometry_msgs.msg import PointStamped
from rclpy.node import Node

from zmp_balance.config import SETPOINT, setpoint_config
from zmp_balance.control.reference import ReferenceProfile
from zmp_balance.nodes.common import LATCHED_QOS, declare_parameters, read_parameters, run

__all__ = ["SetpointNode", "main"]

class SetpointNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(SETPOINT, **kwargs)

    def setup(self) -> None:
        values = read_parameters(self, SETPOINT)
        config = setpoint_config(values)
        self._profile = ReferenceProfile.from_config(config)
        declare_parameters(self, SETPOINT, values)  # fixed after start: restart to change
        self._msg = PointStamped()
        self._msg.header.frame_id = config.frame_id
        self._pub = self.create_publisher(PointStamped, "zmp/reference", LATCHED_QOS)
        self._start = time.perf_counter()
        self.create_timer(1.0 / config.rate_hz, self._tick)
        low, high = self._profile.bounds()
        what = (f"{low:g} m" if config.profile == "constant"
                else f"{config.profile} between {low:g} and {high:g} m")
        self.get_logger().info(f"publishing zmp/reference: {what} at {config.rate_hz:g} Hz")
        if self._profile.outside(config.support_interval):
            self.get_logger().warning(
                f"the reference leaves support_interval {list(config.support_interval)} m: the "
                f"controller will clamp it")
        self._tick()

    def _tick(self) -> None:
        self._msg.header.stamp = self.get_clock().now().to_msg()
        self._msg.point.x = self._profile(time.perf_counter() - self._start)
        self._pub.publish(self._msg)


def main(args: list[str] | None = None) -> int:
    """Console script ``setpoint``."""
    return run(SetpointNode, SETPOINT, args)


if __name__ == "__main__":
    raise SystemExit(main())
