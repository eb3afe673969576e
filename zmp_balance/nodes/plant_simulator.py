"""The plant simulator node: the simulated robot in real time over ROS 2 topics.

A thin shell around :class:`zmp_balance.plants.plant.Plant` (physics × drive:
``engine`` point_mass, point_mass with ``point_mass.tipping``, or mujoco, generated or
``mujoco.model_file``; ``command_interface`` acceleration, velocity or position; one or two
``planes``) and :class:`zmp_balance.plants.monitor.PlantMonitor` (edges, contact, commands,
falls, diagnostics). This file wires the topics; docs/plant_simulator.md describes them.

Subscribes:
  the command (std_msgs/Float64MultiArray over ``joint_names``, then ``lateral.joint_names``;
  best-effort depth 1, so it matches reliable and best-effort publishers):
  ``joint_acceleration_command`` [rad/s²], ``joint_velocity_command`` [rad/s] or
  ``joint_position_command`` [rad] by ``command_interface``; ``push`` (and with the lateral
  plane ``push/lateral``): std_msgs/Float64MultiArray [Δθ̇1, Δθ̇2] [rad/s], a velocity
  impulse on the plane's joints; ``push/hip`` (and ``push/hip_lateral``): std_msgs/Float64, a
  horizontal impulse [N·s] on the hip along +x (+y), where the engine has a free body to push
  (mujoco, or the tipping point-mass foot); reliable depth 10.
Publishes at ``publish_rate_hz`` (reliable depth 1): ``joint_states`` (the robot joints,
stamped now), ``zmp/measured`` (geometry_msgs/PointStamped: x, y in ``frame_id``),
``foot/wrench`` (geometry_msgs/WrenchStamped in ``wrench_frame_id``); on change (reliable,
transient local, each also logged): ``zmp/at_support_edge`` and ``foot/fallen``
(std_msgs/Bool); ``~/diagnostics`` (status "plant_simulator: foot" at
:data:`FOOT_DIAGNOSTICS_RATE_HZ`); where the foot moves, ``foot/pose``
(geometry_msgs/PoseStamped at :data:`FOOT_POSE_RATE_HZ`, frame ``frame_id``).
Services: ``~/push`` (std_srvs/Trigger: ``push.impulse``), ``~/push_lateral``
(``lateral.push.impulse``).

Each timer callback advances the physics by the elapsed wall time in fixed steps. A fallen
robot is no longer simulated: its samples stop, ``foot/fallen`` turns true and the diagnostics
say why, until the node is restarted. A numerical blow-up of the engine ends the node with
one ``[FATAL]`` line and exit status 1; nothing non-finite is published. The high-rate
messages go out as CDR templates re-filled in place (nodes/wire.py).
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray
from std_srvs.srv import Trigger

from zmp_balance.config import PLANT, plant_config
from zmp_balance.control.command_output import TOPICS
from zmp_balance.control.supervisor import Throttle
from zmp_balance.errors import ParameterError
from zmp_balance.nodes.common import (
    EVENT_QOS,
    LATCHED_QOS,
    RELIABLE_QOS,
    SENSOR_PUBLISH_QOS,
    SENSOR_SUBSCRIBE_QOS,
    declare_parameters,
    plain,
    read_parameters,
    run,
)
from zmp_balance.nodes.wire import CdrTemplate
from zmp_balance.nodes.wire import field_setter as _slot
from zmp_balance.plants.base import FOOT_POSE, HIP_PUSH, PlantDivergedError
from zmp_balance.plants.monitor import WARN, PlantMonitor
from zmp_balance.plants.plant import make_plant

__all__ = ["FOOT_DIAGNOSTICS_RATE_HZ", "FOOT_POSE_RATE_HZ", "PlantSimulatorNode", "main"]

FOOT_DIAGNOSTICS_RATE_HZ = 5.0
"""Rate of the foot diagnostics [Hz]."""
FOOT_POSE_RATE_HZ = 50.0
"""Rate of foot/pose [Hz]: enough for a video or a display."""
_LEVELS = {0: DiagnosticStatus.OK, 1: DiagnosticStatus.WARN, 2: DiagnosticStatus.ERROR}
_PUSH_TOPICS = ("push", "push/lateral")
_HIP_TOPICS = ("push/hip", "push/hip_lateral")


def _elapsed_clock():
    start = time.perf_counter()
    return lambda: time.perf_counter() - start


class PlantSimulatorNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__(PLANT, **kwargs)

    def setup(self) -> None:
        values = read_parameters(self, PLANT)
        config = plant_config(values)
        declare_parameters(self, PLANT, values)
        self._values = values
        self._config = config
        # The plant's clock: seconds since start (monotonic), so its messages say "t = 2.5 s".
        self._now = _elapsed_clock()
        self._throttle = Throttle(2.0)
        self._plant = plant = make_plant(config, self._now(), self._mujoco_warning)
        self._topic = TOPICS[config.drive.interface]
        self._monitor = PlantMonitor(plant, self._topic)
        if self.get_parameter("use_sim_time").value:
            def stamp() -> tuple[int, int]:
                t = self.get_clock().now().seconds_nanoseconds()
                return t[0], t[1]
        else:  # ROS time is the system clock: read it without building rclpy Time objects
            def stamp() -> tuple[int, int]:
                return divmod(time.time_ns(), 1_000_000_000)
        self._stamp = stamp

        js = JointState(name=list(plant.joint_names))
        joints = len(js.name)
        js.position, js.velocity = [0.0] * joints, [0.0] * joints
        self._js = CdrTemplate(js, [_slot(field, i) for field in ("position", "velocity")
                                    for i in range(joints)])
        zmp = PointStamped()
        zmp.header.frame_id = config.frame_id
        self._zmp = CdrTemplate(zmp, [_slot("point", "x"), _slot("point", "y")])
        wrench = WrenchStamped()
        wrench.header.frame_id = config.wrench_frame_id
        self._wrench = CdrTemplate(wrench, [_slot("wrench", part, axis) for part in
                                            ("force", "torque") for axis in "xyz"])
        self._js_pub = self.create_publisher(JointState, "joint_states", SENSOR_PUBLISH_QOS)
        self._zmp_pub = self.create_publisher(PointStamped, "zmp/measured", SENSOR_PUBLISH_QOS)
        self._wrench_pub = self.create_publisher(WrenchStamped, "foot/wrench",
                                                 SENSOR_PUBLISH_QOS)
        self._pose: CdrTemplate | None = None
        if FOOT_POSE in plant.capabilities:
            pose = PoseStamped()
            pose.header.frame_id = config.frame_id
            self._pose = CdrTemplate(pose, [_slot("pose", part, axis) for part, axis in (
                ("position", "x"), ("position", "y"), ("position", "z"), ("orientation", "w"),
                ("orientation", "x"), ("orientation", "y"), ("orientation", "z"))])
            self._pose_pub = self.create_publisher(PoseStamped, "foot/pose", SENSOR_PUBLISH_QOS)
            self._pose_next = -math.inf  # the plant's time of the next foot/pose
        self._edge_pub = self.create_publisher(Bool, "zmp/at_support_edge", LATCHED_QOS)
        self._fallen_pub = self.create_publisher(Bool, "foot/fallen", LATCHED_QOS)
        self._fallen_pub.publish(Bool(data=False))
        self._diag_pub = self.create_publisher(DiagnosticArray, "~/diagnostics", RELIABLE_QOS)
        self._command_sub = self.create_subscription(
            Float64MultiArray, self._topic, self._on_command, SENSOR_SUBSCRIBE_QOS)
        # The tick takes the newest command itself (_take_command), so the executor wakes once
        # per tick instead of once per tick and once per command: the physics holds the latest
        # command until the next tick anyway. Hidden from the executor's wait set (rclpy keeps
        # a node's subscriptions in Node._subscriptions); without that list, the callback runs.
        try:
            self._subscriptions.remove(self._command_sub)
            self._poll_commands = True
        except (AttributeError, ValueError):
            self._poll_commands = False
        for k, plane in enumerate(config.planes):
            self.create_subscription(Float64MultiArray, _PUSH_TOPICS[k],
                                     lambda msg, k=k: self._on_push(k, msg), EVENT_QOS)
            self.create_subscription(Float64, _HIP_TOPICS[plane.axis],
                                     lambda msg, a=plane.axis: self._on_push_hip(a, msg),
                                     EVENT_QOS)
            self.create_service(Trigger, "~/" + _PUSH_TOPICS[k].replace("/", "_"),
                                lambda request, response, k=k:
                                self._on_push_service(k, response))
        self.create_timer(1.0 / config.publish_rate_hz, self._tick)
        self.create_timer(1.0 / FOOT_DIAGNOSTICS_RATE_HZ, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._validate_parameters)
        drive = config.drive
        servo = "" if drive.interface == "acceleration" else (
            f" ({drive.interface} servos at {list(drive.bandwidth_hz)} Hz, damping "
            f"{drive.damping_ratio:g}, {drive.interpolation} interpolation)")
        self.get_logger().info(
            f"simulating {js.name} on engine '{config.engine}' at {config.physics_rate_hz:g} Hz "
            f"({self._zmp_source()}), publishing at {config.publish_rate_hz:g} Hz; joints held "
            f"at rest until {self._topic} arrives{servo}")

    def _zmp_source(self) -> str:
        if self._config.engine == "mujoco":
            return "ZMP = centre of pressure of the sole's contact forces"
        if self._config.tipping:
            return f"{self._config.zmp_model} ZMP, the foot tips about its edges"
        return f"{self._config.zmp_model} ZMP"

    def _mujoco_warning(self, text: str) -> None:
        self._warn("mujoco", f"MuJoCo: {text.strip()}")

    def _warn(self, key: str, message: str) -> None:
        if self._throttle.due(key, self._now()):
            self.get_logger().warning(message)

    # -- inputs ------------------------------------------------------------------------------

    def _on_command(self, msg: Float64MultiArray) -> None:
        data = msg.data
        names = self._plant.joint_names
        if len(data) != len(names):
            self._warn("command_length", f"ignored {self._topic} with {len(data)} values "
                                         f"(expected {len(names)}: {list(names)})")
            self._plant.drive.commands_rejected += 1
            return
        if not self._plant.command(data, self._now()):
            self._warn("command_nan", f"ignored non-finite {self._topic} {list(data)}")

    def _take_command(self) -> None:
        sub = self._command_sub
        with sub.handle:
            taken = sub.handle.take_message(Float64MultiArray, False)
        if taken is not None:
            self._on_command(taken[0])

    def _push(self, plane: int, values: list[float], topic: str) -> str:
        """Apply a joint push; the line to log (why not, if it was not)."""
        if self._monitor.fallen:
            return f"ignored {topic} {values}: the robot has fallen"
        if len(values) != 2 or not self._plant.push_joints(plane, (values[0], values[1])):
            return f"ignored {topic} {values}: expected 2 finite velocity impulses [rad/s]"
        return ""

    def _on_push(self, plane: int, msg: Float64MultiArray) -> None:
        topic = _PUSH_TOPICS[plane]
        why = self._push(plane, list(msg.data), topic)
        if why:
            self._warn(topic, why)
        else:
            self.get_logger().info(f"{topic}: joint velocities changed by {list(msg.data)} "
                                   f"rad/s")

    def _on_push_service(self, plane: int, response: Trigger.Response) -> Trigger.Response:
        name = ("" if plane == 0 else "lateral.") + "push.impulse"
        values = [float(x) for x in self.get_parameter(name).value]
        why = self._push(plane, values, name)
        response.success = not why
        response.message = why or f"applied velocity impulse {values} rad/s"
        self.get_logger().info(f"~/{_PUSH_TOPICS[plane].replace('/', '_')}: {response.message}")
        return response

    def _on_push_hip(self, axis: int, msg: Float64) -> None:
        impulse, topic = msg.data, _HIP_TOPICS[axis]
        if self._monitor.fallen or not self._plant.push_hip(axis, impulse):
            why = ("the robot has fallen" if self._monitor.fallen else
                   f"engine '{self._config.engine}' has no hip to push (use engine mujoco "
                   f"or point_mass.tipping)" if HIP_PUSH not in self._plant.capabilities
                   else "not a finite impulse [N*s]")
            self._warn(topic, f"ignored {topic} {impulse!r}: {why}")
            return
        direction = "+x" if axis == 0 else "+y"
        self.get_logger().info(f"{topic}: {impulse:g} N*s on the hip ({direction})")

    def _validate_parameters(self, parameters: list) -> SetParametersResult:
        # The writable ones (push.impulse) obey the same rules as at start.
        merged = {**self._values, **{p.name: plain(p.value) for p in parameters}}
        try:
            plant_config(merged)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._values = merged
        return SetParametersResult(successful=True)

    # -- the loop ----------------------------------------------------------------------------

    def destroy_node(self) -> None:
        if getattr(self, "_poll_commands", False):  # back in the list the node destroys
            self._subscriptions.append(self._command_sub)
            self._poll_commands = False
        super().destroy_node()

    def _tick(self) -> None:
        monitor = self._monitor
        if monitor.fallen:
            return
        if self._poll_commands:
            self._take_command()
        plant = self._plant
        try:
            plant.advance_to(self._now())
            sample = plant.sample()
        except PlantDivergedError as error:
            self._diverged(str(error))
            return
        positions, velocities = plant.joint_states(sample)
        values = positions + velocities
        force, torque = sample.force, sample.torque
        # One sum is finite only if every term is: the cheap check before anything goes out.
        if not math.isfinite(sum(values) + sum(sample.zmp) + sum(force) + sum(torque)):
            self._diverged(f"{self._config.engine} physics gave a non-finite sample {sample}")
            return
        edge_before = monitor.edge
        for level, line in monitor.update(sample):
            # One call site per severity: rclpy refuses a site whose severity changes.
            if level >= WARN:
                self.get_logger().warning(line)
            else:
                self.get_logger().info(line)
        if monitor.fallen:
            self._fallen_pub.publish(Bool(data=True))  # after the log: the log is never late
            self._publish_diagnostics()
            return
        sec, nanosec = self._stamp()
        # ZMP first: a controller driven by joint_states (loop_mode on_state) then computes
        # with the ZMP of the same instant, not the previous sample's.
        self._zmp_pub.publish(self._zmp.pack(sec, nanosec, sample.zmp))
        self._js_pub.publish(self._js.pack(sec, nanosec, values))
        self._wrench_pub.publish(self._wrench.pack(sec, nanosec, force + torque))
        if self._pose is not None and plant.time >= self._pose_next:
            # By the plant's time, not by ticks: late ticks (a busy CPU) keep the rate.
            self._pose_next = max(self._pose_next + 1.0 / FOOT_POSE_RATE_HZ, plant.time)
            pose = plant.foot_pose()
            if pose is not None and math.isfinite(sum(pose)):
                self._pose_pub.publish(self._pose.pack(sec, nanosec, pose))
        if monitor.edge != edge_before:
            self._edge_pub.publish(Bool(data=bool(monitor.edge)))  # after the log line

    def _diverged(self, reason: str) -> None:
        """One [FATAL] line, nothing more published, then the clean stop of a SIGTERM
        (:func:`zmp_balance.nodes.common.run`'s handler); :func:`main` returns 1. Raising
        from the callback instead would print the executor's traceback (EventsExecutor)."""
        self._monitor.fell_at = self._plant.time  # nothing more is published
        _DIVERGED.set()
        first = reason.strip().splitlines()[0] if reason.strip() else "no detail"
        self.get_logger().fatal(f"physics diverged, stopping: {first}")
        os.kill(os.getpid(), signal.SIGTERM)

    def _publish_diagnostics(self) -> None:
        level, message, values = self._monitor.diagnostics()
        status = DiagnosticStatus(
            level=_LEVELS[level], name=f"{self.get_name()}: foot", message=message,
            hardware_id=self._config.engine,
            values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array)


_DIVERGED = threading.Event()
"""Set when the physics diverged: :func:`main` then exits with status 1."""


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def main(args: list[str] | None = None) -> int:
    """Console script ``plant_simulator``: exit status 0 on SIGINT, 2 for bad parameters, 1
    when the physics diverged (after its one [FATAL] line; :func:`run` has cleaned up)."""
    status = run(PlantSimulatorNode, PLANT, args)
    return 1 if _DIVERGED.is_set() and status == 0 else status



if __name__ == "__main__":
    raise SystemExit(main())
