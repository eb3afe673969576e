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

  ``zmp/markers`` (visualization_msgs/MarkerArray, reliable depth 1) at ``markers_rate_hz``
  (0: none) for RViz and Foxglove (control/markers.py).

A managed (lifecycle) node: ``~/change_state``, ``~/get_state``,
``~/get_available_transitions``. ``autostart`` (the default) configures and activates it at
start-up; otherwise it waits unconfigured for a manager. It subscribes to ``joint_states`` from
start, so that **configure** can check the newest message (every configured joint named,
finite, inside ``joint_position_limits``; not at autostart, where the robot may not be up yet)
besides the parameters; it then builds the controller, the other subscriptions and the
(lifecycle) publishers. **activate** starts the timers and engages the core
(``BalanceController.activate``: from the measured posture, no bump); **deactivate** stops
them: nothing is published while inactive; **cleanup** drops what configure built;
**shutdown** also the joint_states subscription. docs/safety.md, "Engaging and disengaging".

``loop_mode: timer`` computes the command at ``control_rate_hz``; ``on_state`` in each
joint_states callback (a watchdog timer at 4/state_timeout Hz then covers a lost stream).
Nothing is published until a joint state and a measured ZMP have arrived. A parameter change
is validated (rules, the new design) in the parameter callback and applied after it; an
invalid set is refused with the reason and the running gain stays.
"""

from __future__ import annotations

import functools
import time
import traceback
from typing import Any

from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped, WrenchStamped
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.msg import SetParametersResult
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray

from zmp_balance.config import CONTROLLER, controller_config
from zmp_balance.config.parse import flag, markers_rate
from zmp_balance.control.controller import ERROR, BalanceController
from zmp_balance.control.design import LqDesignError
from zmp_balance.control.markers import balance_markers, plane_points, support_outline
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

PROCESS_PARAMETERS = ("autostart", "executor", "thread_priority")
"""Read and declared at start whatever ``autostart`` (run() needs them before any
transition); a bad one ends the process with status 2. The rest at the first configure."""

MARKER_LIFETIME_PERIODS = 3.0
"""A marker vanishes after this many marker periods without a new one (a stopped or
deactivated controller leaves nothing stale in RViz)."""

SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE

_MARKER_TYPES = {"line_strip": Marker.LINE_STRIP, "sphere": Marker.SPHERE}


def _logged(transition: Any) -> Any:
    """rclpy turns an exception in a transition callback into ERROR without a word: log it
    (with its traceback: a bug, not a bad parameter) before it does."""

    @functools.wraps(transition)
    def wrapper(self: ControllerNode, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            return transition(self, state)
        except Exception:
            self.get_logger().error(f"{transition.__name__} raised:\n{traceback.format_exc()}")
            raise

    return wrapper


class ConfigureError(Exception):
    """Why configure failed (one line) when the parameters are fine: the robot's joints."""


