"""The plant simulator node: the two-mass robot of eq. (7) in real time over ROS 2 topics.

Subscribes:
  ``joint_acceleration_command`` (std_msgs/Float64MultiArray, data = [θ̈1, θ̈2] in
  ``joint_names`` order, rad/s²; clipped to ``acceleration_limits``; best-effort depth 1, so
  it matches reliable and best-effort publishers); ``push`` (std_msgs/Float64MultiArray,
  data = [Δθ̇1, Δθ̇2] rad/s, a velocity impulse; reliable depth 10).
Publishes at ``publish_rate_hz`` (reliable depth 1):
  ``joint_states`` (sensor_msgs/JointState: name = joint_names, position, velocity; stamp now),
  ``zmp/measured`` (geometry_msgs/PointStamped: x = sagittal ZMP in m, frame ``frame_id``),
  and on change ``zmp/at_support_edge`` (std_msgs/Bool, reliable transient-local: true while
  the true ZMP is on or past an end of ``support_interval``; logged as a warning too).
Service:
  ``~/push`` (std_srvs/Trigger) applies ``push.impulse``.

Each timer callback advances the physics (``zmp_balance.plants.point_mass``) by the elapsed
wall time in fixed steps of 1/physics_rate_hz, catching up at most 0.1 s when it was late.
"""

from __future__ import annotations

import math
import time
from typing import Any

from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import Trigger

from zmp_balance.control.supervisor import Throttle
from zmp_balance.nodes.common import (
    EVENT_QOS,
    LATCHED_QOS,
    SENSOR_PUBLISH_QOS,
    SENSOR_SUBSCRIBE_QOS,
    declare_parameters,
    plain,
    read_parameters,
    run,
)
from zmp_balance.params import PLANT, ParameterError, PlantConfig
from zmp_balance.plants.point_mass import PlantSimulator

__all__ = ["PlantSimulatorNode", "main"]

READ_ONLY = (
    "robot.m1", "robot.m2", "robot.l1", "robot.l2", "robot.g", "allow_l2_zero", "joint_names",
    "support_interval", "frame_id", "physics_rate_hz", "publish_rate_hz", "zmp_model",
    "initial_state", "acceleration_limits", "joint_position_limits", "command_timeout",
    "timeout_damping", "noise.seed", "noise.joint_position_std", "noise.joint_velocity_std",
    "noise.zmp_std")
"""Everything but ``push.impulse`` is fixed after start (restart the simulator to change it)."""


class PlantSimulatorNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(PLANT, **kwargs)

    def setup(self) -> None:
        values = read_parameters(self, PLANT)
        config = PlantConfig.from_parameters(values)
        declare_parameters(self, PLANT, values, READ_ONLY)
        self._values = values
        self._config = config
        self._now = time.perf_counter
        self._plant = PlantSimulator(config, self._now())
        self._throttle = Throttle(2.0)

        self._js = JointState()
        self._js.name = list(config.joint_names)
        self._js.position = [0.0, 0.0]
        self._js.velocity = [0.0, 0.0]
        self._position, self._velocity = self._js.position, self._js.velocity
        self._zmp = PointStamped()
        self._zmp.header.frame_id = config.frame_id
        self._edge = Bool()
        self._edge_state: bool | None = None
        self._commanded: bool | None = None

        self._js_pub = self.create_publisher(JointState, "joint_states", SENSOR_PUBLISH_QOS)
        self._zmp_pub = self.create_publisher(PointStamped, "zmp/measured", SENSOR_PUBLISH_QOS)
        self._edge_pub = self.create_publisher(Bool, "zmp/at_support_edge", LATCHED_QOS)
        self.create_subscription(Float64MultiArray, "joint_acceleration_command", self._on_command,
                                 SENSOR_SUBSCRIBE_QOS)
        self.create_subscription(Float64MultiArray, "push", self._on_push, EVENT_QOS)
        self.create_service(Trigger, "~/push", self._on_push_service)
        self.create_timer(1.0 / config.publish_rate_hz, self._tick)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.get_logger().info(
            f"simulating {list(config.joint_names)} at {config.physics_rate_hz:g} Hz "
            f"({config.zmp_model} ZMP), publishing at {config.publish_rate_hz:g} Hz; joints "
            f"held at rest until joint_acceleration_command arrives")

    def _on_command(self, msg: Float64MultiArray) -> None:
        data = msg.data
        if len(data) != 2:
            self._warn("command_length", f"ignored joint_acceleration_command with {len(data)} "
                                         f"values (expected 2: {list(self._config.joint_names)})")
            self._plant.commands_rejected += 1
            return
        if not self._plant.command(data[0], data[1], self._now()):
            self._warn("command_nan", f"ignored non-finite joint_acceleration_command "
                                      f"{list(data)}")

    def _on_push(self, msg: Float64MultiArray) -> None:
        data = msg.data
        if len(data) != 2 or not self._plant.push(data[0], data[1]):
            self._warn("push", f"ignored push {list(data)}: expected 2 finite velocity "
                               f"impulses [rad/s]")
            return
        self.get_logger().info(f"push: joint velocities changed by {list(data)} rad/s")

    def _on_push_service(self, request: Trigger.Request, response: Trigger.Response
                         ) -> Trigger.Response:
        impulse = self.get_parameter("push.impulse").value
        values = [float(x) for x in impulse]
        ok = len(values) == 2 and all(math.isfinite(x) for x in values) \
            and self._plant.push(values[0], values[1])
        response.success = bool(ok)
        response.message = (f"applied velocity impulse {values} rad/s" if ok
                            else f"push.impulse {values} is not 2 finite numbers")
        self.get_logger().info(f"~/push: {response.message}")
        return response

    def _validate_parameters(self, parameters: list) -> SetParametersResult:
        # The writable ones (push.impulse) obey the same rules as at start.
        merged = {**self._values, **{p.name: plain(p.value) for p in parameters}}
        try:
            PlantConfig.from_parameters(merged)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._values = merged
        return SetParametersResult(successful=True)

    def _warn(self, key: str, message: str) -> None:
        if self._throttle.due(key, self._now()):
            self.get_logger().warning(message)

    def _tick(self) -> None:
        plant = self._plant
        plant.advance_to(self._now())
        sample = plant.sample()
        stamp = self.get_clock().now().to_msg()
        pos, vel = self._position, self._velocity
        pos[0], pos[1] = sample.theta1, sample.theta2
        vel[0], vel[1] = sample.dtheta1, sample.dtheta2
        # ZMP first: a controller driven by joint_states (loop_mode on_state) then computes
        # with the ZMP of the same instant, not the previous sample's.
        self._zmp.header.stamp = stamp
        self._zmp.point.x = sample.zmp
        self._zmp_pub.publish(self._zmp)
        self._js.header.stamp = stamp
        self._js_pub.publish(self._js)
        if sample.at_support_edge != self._edge_state:
            previous, self._edge_state = self._edge_state, sample.at_support_edge
            if sample.at_support_edge:
                low, high = self._config.support_interval
                side = "toe" if sample.zmp_true >= high else "heel"
                self.get_logger().warning(
                    f"ZMP at the {side} edge of the support interval [{low:g}, {high:g}] m: "
                    f"x = {sample.zmp_true:.4f} m (a real foot would tip)")
            elif previous is not None:
                self.get_logger().info("ZMP back inside the support interval")
            self._edge.data = sample.at_support_edge  # after the log: the log is never late
            self._edge_pub.publish(self._edge)
        if sample.commanded != self._commanded:
            previous, self._commanded = self._commanded, sample.commanded
            if sample.commanded:
                self.get_logger().info("joint_acceleration_command arriving: following it")
            elif previous is not None:
                self.get_logger().warning(
                    f"no joint_acceleration_command for {self._config.command_timeout:g} s: "
                    f"bringing the joints to rest")


def main(args: list[str] | None = None) -> int:
    """Console script ``plant_simulator``."""
    return run(PlantSimulatorNode, PLANT, args)


if __name__ == "__main__":
    raise SystemExit(main())
