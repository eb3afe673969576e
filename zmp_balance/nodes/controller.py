"""The ZMP balance controller node: the paper's LQ servo (eq. 10-12) over ROS 2 topics.

Subscribes (relative names, so namespaces and remapping work):
  ``joint_states`` (sensor_msgs/JointState; joints found by name) and ``zmp/measured``
  (geometry_msgs/PointStamped, x) with best-effort depth-1 QoS; ``zmp/reference``
  (geometry_msgs/PointStamped, x; clamped to the support interval less ``reference_margin``)
  reliable depth 10.
Publishes:
  ``joint_acceleration_command`` (std_msgs/Float64MultiArray, data = [θ̈1, θ̈2] in
  ``joint_names`` order, rad/s², reliable depth 1), like a ros2_control forward command
  controller on acceleration interfaces; with ``command_interface`` velocity or position
  instead ``joint_velocity_command`` [θ̇1, θ̇2] rad/s or ``joint_position_command`` [θ1, θ2]
  rad, the LQ acceleration integrated into setpoints within ``velocity_limits`` and
  ``joint_position_limits`` (:mod:`zmp_balance.control.command_output`); the same layout.
  ``layout.dim[0].label`` is ``joints@<sec>.<nanosec>``,
  the header stamp of the joint_states sample the command was computed from (its age; the
  benchmarks' latency correlation; forward command controllers read only ``data``);
  ``diagnostics`` (diagnostic_msgs/DiagnosticArray, reliable depth 10) at
  ``diagnostics_rate_hz``.

``loop_mode: timer`` computes u = −K x at ``control_rate_hz``; ``on_state`` in each joint_states
callback (a watchdog timer at 4/state_timeout Hz then covers a lost stream). Nothing is
published until a joint state and a measured ZMP have arrived; see
``zmp_balance.control.supervisor`` for the safe mode and the bumpless resume. A parameter
change of the robot, the weights or
``design`` re-designs K inside the parameter callback (about 2 ms, outside the control
callback) and swaps it in one assignment; an invalid set is refused with the reason and the
running gain stays.
"""

from __future__ import annotations

import math
import struct
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from zmp_balance.control.command_output import CommandOutput
from zmp_balance.control.design import LqDesign, LqDesignError, two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.supervisor import LoopStats, Mode, Supervisor, Throttle
from zmp_balance.nodes.common import (
    COMMAND_QOS,
    RELIABLE_QOS,
    SENSOR_SUBSCRIBE_QOS,
    declare_parameters,
    plain,
    read_parameters,
    run,
)
from zmp_balance.params import CONTROLLER, ControllerConfig, ParameterError

__all__ = ["ControllerNode", "design_for", "main", "point_stamped_x"]

READ_ONLY = ("joint_names", "control_rate_hz", "loop_mode", "diagnostics_rate_hz",
             "joint_position_limits")
"""Fixed after start: they shape the node's timers and name lookup."""

REDESIGN = ("robot.", "weights.", "design", "allow_l2_zero")
"""A change of a parameter starting with one of these re-designs K."""

WARN_PERIOD = 2.0
"""Seconds between two warnings of the same kind (bad messages)."""


def design_for(config: ControllerConfig) -> LqDesign:
    """The LQ servo of ``config``: discrete at control_rate_hz, or continuous."""
    rate = config.control_rate_hz if config.design == "discrete" else None
    return two_mass_servo_design(config.robot, config.weights, rate)


_CDR_UINT32 = {0: struct.Struct(">I"), 1: struct.Struct("<I")}
_CDR_FLOAT64 = {0: struct.Struct(">d"), 1: struct.Struct("<d")}


def point_stamped_x(raw: bytes) -> float:
    """``point.x`` of a serialized geometry_msgs/PointStamped, read in place.

    Plain CDR (XCDR1, as rmw_fastrtps writes it): a 4-byte encapsulation header (bytes 0x00
    0x00 big-, 0x00 0x01 little-endian), header.stamp (int32 sec, uint32 nanosec),
    header.frame_id (uint32 length including the NUL, then the bytes), point.x, y, z
    (float64, 8-byte aligned counting from the end of the encapsulation header). Reading one
    double instead of building PointStamped, Header, Time, str and Point takes about 1.5 % of
    a core off the controller at 1 kHz (docs/performance.md). ValueError for any other
    encoding or a short buffer: the caller then deserializes the message.
    """
    if len(raw) < 16 or raw[0] != 0 or raw[1] > 1:
        raise ValueError("not a plain CDR buffer")
    little = raw[1]
    (length,) = _CDR_UINT32[little].unpack_from(raw, 12)
    offset = 16 + length
    offset += -(offset - 4) % 8
    if offset + 24 > len(raw):
        raise ValueError("buffer too short for a PointStamped")
    return _CDR_FLOAT64[little].unpack_from(raw, offset)[0]