class ControllerNode(LifecycleNode):
    """Thin adapter: parameters → the core, messages → its calls, its output → topics; the
    lifecycle transitions → the core's activate/deactivate (module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(CONTROLLER, **kwargs)
        self._core: BalanceController | None = None
        self._values: dict[str, Any] | None = None  # the declared parameters, once declared
        self._joint_state: JointState | None = None  # the newest one, for configure's check
        self._active = False
        self._starting = False
        self._failure: Exception | None = None
        self._subscriptions_built: list = []
        self._publishers_built: list = []
        self._timers_built: list = []
        self._js_sub = None
        # rclpy 7.1 (Jazzy) raises out of ~/change_state for a transition the current state
        # does not have (activate while unconfigured), which ends the process (ros2/rclpy
        # #1209, fixed upstream by #1319): answer success = false instead, as rclcpp does.
        service = self._service_change_state
        service.callback = _refusing_unknown_transitions(service.callback, self)

    def setup(self) -> None:
        """run()'s start-up: the process parameters, the joint_states subscription; with
        ``autostart`` configure (without the joint check) and activate. A bad parameter at
        start-up raises ParameterError (run(): one [FATAL] line, status 2)."""
        process = read_parameters(self, CONTROLLER, PROCESS_PARAMETERS)
        flag(process, "autostart")
        declare_parameters(self, CONTROLLER, process)
        self._now = time.perf_counter
        self._js_sub = self.create_subscription(JointState, "joint_states",
                                                self._on_joint_state, SENSOR_SUBSCRIBE_QOS)
        if not process["autostart"]:
            self.get_logger().info("unconfigured (autostart false): waiting for a lifecycle "
                                   "manager (configure, then activate)")
            return
        self._starting = True
        try:
            if self.trigger_configure() != SUCCESS:
                failure = self._failure
                if isinstance(failure, ParameterError | LqDesignError):
                    raise failure
                raise RuntimeError(f"configure failed at start-up: {failure!r}")
        finally:
            self._starting = False
        if self.trigger_activate() != SUCCESS:
            raise RuntimeError(f"activate failed at start-up: {self._failure!r}")

    # -- lifecycle -------------------------------------------------------------------------

    @_logged
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Parameters → the core; the newest joint_states checked (not at autostart); the
        subscriptions and the lifecycle publishers. A failure: one line, unconfigured."""
        self._failure = None
        try:
            self._configure(check_joints=not self._starting)
        except (ParameterError, LqDesignError, ConfigureError) as error:
            self._failure = error
            if not self._starting:  # at start-up run() logs it as the one [FATAL] line
                self.get_logger().error(f"configure failed: {error}")
            self._teardown()
            return FAILURE
        return super().on_configure(state)

    @_logged
    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        core = self._core
        assert core is not None
        core.activate(self._now())
        self._cmd_dim.label = "joints"
        self._start_timers()
        self._active = True
        self.get_logger().info(
            f"active: commanding on {core.topic} once joint_states and {core.zmp_input} "
            f"arrive, starting from the measured posture")
        return super().on_activate(state)

    @_logged
    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._stop()
        self.get_logger().info(f"inactive: nothing published on {self._core.topic} (a "
                               f"forward_command_controller holds its last position setpoint; "
                               f"acceleration and velocity drives fall to their own command "
                               f"timeout)")
        return super().on_deactivate(state)

    @_logged
    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        self.get_logger().info("unconfigured")
        return super().on_cleanup(state)

    @_logged
    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        if self._js_sub is not None:
            self.destroy_subscription(self._js_sub)
            self._js_sub = None
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.get_logger().error("a transition raised: back to unconfigured")
        self._teardown()
        return SUCCESS

    def _configure(self, check_joints: bool) -> None:
        first = self._values is None
        values = read_parameters(self, CONTROLLER) if first else dict(self._values)
        config = controller_config(values)
        core = BalanceController(config, self._now)
        if check_joints:
            msg = self._joint_state
            problem = core.check_joints(None) if msg is None else core.check_joints(
                msg.name, msg.position, msg.velocity)
            if problem is not None:
                raise ConfigureError(problem)
        if first:
            declare_parameters(self, CONTROLLER, values)
            self.add_on_set_parameters_callback(self._validate_parameters)
            self.add_post_set_parameters_callback(self._apply_parameters)
        self._values = values
        self._config = config
        self._markers_rate = markers_rate(values)
        self._outline = _outline(values)
        self._core = core
        self._build(core, config)
        self.get_logger().info(core.describe())

    def _build(self, core: BalanceController, config: Any) -> None:
        """Publishers (lifecycle: silent unless active) and the input subscriptions."""
        self._cmd = Float64MultiArray()
        joints = len(config.joint_names)
        self._cmd.layout.dim = [MultiArrayDimension(label="joints", size=joints, stride=joints)]
        self._cmd_dim = self._cmd.layout.dim[0]  # label: stamp of the joint state used
        self._cmd.data = [0.0] * joints
        self._cmd_data = self._cmd.data  # array('d'): written in place each tick
        pubs = self._publishers_built
        self._cmd_pub = self.create_lifecycle_publisher(Float64MultiArray, core.topic,
                                                        COMMAND_QOS)
        self._diag_pub = self.create_lifecycle_publisher(DiagnosticArray, "diagnostics",
                                                         RELIABLE_QOS)
        self._markers_pub = self.create_lifecycle_publisher(MarkerArray, "zmp/markers",
                                                            SENSOR_PUBLISH_QOS)
        pubs += [self._cmd_pub, self._diag_pub, self._markers_pub]
        subs = self._subscriptions_built
        if config.zmp_source == "wrench":
            self._estimated = PointStamped()
            self._estimated.header.frame_id = config.frame_id
            self._estimated_pub = self.create_lifecycle_publisher(PointStamped, "zmp/estimated",
                                                                  SENSOR_PUBLISH_QOS)
            pubs.append(self._estimated_pub)
            for index, sensor in enumerate(config.wrench.sensors):
                subs.append(self.create_subscription(
                    WrenchStamped, sensor.topic,
                    lambda raw, i=index: self._on_wrench(i, raw), SENSOR_SUBSCRIBE_QOS,
                    raw=True))
        else:
            subs.append(self.create_subscription(PointStamped, "zmp/measured", self._on_zmp,
                                                 SENSOR_SUBSCRIBE_QOS, raw=True))
        subs.append(self.create_subscription(PointStamped, "zmp/reference", self._on_reference,
                                             RELIABLE_QOS))
        self._on_state = config.loop_mode == "on_state"
        self._watchdog_period = config.supervisor.state_timeout / 4.0

    def _start_timers(self) -> None:
        config = self._config
        timers = self._timers_built
        if self._on_state:
            timers.append(self.create_timer(self._watchdog_period, self._watchdog))
        else:
            timers.append(self.create_timer(1.0 / config.control_rate_hz, self._tick))
        timers.append(self.create_timer(1.0 / config.diagnostics_rate_hz,
                                        self._publish_diagnostics))
        if self._markers_rate > 0.0:
            seconds = MARKER_LIFETIME_PERIODS / self._markers_rate
            self._marker_lifetime = Duration(sec=int(seconds),
                                             nanosec=round((seconds - int(seconds)) * 1e9))
            timers.append(self.create_timer(1.0 / self._markers_rate, self._publish_markers))

    def _stop(self) -> None:
        """Inactive: no timer runs, the core returns no command."""
        self._active = False
        for timer in self._timers_built:
            self.destroy_timer(timer)
        self._timers_built.clear()
        if self._core is not None:
            self._core.deactivate()

    def _teardown(self) -> None:
        """Back to unconfigured: everything configure built is destroyed."""
        self._stop()
        for sub in self._subscriptions_built:
            self.destroy_subscription(sub)
        self._subscriptions_built.clear()
        for pub in self._publishers_built:
            self.destroy_lifecycle_publisher(pub)
        self._publishers_built.clear()
        self._core = None

    def _warn(self, message: str | None) -> None:
        if message is not None:
            self.get_logger().warning(message)

    # -- inputs ----------------------------------------------------------------------------

    def _on_joint_state(self, msg: JointState) -> None:
        self._joint_state = msg
        core = self._core
        if core is None:  # unconfigured: kept for configure's check only
            return
        accepted, warning = core.on_joint_state(msg.name, msg.position, msg.velocity,
                                                self._now())
        if not accepted:
            self._warn(warning)
            return
        stamp = msg.header.stamp
        self._cmd_dim.label = f"joints@{stamp.sec}.{stamp.nanosec:09d}"
        if self._on_state and self._active:
            self._tick()

    # A subscription destroyed at cleanup may still deliver what was queued: hence the
    # checks for a core (inputs) and for the active state (timers).

    def _on_zmp(self, raw: bytes) -> None:
        # A raw subscription: x and y are read in place, no PointStamped is built.
        core = self._core
        if core is None:
            return
        try:
            x, y = point_stamped_xy(raw)
        except ValueError:
            point = deserialize_message(raw, PointStamped).point
            x, y = point.x, point.y
        self._warn(core.on_zmp(x, y, self._now()))

    def _on_wrench(self, index: int, raw: bytes) -> None:
        # A raw subscription: the numbers are read from the CDR bytes (wrench_stamped_fields).
        core = self._core
        if core is None:
            return
        try:
            sec, nanosec, frame, (fx, fy, fz, tx, ty, tz) = wrench_stamped_fields(raw)
        except (ValueError, UnicodeDecodeError):
            msg = deserialize_message(raw, WrenchStamped)
            f, t = msg.wrench.force, msg.wrench.torque
            sec, nanosec, frame = msg.header.stamp.sec, msg.header.stamp.nanosec, \
                msg.header.frame_id
            fx, fy, fz, tx, ty, tz = f.x, f.y, f.z, t.x, t.y, t.z
        warning, estimate = core.on_wrench(index, frame, (fx, fy, fz), (tx, ty, tz),
                                           self._now())
        self._warn(warning)
        if estimate is not None:
            point = self._estimated
            point.header.stamp.sec, point.header.stamp.nanosec = sec, nanosec
            point.point.x, point.point.y = estimate
            self._estimated_pub.publish(point)

    def _on_reference(self, msg: PointStamped) -> None:
        core = self._core
        if core is not None:
            self._warn(core.on_reference(msg.point.x, msg.point.y, self._now()))

    # -- the loop (hot path: no logging, no allocation beyond the message) -----------------

    def _tick(self) -> None:
        if not self._active:
            return
        now = self._now
        data = self._core.tick(now(), now)
        if data is not None:
            out = self._cmd_data
            for i, value in enumerate(data):
                out[i] = value
            self._cmd_pub.publish(self._cmd)

    def _watchdog(self) -> None:
        # on_state mode: joint states drive the loop; this covers a stream that stopped.
        if not self._active:
            return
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
            if self._core is not None:  # unconfigured: the next configure builds from them
                self._core.validate(config, [p.name for p in parameters])
        except (ParameterError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._values = merged
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list) -> None:
        if self._core is None:
            return
        self._outline = _outline(self._values)
        for line in self._core.apply([p.name for p in parameters]):
            self.get_logger().info(line)

    # -- diagnostics -------------------------------------------------------------------------

    def _publish_diagnostics(self) -> None:
        if not self._active:
            return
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


    # -- markers -----------------------------------------------------------------------------

    def _publish_markers(self) -> None:
        if not self._active:
            return
        core = self._core
        stamp = self.get_clock().now().to_msg()
        lifetime = self._marker_lifetime
        array = MarkerArray()
        for shape in balance_markers(self._outline, plane_points(core.supervisor)):
            marker = Marker()
            marker.header.stamp = stamp
            marker.header.frame_id = self._config.frame_id
            marker.ns = shape.namespace
            marker.id = shape.id
            marker.type = _MARKER_TYPES[shape.kind]
            marker.action = Marker.ADD
            marker.lifetime = lifetime
            marker.pose.orientation.w = 1.0
            marker.color.r, marker.color.g, marker.color.b, marker.color.a = shape.color
            if shape.kind == "sphere":
                marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = \
                    shape.points[0]
                marker.scale.x = marker.scale.y = marker.scale.z = shape.scale
            else:
                marker.scale.x = shape.scale
                marker.points = [Point(x=x, y=y, z=z) for x, y, z in shape.points]
            array.markers.append(marker)
        self._markers_pub.publish(array)


def _refusing_unknown_transitions(callback: Any, node: LifecycleNode) -> Any:
    def change_state(request: ChangeState.Request, response: ChangeState.Response) -> Any:
        try:
            return callback(request, response)
        except _rclpy.RCLError as error:
            label = node._state_machine.current_state[1]
            transition = request.transition.label or request.transition.id
            node.get_logger().warning(f"transition {transition} refused: not available from "
                                      f"{label} ({str(error).split(',')[0]})")
            response.success = False
            return response

    return change_state


def _outline(values: dict[str, Any]) -> tuple[tuple[float, float], ...]:
    """The support polygon drawn: ``support_polygon``, or the rectangle ``support_interval``
    × ``lateral.support_interval`` (with one plane too: the foot's width)."""
    flat = values["support_polygon"]
    polygon = [(flat[2 * k], flat[2 * k + 1]) for k in range(len(flat) // 2)] if flat else None
    return support_outline(polygon, values["support_interval"],
                           values["lateral.support_interval"])


def main(args: list[str] | None = None) -> int:
    """Console script ``controller``."""
    return run(ControllerNode, CONTROLLER, args)


if __name__ == "__main__":
    raise SystemExit(main())
