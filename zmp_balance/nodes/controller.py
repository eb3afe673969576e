"""The ZMP balance controller node: the paper's LQ servo (eq. 10-12) over ROS 2 topics.

Subscribes (relative names, so namespaces and remapping work):
  ``joint_states`` (sensor_msgs/JointState; joints found by name) and ``zmp/measured``
  (geometry_msgs/PointStamped, x; and y with ``planes: [sagittal, lateral]``) with
  best-effort depth-1 QoS; ``zmp/reference`` (geometry_msgs/PointStamped, x (and y); each
  clamped to its plane's support interval less ``reference_margin``) reliable depth 10.
  With ``zmp_source: wrench``, instead of ``zmp/measured``: each of ``wrench.topics``
  (geometry_msgs/WrenchStamped, best-effort depth 1), the ZMP computed from
  them in the core (``Supervisor.on_wrench``, docs/wrench_input.md).
Publishes:
  ``joint_acceleration_command`` (std_msgs/Float64MultiArray, data = [θ̈1, θ̈2] in
  ``joint_names`` order, rad/s², reliable depth 1; with ``planes: [sagittal, lateral]``
  [θ̈1, θ̈2 of joint_names, θ̈1, θ̈2 of lateral.joint_names], docs/planes.md), like a
  ros2_control forward command controller on acceleration interfaces; with
  ``command_interface`` velocity or position (one plane) instead ``joint_velocity_command``
  [θ̇1, θ̇2] rad/s or ``joint_position_command`` [θ1, θ2] rad, the LQ acceleration integrated
  into setpoints within ``velocity_limits`` and ``joint_position_limits``
  (:mod:`zmp_balance.control.command_output`); the same layout.
  ``layout.dim[0].label`` is ``joints@<sec>.<nanosec>``,
  the header stamp of the joint_states sample the command was computed from (its age; the
  benchmarks' latency correlation; forward command controllers read only ``data``);
  ``diagnostics`` (diagnostic_msgs/DiagnosticArray, reliable depth 10) at
  ``diagnostics_rate_hz``; with ``zmp_source: wrench``, ``zmp/estimated``
  (geometry_msgs/PointStamped in ``frame_id``: x, y of the ZMP the controller uses, z = 0; the
  stamp of the wrench that completed it; reliable depth 1) for every ZMP computed.

``balance_mode: lq`` (the default) commands the LQ servo u = −K x; ``balance_mode: mpc`` the
support MPC (``zmp_balance.control.mpc.SupportMpc``, docs/support_constraints.md): the LQ law
plus the smallest correction that keeps the predicted ZMP inside ``support_interval`` less
``mpc.zmp_margin``. A QP failure or a solve longer than ``mpc.time_budget`` of the period gives
the LQ law for that period (counted in the diagnostics ``mpc_*``); the Supervisor's limit check
stays after either law. Building the MPC takes tens of ms: at start-up, and after a parameter
change in a worker thread, while the running controller keeps commanding; the new one is
swapped in by the next tick with the integrators carried over.

``loop_mode: timer`` computes the command at ``control_rate_hz``; ``on_state`` in each joint_states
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
import threading
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from zmp_balance.control.command_output import CommandOutput
from zmp_balance.control.design import LqDesign, LqDesignError, two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.mpc import MpcCounters, SupportMpc, support_mpc_for
from zmp_balance.control.planes import PlanesSupervisor
from zmp_balance.control.supervisor import LoopStats, Mode, Supervisor, Throttle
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
from zmp_balance.params import (
    CONTROLLER,
    LATERAL_PREFIX,
    LATERAL_ZMP_SIGN,
    ControllerConfig,
    ParameterError,
)

__all__ = ["ControllerNode", "design_for", "main", "point_stamped_x", "point_stamped_xy",
           "wrench_stamped_fields"]

READ_ONLY = ("joint_names", "control_rate_hz", "loop_mode", "diagnostics_rate_hz",
             "zmp_source", "wrench.topics", "joint_position_limits", "planes",
             "lateral.joint_names")
"""Fixed after start: they shape the node's timers and name lookup."""