def _format_gain(design: LqDesign) -> str:
    return "[" + ", ".join("[" + ", ".join(f"{k:.9g}" for k in row) + "]"
                           for row in design.K) + "]"


class ControllerNode(Node):
    """Thin adapter: parameters → core objects, messages → Supervisor, Supervisor → topics."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(CONTROLLER, **kwargs)

    def setup(self) -> None:
        values = read_parameters(self, CONTROLLER)
        config = ControllerConfig.from_parameters(values)
        try:
            design = design_for(config)
        except LqDesignError as error:
            weights = {k: values[f"weights.{k}"] for k in ("W", "Q_tilde", "R_tilde")}
            raise ParameterError("weights", weights, f"no LQ design ({config.design}): "
                                                     f"{error}") from None
        declare_parameters(self, CONTROLLER, values, READ_ONLY)
        self._values = values
        self._config = config
        self._design = design
        self._servo = ServoController(design.K, config.acceleration_limits)
        self._sup = Supervisor(config, self._servo)
        self._output = CommandOutput(config)
        self._stats = LoopStats()
        self._throttle = Throttle(WARN_PERIOD)
        self._pending: tuple[dict[str, Any], ControllerConfig, LqDesign | None] | None = None
        self._gain_updates = 0
        self._now = time.perf_counter
        self._started = self._now()
        self._last_diag = self._started

        self._cmd = Float64MultiArray()
        self._cmd.layout.dim = [MultiArrayDimension(label="joints", size=2, stride=2)]
        self._cmd_dim = self._cmd.layout.dim[0]  # label: stamp of the joint state used
        self._cmd.data = [0.0, 0.0]
        self._cmd_data = self._cmd.data  # array('d'): written in place each tick
        self._cmd_pub = self.create_publisher(Float64MultiArray, self._output.topic,
                                              COMMAND_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", RELIABLE_QOS)
        self.create_subscription(JointState, "joint_states", self._on_joint_state,
                                 SENSOR_SUBSCRIBE_QOS)
        self.create_subscription(PointStamped, "zmp/measured", self._on_zmp, SENSOR_SUBSCRIBE_QOS,
                                 raw=True)
        self.create_subscription(PointStamped, "zmp/reference", self._on_reference, RELIABLE_QOS)
        self._on_state = config.loop_mode == "on_state"
        if self._on_state:
            self._watchdog_period = config.state_timeout / 4.0
            self.create_timer(self._watchdog_period, self._watchdog)
        else:
            self.create_timer(1.0 / config.control_rate_hz, self._tick)
        self.create_timer(1.0 / config.diagnostics_rate_hz, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f"LQ servo ({config.design}, {config.control_rate_hz:g} Hz, loop_mode "
            f"{config.loop_mode}) K = {_format_gain(design)}; command_interface "
            f"{config.command_interface} on {self._output.topic}; waiting for joint_states "
            f"{list(config.joint_names)} and zmp/measured")

    # -- inputs ----------------------------------------------------------------------------

    def _on_joint_state(self, msg: JointState) -> None:
        rejection = self._sup.on_joint_state(msg.name, msg.position, msg.velocity, self._now())
        if rejection is not None:
            self._warn(f"joint_states.{rejection.value}",
                       f"ignored a joint_states message ({rejection.value}: "
                       f"{self._sup.reader.last_detail}); "
                       f"{self._sup.counters.joint_state_rejected[rejection.value]} so far")
            return
        stamp = msg.header.stamp
        self._cmd_dim.label = f"joints@{stamp.sec}.{stamp.nanosec:09d}"
        if self._on_state:
            self._tick()

    def _on_zmp(self, raw: bytes) -> None:
        # A raw subscription: only x is read, no PointStamped is built (see point_stamped_x).
        try:
            x = point_stamped_x(raw)
        except ValueError:
            x = deserialize_message(raw, PointStamped).point.x
        if self._sup.on_zmp(x, self._now()) is not None:
            self._warn("zmp", f"ignored a non-finite zmp/measured x = {x}; "
                              f"{self._sup.counters.zmp_rejected} so far")

    def _on_reference(self, msg: PointStamped) -> None:
        x = msg.point.x
        clamped_before = self._sup.counters.reference_clamped
        if self._sup.on_reference(x) is not None:
            self._warn("reference", f"ignored a non-finite zmp/reference x = {x}; "
                                    f"{self._sup.counters.reference_rejected} so far")
        elif self._sup.counters.reference_clamped != clamped_before:
            low, high = self._sup.reference_bounds
            self._warn("reference_clamped", f"zmp/reference x = {x:.4g} m clamped to "
                                            f"[{low:.4g}, {high:.4g}] m (support_interval less "
                                            f"reference_margin)")

    def _warn(self, key: str, message: str) -> None:
        if self._throttle.due(key, self._now()):
            self.get_logger().warning(message)

    # -- the loop (hot path: no logging, no allocation beyond the message) -----------------

    def _tick(self) -> None:
        start = self._now()
        command = self._sup.tick(start)
        if command is not None:
            if self._output.integrator is not None:
                command = self._output.output(command, self._sup, start)
            data = self._cmd_data
            data[0], data[1] = command
            self._cmd_pub.publish(self._cmd)
            self._stats.record(start, self._now() - start)

    def _watchdog(self) -> None:
        # on_state mode: joint states drive the loop; this covers a stream that stopped.
        if self._sup.mode is not Mode.WAITING and (
                self._now() - self._sup.last_tick >= self._watchdog_period):
            self._tick()

    # -- parameters --------------------------------------------------------------------------

    def _validate_parameters(self, parameters: list) -> SetParametersResult:
        merged = dict(self._values)
        merged.update({p.name: plain(p.value) for p in parameters})
        try:
            config = ControllerConfig.from_parameters(merged)
            design = None
            if any(p.name.startswith(REDESIGN) for p in parameters):
                design = design_for(config)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        except (LqDesignError, ValueError) as error:
            names = ", ".join(p.name for p in parameters)
            return SetParametersResult(successful=False,
                                       reason=f"no LQ design with {names}: {error}")
        self._pending = (merged, config, design)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list) -> None:
        if self._pending is None:
            return
        merged, config, design = self._pending
        self._pending = None
        self._values, self._config = merged, config
        self._sup.configure(config)
        self._output.configure(config)
        if design is not None:
            self._servo.set_gain(design.K)  # one assignment of the new gain tuple
            self._design = design
            self._gain_updates += 1
            self.get_logger().info(f"re-designed after {[p.name for p in parameters]}: "
                                   f"K = {_format_gain(design)}")

    # -- diagnostics -------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        now = self._now()
        sup = self._sup
        counters = sup.counters
        rate, mean, peak, ticks = self._stats.take()
        mode = sup.mode
        window = now - self._last_diag
        self._last_diag = now
        if mode is Mode.ACTIVE:
            level, message = DiagnosticStatus.OK, "tracking the ZMP reference"
            if sup.saturated:
                level, message = DiagnosticStatus.WARN, "command saturated at acceleration_limits"
            elif self._output.clipped:
                level, message = (DiagnosticStatus.WARN, "setpoint clipped at velocity_limits "
                                                         "or joint_position_limits")
        elif mode is Mode.RESUMING:
            level, message = DiagnosticStatus.WARN, "inputs back: blending into the LQ command"
        elif mode is Mode.SAFE:
            level, message = (DiagnosticStatus.ERROR,
                              f"safe mode: joint_states or zmp/measured older than "
                              f"{sup.timeout:g} s; damping the joints, integrators frozen")
        else:
            level, message = DiagnosticStatus.WARN, "waiting for joint_states and zmp/measured"
        design = self._design
        spectral_abscissa = float(max(design.poles_s.real))
        values = {
            "watchdog": mode.value,
            "loop_mode": self._config.loop_mode,
            "design": self._config.design,
            "control_rate_hz": f"{self._config.control_rate_hz:g}",
            "loop_rate_hz": _num(rate),
            "compute_time_mean_us": _num(mean * 1e6),
            "compute_time_max_us": _num(peak * 1e6),
            "commands_in_window": str(ticks),
            "window_s": f"{window:.3f}",
            "gain_K": _format_gain(design),
            "gain_updates": str(self._gain_updates),
            "closed_loop_max_real_pole": f"{spectral_abscissa:.6g}",
            "reference": _num(sup.reference if sup.reference is not None else math.nan),
            "zmp_measured": _num(sup.zmp),
            "integrator_z": _num(self._servo.z),
            "integrator_v": _num(self._servo.v),
            "saturated": str(sup.saturated).lower(),
            "saturated_commands": str(counters.saturated),
            "commands": str(counters.commands),
            "unsafe_commands": str(counters.unsafe_commands),
            "safe_mode_entries": str(counters.safe_mode_entries),
            "resumes": str(counters.resumes),
            "rejected_messages": str(counters.rejected),
            "rejected_joint_states": str(sum(counters.joint_state_rejected.values())),
            **{f"rejected_joint_states.{k}": str(v)
               for k, v in counters.joint_state_rejected.items()},
            "rejected_zmp": str(counters.zmp_rejected),
            "rejected_references": str(counters.reference_rejected),
            "references_clamped": str(counters.reference_clamped),
            "command_interface": self._output.interface,
            **self._output.diagnostics(),
        }
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: ZMP balance controller",
                                  message=message, hardware_id=self.get_fully_qualified_name(),
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        array_msg = DiagnosticArray(status=[status])
        array_msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array_msg)


def _num(value: float) -> str:
    return f"{value:.6g}" if math.isfinite(value) else "nan"


def main(args: list[str] | None = None) -> int:
    """Console script ``controller``."""
    return run(ControllerNode, CONTROLLER, args)


if __name__ == "__main__":
    raise SystemExit(main())
