"""The ZMP balance controller node: the paper's LQ servo (eq. 10-12) over ROS 2 topics.

A thin shell around :class:`zmp_balance.control.controller.BalanceController`, which holds the
controller (laws, support MPC, supervisor, command output, diagnostics); this file reads and
declares the parameters, wires the topics and converts messages.

Subscribes (relative names, so namespaces and remapping work):
  ``joint_states`` (sensor_msgs/JointState; joints found by name) and ``zmp/measured``
  (geometry_msgs/PointStamped: x, and y with ``planes: [sagittal, lateral]``) with
  best-effort depth-1 QoS; ``zmp/reference`` (geometry_msgs/PointStamped, x and y; each
  clamped to its plane's support interval less ``reference_margin``) reliable depth 10.
  With ``zmp_source: wrench``, instead of ``zmp/measured``: each of ``wrench.topics``
  (geometry_msgs/WrenchStamped, best-effort depth 1), the ZMP computed from them in the core
  (docs/wrench_input.md).
Publishes:
  the command (std_msgs/Float64MultiArray, reliable depth 1) like a ros2_control
  forward_command_controller over ``joint_names`` (then ``lateral.joint_names``):
  ``joint_acceleration_command`` [rad/s²], or with ``command_interface`` velocity or position
  ``joint_velocity_command`` [rad/s] / ``joint_position_command`` [rad], the LQ acceleration
  integrated into setpoints (docs/command_interfaces.md). ``layout.dim[0].label`` is
  ``joints@<sec>.<nanosec>``, the header stamp of the joint_states sample the command was
  computed from (its age; the benchmarks' latency correlation; forward command controllers
  read only ``data``); ``diagnostics`` (diagnostic_msgs/DiagnosticArray, reliable depth 10) at
  ``diagnostics_rate_hz``; with ``zmp_source: wrench``, ``zmp/estimated``
  (geometry_msgs/PointStamped in ``frame_id``: x, y of the ZMP the controller uses, z = 0; the
  stamp of the wrench that completed it; reliable depth 1) for every ZMP computed.

``loop_mode: timer`` computes the command at ``control_rate_hz``; ``on_state`` in each
joint_states callback (a watchdog timer at 4/state_timeout Hz then covers a lost stream).
Nothing is published until a joint state and a measured ZMP have arrived. A parameter change
is validated (rules, the new design) in the parameter callback and applied after it; an
invalid set is refused with the reason and the running gain stays.
"""

from __future__ import annotations

import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from zmp_balance.config import CONTROLLER, controller_config
from zmp_balance.control.controller import ERROR, BalanceController
from zmp_balance.control.supervisor import Mode
from zmp_balance.errors import ParameterError
from zmp_balance.nodes.common import (
    COMMAND_QOS,
    RELIABLE_QOS,
    SENSOR_PUBLISH_QOS,
    SENSOR_SUBSCRIBE_QOS,
    declare_parameters,
    plain,
    read_parameters,
    run,
)
from zmp_balance.nodes.wire import point_stamped_xy, wrench_stamped_fields

__all__ = ["ControllerNode", "main"]

_LEVELS = {0: DiagnosticStatus.OK, 1: DiagnosticStatus.WARN, 2: DiagnosticStatus.ERROR}