REDESIGN = ("robot.", "weights.", "design", "allow_l2_zero", "lateral.robot.",
            "lateral.weights.")
"""A change of a parameter starting with one of these re-designs K."""

REBUILD_MPC = (*REDESIGN, "balance_mode", "mpc.", "support_interval")
"""In balance_mode mpc, a change of one of these rebuilds the MPC (off the control path);
acceleration_limits only rescale its command rows (cheap, at once)."""

WARN_PERIOD = 2.0
"""Seconds between two warnings of the same kind (bad messages)."""


def design_for(config: ControllerConfig) -> LqDesign:
    """The LQ servo of ``config``: discrete at control_rate_hz, or continuous."""
    rate = config.control_rate_hz if config.design == "discrete" else None
    return two_mass_servo_design(config.robot, config.weights, rate)


def lateral_design_for(config: ControllerConfig) -> LqDesign | None:
    """The lateral plane's LQ servo (its own robot and weights), None with one plane."""
    return None if config.lateral is None else design_for(config.lateral)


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
    little, offset = _point_offset(raw)
    return _CDR_FLOAT64[little].unpack_from(raw, offset)[0]


def _header_end(raw: bytes) -> tuple[int, int]:
    """(byte order, offset just past header.frame_id's bytes) of a plain CDR stamped message;
    ValueError for another encoding."""
    if len(raw) < 16 or raw[0] != 0 or raw[1] > 1:
        raise ValueError("not a plain CDR buffer")
    little = raw[1]
    (length,) = _CDR_UINT32[little].unpack_from(raw, 12)
    return little, 16 + length


def _aligned(offset: int) -> int:
    """``offset`` rounded up to a float64 boundary (counted from the end of the 4-byte
    encapsulation header)."""
    return offset + (-(offset - 4) % 8)


def _point_offset(raw: bytes) -> tuple[int, int]:
    """(byte order, offset of point.x) of a serialized PointStamped; ValueError if short."""
    little, end = _header_end(raw)
    offset = _aligned(end)
    if offset + 24 > len(raw):
        raise ValueError("buffer too short for a PointStamped")
    return little, offset


_CDR_XY = {0: struct.Struct(">2d"), 1: struct.Struct("<2d")}


def point_stamped_xy(raw: bytes) -> tuple[float, float]:
    """(point.x, point.y) of a serialized PointStamped, read in place (the layout of
    :func:`point_stamped_x`); ValueError as there."""
    little, offset = _point_offset(raw)
    return _CDR_XY[little].unpack_from(raw, offset)


def build_mpc(config: ControllerConfig, design: LqDesign) -> SupportMpc:
    """:func:`support_mpc_for`, with its errors as one-line ParameterErrors."""
    try:
        return support_mpc_for(config, design)
    except ImportError as error:
        raise ParameterError("balance_mode", "mpc", f"needs the daqp package ({error}); "
                                                    f"pip install daqp") from None
    except ValueError as error:
        raise ParameterError("balance_mode", "mpc", f"no MPC with these parameters: "
                                                    f"{error}") from None


_CDR_SIX = {0: struct.Struct(">6d"), 1: struct.Struct("<6d")}
_CDR_STAMP = {0: struct.Struct(">iI"), 1: struct.Struct("<iI")}


def wrench_stamped_fields(raw: bytes) -> tuple[int, int, str, tuple[float, ...]]:
    """(stamp sec, nanosec, header.frame_id, (f_x, f_y, f_z, τ_x, τ_y, τ_z)) of a serialized
    geometry_msgs/WrenchStamped, read in place (the layout of :func:`point_stamped_x`, with
    six float64 after the header). ValueError for another encoding, a short buffer or a
    frame_id that is not NUL-terminated UTF-8: the caller then deserializes the message."""
    little, offset = _header_end(raw)
    sec, nanosec = _CDR_STAMP[little].unpack_from(raw, 4)
    if offset == 16 or offset > len(raw) or raw[offset - 1] != 0:
        raise ValueError("bad frame_id string")
    frame_id = raw[16:offset - 1].decode()
    offset = _aligned(offset)
    if offset + 48 > len(raw):
        raise ValueError("buffer too short for a WrenchStamped")
    return sec, nanosec, frame_id, _CDR_SIX[little].unpack_from(raw, offset)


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
        prefix = ""
        try:
            design = design_for(config)
            prefix = LATERAL_PREFIX
            lateral_design = lateral_design_for(config)
        except LqDesignError as error:
            weights = {k: values[f"{prefix}weights.{k}"] for k in ("W", "Q_tilde", "R_tilde")}
            raise ParameterError(f"{prefix}weights", weights, f"no LQ design ({config.design}): "
                                                              f"{error}") from None
        declare_parameters(self, CONTROLLER, values, READ_ONLY)
        self._values = values
        self._config = config
        self._design = design
        self._servo = ServoController(design.K, config.acceleration_limits)
        # balance_mode mpc: the MPC, built here before any timer runs (tens of ms).
        self._mpc = build_mpc(config, design) if config.balance_mode == "mpc" else None
        # One Supervisor per plane under one watchdog (control/planes.py); _sup is the
        # sagittal plane's (the MPC, when chosen, is its law).
        self._lateral_design = lateral_design
        self._lateral_servo = (ServoController(lateral_design.K,
                                               config.lateral.acceleration_limits)
                               if lateral_design is not None and config.lateral is not None
                               else None)
        controllers = [self._mpc if self._mpc is not None else self._servo]
        if self._lateral_servo is not None:
            controllers.append(self._lateral_servo)
        self._planes = PlanesSupervisor(config, controllers)
        self._sup: Supervisor = self._planes.sagittal
        self._lateral = self._planes.lateral
        self._mpc_counters = self._mpc.counters if self._mpc is not None else MpcCounters()
        self._mpc_generation = 0  # of the newest MPC requested; a worker's older one is dropped
        self._mpc_ready: tuple[int, SupportMpc, LqDesign] | None = None
        self._mpc_rebuilds = 0
        self._mpc_build_error = ""
        self._mpc_max_solve = math.nan
        self._fallbacks_seen = 0
        self._output = CommandOutput(config)
        self._stats = LoopStats()
        self._throttle = Throttle(WARN_PERIOD)
        self._pending: tuple[dict[str, Any], ControllerConfig, LqDesign | None,
                             LqDesign | None, bool] | None = None
        self._gain_updates = 0
        self._now = time.perf_counter
        self._started = self._now()
        self._last_diag = self._started

        self._cmd = Float64MultiArray()
        joints = 2 * len(config.planes)
        self._cmd.layout.dim = [MultiArrayDimension(label="joints", size=joints, stride=joints)]
        self._cmd_dim = self._cmd.layout.dim[0]  # label: stamp of the joint state used
        self._cmd.data = [0.0] * joints
        self._cmd_data = self._cmd.data  # array('d'): written in place each tick
        self._cmd_pub = self.create_publisher(Float64MultiArray, self._output.topic,
                                              COMMAND_QOS)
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
            zmp_input = " and ".join(s.topic for s in config.wrench.sensors)
        else:
            self.create_subscription(PointStamped, "zmp/measured", self._on_zmp,
                                     SENSOR_SUBSCRIBE_QOS, raw=True)
            zmp_input = "zmp/measured"
        self._zmp_input = zmp_input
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
        law = ("LQ servo + support MPC (balance_mode mpc)" if self._mpc is not None
               else "LQ servo")
        joint_names = list(config.joint_names)
        lateral_text = ""
        if lateral_design is not None and config.lateral is not None:
            joint_names += list(config.lateral.joint_names)
            lateral_text = f", lateral K = {_format_gain(lateral_design)}"
        self.get_logger().info(
            f"{law} ({config.design}, {config.control_rate_hz:g} Hz, loop_mode "
            f"{config.loop_mode}) K = {_format_gain(design)}{lateral_text}; command_interface "
            f"{config.command_interface} on {self._output.topic}; waiting for joint_states "
            f"{joint_names} and {zmp_input}")

    # -- inputs ----------------------------------------------------------------------------

    def _on_joint_state(self, msg: JointState) -> None:
        rejected = self._planes.on_joint_state(msg.name, msg.position, msg.velocity,
                                               self._now())
        if rejected is not None:
            sup, rejection = rejected
            self._warn(f"joint_states.{rejection.value}",
                       f"ignored a joint_states message ({rejection.value}: "
                       f"{sup.reader.last_detail}); "
                       f"{sup.counters.joint_state_rejected[rejection.value]} so far")
            return
        stamp = msg.header.stamp
        self._cmd_dim.label = f"joints@{stamp.sec}.{stamp.nanosec:09d}"
        if self._on_state:
            self._tick()

    def _on_zmp(self, raw: bytes) -> None:
        # A raw subscription: only x is read, no PointStamped is built (see point_stamped_x).
        if self._lateral is not None:
            self._on_zmp_xy(raw)
            return
        try:
            x = point_stamped_x(raw)
        except ValueError:
            x = deserialize_message(raw, PointStamped).point.x
        if self._sup.on_zmp(x, self._now()) is not None:
            self._warn("zmp", f"ignored a non-finite zmp/measured x = {x}; "
                              f"{self._sup.counters.zmp_rejected} so far")

    def _on_zmp_xy(self, raw: bytes) -> None:
        try:
            x, y = point_stamped_xy(raw)
        except ValueError:
            point = deserialize_message(raw, PointStamped).point
            x, y = point.x, point.y
        rejected = self._planes.on_zmp(x, y, self._now())
        if rejected is not None:
            sup = rejected[0]
            self._warn("zmp", f"ignored a non-finite zmp/measured (x, y) = ({x}, {y}); "
                              f"{sup.counters.zmp_rejected} so far")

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
        sup = self._sup
        measured = sup.counters.zmp_measurements
        rejection = self._planes.on_wrench(index, frame, (fx, fy, fz), (tx, ty, tz),
                                           self._now())
        if rejection is not None:
            sensor = self._config.wrench.sensors[index]
            self._warn(f"wrench.{rejection.value}",
                       f"ignored a {sensor.topic} wrench ({rejection.value}: frame "
                       f"'{frame}' (expected '{sensor.frame_id}'), force [{fx}, {fy}, {fz}] "
                       f"N, torque [{tx}, {ty}, {tz}] N*m); "
                       f"{sup.counters.wrench_rejected[rejection.value]} so far")
        elif sup.counters.zmp_measurements != measured:
            point = self._estimated
            point.header.stamp.sec, point.header.stamp.nanosec = sec, nanosec
            point.point.x, point.point.y = sup.zmp, sup.zmp_y
            self._estimated_pub.publish(point)
        elif not sup.in_contact:
            self._warn("no_contact", f"no foot in contact (normal force <= "
                                     f"{self._config.wrench.min_normal_force:g} N): no ZMP, "
                                     f"safe mode")

    def _on_reference(self, msg: PointStamped) -> None:
        x = msg.point.x
        if self._lateral is not None:
            self._on_reference_xy(x, msg.point.y)
            return
        clamped_before = self._sup.counters.reference_clamped
        if self._sup.on_reference(x) is not None:
            self._warn("reference", f"ignored a non-finite zmp/reference x = {x}; "
                                    f"{self._sup.counters.reference_rejected} so far")
        elif self._sup.counters.reference_clamped != clamped_before:
            low, high = self._sup.reference_bounds
            self._warn("reference_clamped", f"zmp/reference x = {x:.4g} m clamped to "
                                            f"[{low:.4g}, {high:.4g}] m (support_interval less "
                                            f"reference_margin)")

    def _on_reference_xy(self, x: float, y: float) -> None:
        sups = self._planes.supervisors
        clamped_before = [s.counters.reference_clamped for s in sups]
        rejected = self._planes.on_reference(x, y)
        if rejected is not None:
            self._warn("reference", f"ignored a non-finite zmp/reference (x, y) = ({x}, {y}); "
                                    f"{rejected[0].counters.reference_rejected} so far")
        elif [s.counters.reference_clamped for s in sups] != clamped_before:
            (lx, hx), (ly, hy) = self._sup.reference_bounds, self._lateral_bounds()
            self._warn("reference_clamped", f"zmp/reference (x, y) = ({x:.4g}, {y:.4g}) m "
                                            f"clamped to x in [{lx:.4g}, {hx:.4g}] m, y in "
                                            f"[{ly:.4g}, {hy:.4g}] m (support intervals less "
                                            f"reference_margin)")

    def _lateral_bounds(self) -> tuple[float, float]:
        """The lateral reference bounds in y (the lateral supervisor's are in p = −y)."""
        assert self._lateral is not None
        a, b = (LATERAL_ZMP_SIGN * v for v in self._lateral.reference_bounds)
        return (a, b) if a <= b else (b, a)

    def _warn(self, key: str, message: str) -> None:
        if self._throttle.due(key, self._now()):
            self.get_logger().warning(message)

    # -- the loop (hot path: no logging, no allocation beyond the message) -----------------

    def _tick(self) -> None:
        if self._mpc_ready is not None:
            self._swap_mpc()
        start = self._now()
        command = self._planes.tick(start)
        if command is not None:
            if self._output.integrator is not None:
                command = self._output.output(command, self._sup, start)
            data = self._cmd_data
            if self._lateral is None:
                data[0], data[1] = command
            else:
                data[0], data[1], data[2], data[3] = command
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
            design = lateral_design = None
            if any(p.name.startswith(REDESIGN) for p in parameters):
                design = design_for(config)
                lateral_design = lateral_design_for(config)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        except (LqDesignError, ValueError) as error:
            names = ", ".join(p.name for p in parameters)
            return SetParametersResult(successful=False,
                                       reason=f"no LQ design with {names}: {error}")
        self._pending = (merged, config, design, lateral_design,
                         any(p.name.startswith(REBUILD_MPC) for p in parameters))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list) -> None:
        if self._pending is None:
            return
        merged, config, design, lateral_design, rebuild = self._pending
        self._pending = None
        self._values, self._config = merged, config
        self._planes.configure(config)
        self._output.configure(config)
        names = [p.name for p in parameters]
        if lateral_design is not None and self._lateral_servo is not None:
            self._lateral_servo.set_gain(lateral_design.K)
            self._lateral_design = lateral_design
        if config.balance_mode == "mpc":
            if rebuild:
                # The running law keeps commanding until the new MPC is built (worker thread).
                self._request_mpc(config, design if design is not None else self._design,
                                  names)
            return
        if self._mpc is not None:  # mpc -> lq: the servo takes over the integrators at once
            self._request_mpc(None, None, names)
        if design is not None:
            self._servo.set_gain(design.K)  # one assignment of the new gain tuple
            self._design = design
            self._gain_updates += 1
            self.get_logger().info(f"re-designed after {names}: K = {_format_gain(design)}")

    # -- the MPC, rebuilt off the control path --------------------------------------------

    def _request_mpc(self, config: ControllerConfig | None, design: LqDesign | None,
                     names: list[str]) -> None:
        """Build the MPC of ``config`` in a worker thread (None: back to the LQ servo now)."""
        self._mpc_generation += 1
        generation = self._mpc_generation
        if config is None or design is None:
            self._mpc_ready = None
            current = self._sup.controller
            self._servo.reset(current.z, current.v)
            self._servo.set_limits(self._config.acceleration_limits)
            self._sup.controller = self._servo
            self._mpc = None
            self.get_logger().info(f"balance_mode lq after {names}: the LQ servo commands")
            return

        def build() -> None:
            try:
                mpc = build_mpc(config, design)
            except ParameterError as error:
                self._mpc_build_error = str(error)
                self.get_logger().error(f"MPC not rebuilt after {names}: {error}; the running "
                                        f"controller stays")
                return
            if generation == self._mpc_generation:  # else a newer request supersedes it
                self._mpc_ready = (generation, mpc, design)

        threading.Thread(target=build, name="mpc_build", daemon=True).start()

    def _swap_mpc(self) -> None:
        """On the executor thread (the tick): the built MPC replaces the running law."""
        ready, self._mpc_ready = self._mpc_ready, None
        if ready is None or ready[0] != self._mpc_generation:
            return
        _, mpc, design = ready
        current = self._sup.controller
        mpc.reset(current.z, current.v)  # the integrators carry over: no bump
        mpc.set_limits(self._config.acceleration_limits)
        mpc.counters = self._mpc_counters  # the diagnostics count on across rebuilds
        self._sup.controller = mpc
        self._mpc = mpc
        self._mpc_rebuilds += 1
        self._mpc_build_error = ""
        if design is not self._design:
            self._servo.set_gain(design.K)
            self._design = design
            self._gain_updates += 1
        self.get_logger().info(f"support MPC (re)built and running: K = {_format_gain(design)}")

    # -- diagnostics -------------------------------------------------------------------------

    def _mpc_diagnostics(self) -> dict[str, str]:
        counters = self._mpc_counters
        times, counters.solve_times = counters.solve_times, []  # this window's solves
        if times:
            window = np.asarray(times) * 1e6
            p50, p99, peak = (float(np.percentile(window, 50)), float(np.percentile(window, 99)),
                              float(window.max()))
            self._mpc_max_solve = peak if not peak <= self._mpc_max_solve else \
                self._mpc_max_solve
        else:
            p50 = p99 = peak = math.nan
        budget = self._config.mpc.time_budget / self._config.control_rate_hz
        return {
            "balance_mode": "mpc" if self._mpc is not None else "lq",
            "mpc_periods": str(counters.periods),
            "mpc_active": str(counters.active),
            "mpc_solves": str(counters.solved),
            "mpc_fallbacks": str(counters.fallbacks),
            "mpc_failures": str(counters.failures),
            "mpc_overruns": str(counters.overruns),
            "mpc_slack_used": str(counters.slack_used),
            "mpc_last_status": counters.last_status,
            "mpc_last_fallback": counters.last_fallback,
            "mpc_solve_time_p50_us": _num(p50),
            "mpc_solve_time_p99_us": _num(p99),
            "mpc_solve_time_max_us": _num(peak),
            "mpc_solve_time_max_total_us": _num(self._mpc_max_solve),
            "mpc_time_budget_us": _num(budget * 1e6),
            "mpc_rebuilds": str(self._mpc_rebuilds),
            "mpc_build_error": self._mpc_build_error,
        }

    @staticmethod
    def _lateral_diagnostics(sup: Supervisor, design: LqDesign) -> dict[str, str]:
        return {LATERAL_PREFIX + k: v for k, v in _lateral_keys(sup, design).items()}

    def _publish_diagnostics(self) -> None:
        if self._mpc_ready is not None and self._sup.mode is Mode.WAITING:
            self._swap_mpc()  # no tick runs while waiting (loop_mode on_state)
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
            elif self._mpc is not None and self._mpc_counters.fallbacks > self._fallbacks_seen:
                level, message = (DiagnosticStatus.WARN,
                                  f"MPC fell back to the LQ law in "
                                  f"{self._mpc_counters.fallbacks - self._fallbacks_seen} "
                                  f"period(s) of this window "
                                  f"(latest: {self._mpc_counters.last_fallback})")
            elif self._output.clipped:
                level, message = (DiagnosticStatus.WARN, "setpoint clipped at velocity_limits "
                                                         "or joint_position_limits")
        elif mode is Mode.RESUMING:
            level, message = DiagnosticStatus.WARN, "inputs back: blending into the LQ command"
        elif mode is Mode.SAFE and not sup.in_contact:
            level, message = (DiagnosticStatus.ERROR,
                              "safe mode: no foot in contact, no ZMP; damping the joints, "
                              "integrators frozen")
        elif mode is Mode.SAFE:
            level, message = (DiagnosticStatus.ERROR,
                              f"safe mode: joint_states or {self._zmp_input} older than "
                              f"{sup.timeout:g} s; damping the joints, integrators frozen")
        else:
            level, message = (DiagnosticStatus.WARN,
                              f"waiting for joint_states and {self._zmp_input}")
        self._fallbacks_seen = self._mpc_counters.fallbacks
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
            "integrator_z": _num(self._sup.controller.z),
            "integrator_v": _num(self._sup.controller.v),
            "saturated": str(sup.saturated).lower(),
            "saturated_commands": str(counters.saturated),
            "commands": str(counters.commands),
            "unsafe_commands": str(counters.unsafe_commands),
            "safe_mode_entries": str(counters.safe_mode_entries),
            "resumes": str(counters.resumes),
            "rejected_messages": str(sum(s.counters.rejected for s in self._planes.supervisors)),
            "rejected_joint_states": str(sum(counters.joint_state_rejected.values())),
            **{f"rejected_joint_states.{k}": str(v)
               for k, v in counters.joint_state_rejected.items()},
            "rejected_zmp": str(counters.zmp_rejected),
            "rejected_references": str(counters.reference_rejected),
            "references_clamped": str(counters.reference_clamped),
            **self._mpc_diagnostics(),
            "zmp_source": self._config.zmp_source,
            "command_interface": self._output.interface,
            **self._output.diagnostics(),
        }
        if self._lateral is not None and self._lateral_design is not None:
            values["planes"] = ",".join(self._config.planes)
            values.update(self._lateral_diagnostics(self._lateral, self._lateral_design))
        if self._config.zmp_source == "wrench":
            values.update({
                "zmp_measured_y": _num(sup.zmp_y),
                "in_contact": str(sup.in_contact).lower(),
                "feet_in_contact": str(sup.feet_in_contact),
                "wrenches": str(counters.wrenches),
                "no_contact_wrenches": str(counters.no_contact),
                "rejected_wrenches": str(sum(counters.wrench_rejected.values())),
                **{f"rejected_wrenches.{k}": str(v) for k, v in counters.wrench_rejected.items()},
            })
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: ZMP balance controller",
                                  message=message, hardware_id=self.get_fully_qualified_name(),
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        array_msg = DiagnosticArray(status=[status])
        array_msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array_msg)