class ControllerNode(Node):
    """Thin adapter: parameters → the core, messages → its calls, its output → topics."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(CONTROLLER, **kwargs)

    def setup(self) -> None:
        values = read_parameters(self, CONTROLLER)
        config = controller_config(values)
        self._now = time.perf_counter
        self._core = core = BalanceController(config, self._now)
        declare_parameters(self, CONTROLLER, values)
        self._values = values
        self._config = config

        self._cmd = Float64MultiArray()
        joints = len(config.joint_names)
        self._cmd.layout.dim = [MultiArrayDimension(label="joints", size=joints, stride=joints)]
        self._cmd_dim = self._cmd.layout.dim[0]  # label: stamp of the joint state used
        self._cmd.data = [0.0] * joints
        self._cmd_data = self._cmd.data  # array('d'): written in place each tick
        self._cmd_pub = self.create_publisher(Float64MultiArray, core.topic, COMMAND_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", RELIABLE_QOS)
        self.create_subscription(JointState, "joint_states", self._on_joint_state,
                                 SENSOR_SUBSCRIBE_QOS)
        if config.zmp_source == "wrench":
            self._estimated = PointStamped()
            self._estimated.header.frame_id = config.frame_id
            self._estimated_pub = self.create_publisher(PointStamped, "zmp/estimated",
                                                        SENSOR_PUBLISH_QOS)
            for index, sensor in enumerate(config.wrench.sensors):
                self.create_subscription(
                    WrenchStamped, sensor.topic,
                    lambda raw, i=index: self._on_wrench(i, raw), SENSOR_SUBSCRIBE_QOS,
                    raw=True)
        else:
            self.create_subscription(PointStamped, "zmp/measured", self._on_zmp,
                                     SENSOR_SUBSCRIBE_QOS, raw=True)
        self.create_subscription(PointStamped, "zmp/reference", self._on_reference, RELIABLE_QOS)
        self._on_state = config.loop_mode == "on_state"
        if self._on_state:
            self._watchdog_period = config.supervisor.state_timeout / 4.0
            self.create_timer(self._watchdog_period, self._watchdog)
        else:
            self.create_timer(1.0 / config.control_rate_hz, self._tick)
        self.create_timer(1.0 / config.diagnostics_rate_hz, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(core.describe())

    def _warn(self, message: str | None) -> None:
        if message is not None:
            self.get_logger().warning(message)

    # -- inputs ----------------------------------------------------------------------------

    def _on_joint_state(self, msg: JointState) -> None:
        accepted, warning = self._core.on_joint_state(msg.name, msg.position, msg.velocity,
                                                      self._now())
        if not accepted:
            self._warn(warning)
            return
        stamp = msg.header.stamp
        self._cmd_dim.label = f"joints@{stamp.sec}.{stamp.nanosec:09d}"
        if self._on_state:
            self._tick()

    def _on_zmp(self, raw: bytes) -> None:
        # A raw subscription: x and y are read in place, no PointStamped is built.
        try:
            x, y = point_stamped_xy(raw)
        except ValueError:
            point = deserialize_message(raw, PointStamped).point
            x, y = point.x, point.y
        self._warn(self._core.on_zmp(x, y, self._now()))

    def _on_wrench(self, index: int, raw: bytes) -> None:
        # A raw subscription: the numbers are read from the CDR bytes (wrench_stamped_fields).
        try:
            sec, nanosec, frame, (fx, fy, fz, tx, ty, tz) = wrench_stamped_fields(raw)
        except (ValueError, UnicodeDecodeError):
            msg = deserialize_message(raw, WrenchStamped)
            f, t = msg.wrench.force, msg.wrench.torque
            sec, nanosec, frame = msg.header.stamp.sec, msg.header.stamp.nanosec, \
                msg.header.frame_id
            fx, fy, fz, tx, ty, tz = f.x, f.y, f.z, t.x, t.y, t.z
        warning, estimate = self._core.on_wrench(index, frame, (fx, fy, fz), (tx, ty, tz),
                                                 self._now())
        self._warn(warning)
        if estimate is not None:
            point = self._estimated
            point.header.stamp.sec, point.header.stamp.nanosec = sec, nanosec
            point.point.x, point.point.y = estimate
            self._estimated_pub.publish(point)

    def _on_reference(self, msg: PointStamped) -> None:
        self._warn(self._core.on_reference(msg.point.x, msg.point.y, self._now()))

    # -- the loop (hot path: no logging, no allocation beyond the message) -----------------

    def _tick(self) -> None:
        now = self._now
        data = self._core.tick(now(), now)
        if data is not None:
            out = self._cmd_data
            for i, value in enumerate(data):
                out[i] = value
            self._cmd_pub.publish(self._cmd)

    def _watchdog(self) -> None:
        # on_state mode: joint states drive the loop; this covers a stream that stopped.
        sup = self._core.supervisor
        if sup.mode is not Mode.WAITING and (
                self._now() - sup.sagittal.last_tick >= self._watchdog_period):
            self._tick()

    # -- parameters --------------------------------------------------------------------------

    def _validate_parameters(self, parameters: list) -> SetParametersResult:
        merged = dict(self._values)
        merged.update({p.name: plain(p.value) for p in parameters})
        try:
            config = controller_config(merged)
            self._core.validate(config, [p.name for p in parameters])
        except (ParameterError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._values = merged
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list) -> None:
        for line in self._core.apply([p.name for p in parameters]):
            self.get_logger().info(line)

    # -- diagnostics -------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        core = self._core
        level, message, values = core.diagnostics(self._now())
        for log_level, line in core.take_log():
            # One call site per severity: rclpy refuses a site whose severity changes.
            if log_level == ERROR:
                self.get_logger().error(line)
            else:
                self.get_logger().info(line)
        status = DiagnosticStatus(level=_LEVELS[level],
                                  name=f"{self.get_name()}: ZMP balance controller",
                                  message=message, hardware_id=self.get_fully_qualified_name(),
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        array_msg = DiagnosticArray(status=[status])
        array_msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array_msg)


def main(args: list[str] | None = None) -> int:
    """Console script ``controller``."""
    return run(ControllerNode, CONTROLLER, args)


if __name__ == "__main__":
    raise SystemExit(main())