def _lateral_keys(sup: Supervisor, design: LqDesign) -> dict[str, str]:
    """The lateral plane's diagnostics, in y (the supervisor's p = −y turned back)."""
    counters = sup.counters
    sign = LATERAL_ZMP_SIGN
    reference = sup.reference if sup.reference is not None else math.nan
    return {
        "gain_K": _format_gain(design),
        "closed_loop_max_real_pole": f"{float(max(design.poles_s.real)):.6g}",
        "reference": _num(sign * reference),
        "zmp_measured": _num(sign * sup.zmp),
        "integrator_z": _num(sup.controller.z),
        "integrator_v": _num(sup.controller.v),
        "saturated": str(sup.saturated).lower(),
        "saturated_commands": str(counters.saturated),
        "unsafe_commands": str(counters.unsafe_commands),
        "rejected_joint_states": str(sum(counters.joint_state_rejected.values())),
        **{f"rejected_joint_states.{k}": str(v)
           for k, v in counters.joint_state_rejected.items()},
        "rejected_zmp": str(counters.zmp_rejected),
        "rejected_references": str(counters.reference_rejected),
        "references_clamped": str(counters.reference_clamped),
    }


def _num(value: float) -> str:
    return f"{value:.6g}" if math.isfinite(value) else "nan"


def main(args: list[str] | None = None) -> int:
    """Console script ``controller``."""
    return run(ControllerNode, CONTROLLER, args)


if __name__ == "__main__":
    raise SystemExit(main())
