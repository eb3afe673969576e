"""The plant simulator node: the robot in real time over ROS 2 topics, on one of two engines.

``engine: point_mass`` (the default) is :class:`zmp_balance.plants.point_mass.PlantSimulator`,
the two point masses of eq. (7) with the foot bolted down; ``engine: mujoco`` is
:class:`zmp_balance.plants.mujoco.MujocoPlant`, rigid bodies with the foot free on the floor
(imported only when chosen, so the point-mass engine needs no MuJoCo). Topics, services and
the parameter file are the same for both (docs/plant_simulator.md). With ``command_interface``
velocity or position the point-mass engine's joints are servos
(:class:`zmp_balance.plants.servo.ServoJointPlant`, ``servo.*``: bandwidth, damping,
interpolation; the drive's acceleration clipped to ``acceleration_limits``) taking
``joint_velocity_command`` [θ̇1, θ̇2] rad/s or ``joint_position_command`` [θ1, θ2] rad instead
of ``joint_acceleration_command`` (docs/command_interfaces.md); with engine mujoco the hinges
have position or velocity drives (:class:`zmp_balance.plants.mujoco_servo.MujocoServoPlant`,
gains ``mujoco.servo_kp``/``servo_kd`` or derived from ``servo.*``).

Subscribes:
  ``joint_acceleration_command`` (std_msgs/Float64MultiArray, data = [θ̈1, θ̈2] in
  ``joint_names`` order, rad/s²; clipped to ``acceleration_limits``; best-effort depth 1, so
  it matches reliable and best-effort publishers); ``push`` (std_msgs/Float64MultiArray,
  data = [Δθ̇1, Δθ̇2] rad/s, a velocity impulse; reliable depth 10); ``push/hip``
  (std_msgs/Float64, data = horizontal impulse [N·s] on the hip (the waist, m1), +x forward;
  engine mujoco, or point_mass with ``point_mass.tipping`` (the joint-rate jump of the impulse,
  zmp_balance.plants.tipping); the bolted point masses ignore it; reliable depth 10).
Publishes at ``publish_rate_hz`` (reliable depth 1):
  ``joint_states`` (sensor_msgs/JointState: name = joint_names, position, velocity; stamp now),
  ``zmp/measured`` (geometry_msgs/PointStamped: x = sagittal ZMP in m, frame ``frame_id``),
  ``foot/wrench`` (geometry_msgs/WrenchStamped: the foot force/torque sensor, frame
  ``wrench_frame_id`` at the ankle on the sole plane, x forward along the sole, z up: the
  wrench the foot passes to the robot; ``zmp_from_wrench(force, torque, height=0)`` is the
  ZMP relative to the ankle);
  on change (reliable transient-local, each also logged): ``zmp/at_support_edge``
  (std_msgs/Bool: true while the true ZMP is on or past an end of ``support_interval``) and
  ``foot/fallen`` (std_msgs/Bool: true once the robot has fallen);
  ``~/diagnostics`` (diagnostic_msgs/DiagnosticArray at :data:`FOOT_DIAGNOSTICS_RATE_HZ`,
  status "plant_simulator: foot": tilt, slip, contact, fallen, their worst values since the
  start and counters; reliable depth 10); with engine mujoco or ``point_mass.tipping``,
  ``foot/pose``
  (geometry_msgs/PoseStamped at :data:`FOOT_POSE_RATE_HZ`, frame ``frame_id``: the sole frame,
  i.e. the pose of ``wrench_frame_id``, as the foot tips and slips; reliable depth 1).
Service:
  ``~/push`` (std_srvs/Trigger) applies ``push.impulse``.

``planes: [sagittal, lateral]`` (docs/planes.md) adds the roll joints ``lateral.joint_names``:
on engine point_mass a second, independent two-mass plant
(:class:`~zmp_balance.plants.planes.PlanesPlant`), on engine mujoco a 2-DOF ankle and waist
of one 3-D robot (:class:`~zmp_balance.plants.mujoco_planes.MujocoPlanesPlant`).
``joint_acceleration_command`` then has 4 values [θ̈ joint_names, θ̈ lateral.joint_names],
``joint_states`` the 4 joints in that order, ``zmp/measured`` x and y, ``foot/wrench`` the
wrench whose centre of pressure is (x, y); ``push/lateral`` (std_msgs/Float64MultiArray,
[Δθ̇1, Δθ̇2] of the roll joints, rad/s) and the service ``~/push_lateral``
(``lateral.push.impulse``) push the lateral plane; on engine mujoco ``push/hip`` stays the +x
hip impulse and ``push/hip_lateral`` (std_msgs/Float64, N·s) is the +y one.

``point_mass.tipping: true`` makes the point-mass engine's foot rotate about its toe or heel
when the ZMP reaches it (:class:`~zmp_balance.plants.tipping.TippingPlant`): ``zmp/measured``
is then the edge while it rotates, and past 0.2 rad of tilt the robot has fallen (as above).

Each timer callback advances the physics by the elapsed wall time in fixed steps of
1/physics_rate_hz, catching up at most 0.1 s when it was late. A fallen robot is no longer
simulated: ``joint_states``, ``zmp/measured`` and ``foot/wrench`` stop (the controller's
``state_timeout`` puts it in safe mode), ``foot/fallen`` turns true and the diagnostics say
why, until the node is restarted. A numerical blow-up of the engine
(:class:`~zmp_balance.plants.base.PlantDivergedError`, or any non-finite value in a sample)
ends the node with one ``[FATAL]`` line and exit status 1 (the clean shutdown of a SIGTERM);
nothing non-finite is published.

The three high-rate messages are serialized once by rclpy at start and then published as CDR
bytes with only the stamp and the numbers rewritten in place (:class:`CdrTemplate`), and
stamped from ``time.time_ns()`` (ROS time is the system clock unless ``use_sim_time``):
together a third of the callback's cost (docs/plant_simulator.md, benchmarks/plant_cpu.py).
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
from zmp_balance.plants.base import PlantDivergedError, PlantEngine, PlantSample
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.planes import PlanesPlant
from zmp_balance.plants.point_mass import PlantSimulator
from zmp_balance.plants.tipping import TippingPlant

__all__ = ["FOOT_DIAGNOSTICS_RATE_HZ", "PlantSimulatorNode", "make_engine", "main"]

FOOT_DIAGNOSTICS_RATE_HZ = 5.0
"""Rate of the foot diagnostics [Hz]."""
FOOT_POSE_RATE_HZ = 50.0
"""Rate of foot/pose [Hz] (engine mujoco): enough for a video or a display."""
TILT_WARN = math.radians(1.0)
SLIP_WARN = 0.005
"""Foot diagnostics turn WARN above this tilt [rad] or slip [m], or out of contact; ERROR once
fallen."""


def make_engine(config: PlantConfig, start_time: float, warn: Any = None) -> PlantEngine:
    """The engine of ``config.engine``; MuJoCo is imported only here, when it is chosen.

    ``warn``: where MuJoCo's own warnings go (one string each) instead of MUJOCO_LOG.TXT in
    the working directory. ParameterError (one line, exit status 2) when MuJoCo is missing or
    its model is invalid.
    """
    if config.engine == "point_mass":
        if config.lateral is not None:
            return PlanesPlant(config, start_time)  # type: ignore[return-value]
        if config.tipping:
            if config.command_interface != "acceleration":
                raise ParameterError("point_mass.tipping", True,
                                     "needs command_interface acceleration (the tipping foot's "
                                     "joints take accelerations, not servo setpoints)")
            return TippingPlant(config, start_time)
        if config.command_interface != "acceleration":
            from zmp_balance.plants.servo import ServoJointPlant

            return ServoJointPlant(config, config.servo, start_time)
        return PlantSimulator(config, start_time)
    try:
        import mujoco

        from zmp_balance.plants.mujoco import MujocoPlant
    except ImportError as error:
        raise ParameterError("engine", config.engine,
                             f"needs the mujoco Python package ({error}); pip install mujoco"
                             ) from None
    if warn is not None:
        mujoco.set_mju_user_warning(warn)
    try:
        if config.lateral is not None:
            from zmp_balance.plants.mujoco_planes import MujocoPlanesPlant

            return MujocoPlanesPlant(config, start_time)  # type: ignore[return-value]
        if config.command_interface != "acceleration":
            from zmp_balance.plants.mujoco_servo import MujocoServoPlant

            return MujocoServoPlant(config, config.servo, start_time)
        return MujocoPlant(config, start_time)
    except (ParameterError, PlantDivergedError):
        raise
    except (ValueError, OSError) as error:  # MuJoCo's own model errors
        first = str(error).strip().splitlines()[0] if str(error).strip() else repr(error)
        raise ParameterError("mujoco.model_file", config.mujoco.model_file or "(generated)",
                             f"MuJoCo cannot load it: {first}") from None


def _js_slot(field: str, index: int):
    def set_slot(msg: JointState, value: float) -> None:
        getattr(msg, field)[index] = value
    return set_slot


def _wrench_slot(part: str, axis: str):
    def set_slot(msg: WrenchStamped, value: float) -> None:
        setattr(getattr(msg.wrench, part), axis, value)
    return set_slot


def _elapsed_clock():
    start = time.perf_counter()

    def now() -> float:
        return time.perf_counter() - start
    return now


def _pose_slot(part: str, axis: str):
    def set_slot(msg: PoseStamped, value: float) -> None:
        setattr(getattr(msg.pose, part), axis, value)
    return set_slot


def _set_zmp(msg: PointStamped, value: float) -> None:
    msg.point.x = value


def _set_zmp_y(msg: PointStamped, value: float) -> None:
    msg.point.y = value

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
        self._plant = make_engine(config, self._now(), self._mujoco_warning)
        if self.get_parameter("use_sim_time").value:
            def stamp() -> tuple[int, int]:
                t = self.get_clock().now().seconds_nanoseconds()
                return t[0], t[1]
        else:  # ROS time is the system clock: read it without building rclpy Time objects
            def stamp() -> tuple[int, int]:
                return divmod(time.time_ns(), 1_000_000_000)
        self._stamp = stamp

        # Both planes (PlanesPlant, MujocoPlanesPlant): command_planes, lateral_sample, zmp_y.
        self._planes = self._plant if config.lateral is not None else None
        js = JointState()
        js.name = list(config.joint_names)
        if config.lateral is not None:
            js.name += list(config.lateral.joint_names)
        joints = len(js.name)
        js.position = [0.0] * joints
        js.velocity = [0.0] * joints
        self._js = CdrTemplate(js, [_js_slot(field, i) for field in ("position", "velocity")
                                    for i in range(joints)])
        zmp = PointStamped()
        zmp.header.frame_id = config.frame_id
        self._zmp = CdrTemplate(zmp, [_set_zmp] if self._planes is None
                                else [_set_zmp, _set_zmp_y])
        wrench = WrenchStamped()
        wrench.header.frame_id = config.wrench_frame_id
        self._wrench = CdrTemplate(wrench, [_wrench_slot(part, axis) for part in
                                            ("force", "torque") for axis in "xyz"])
        self._foot_pose = None
        if hasattr(self._plant, "foot_pose"):  # an engine whose foot moves (mujoco)
            pose = PoseStamped()
            pose.header.frame_id = config.frame_id
            self._foot_pose = CdrTemplate(pose, [_pose_slot(part, axis) for part, axis in (
                ("position", "x"), ("position", "y"), ("position", "z"),
                ("orientation", "w"), ("orientation", "x"), ("orientation", "y"),
                ("orientation", "z"))])
            self._pose_next = -math.inf  # the plant's time of the next foot/pose
        self._edge = Bool()
        self._edge_state: bool | None = None
        self._commanded: bool | None = None
        self._fallen = False
        self._in_contact: bool | None = None
        self._foot = None
        self._max_tilt = self._max_slip = 0.0
        self._contact_losses = 0
        self._fell_at: float | None = None

        self._js_pub = self.create_publisher(JointState, "joint_states", SENSOR_PUBLISH_QOS)
        self._zmp_pub = self.create_publisher(PointStamped, "zmp/measured", SENSOR_PUBLISH_QOS)
        self._wrench_pub = self.create_publisher(WrenchStamped, "foot/wrench",
                                                 SENSOR_PUBLISH_QOS)
        if self._foot_pose is not None:
            self._pose_pub = self.create_publisher(PoseStamped, "foot/pose", SENSOR_PUBLISH_QOS)
        self._edge_pub = self.create_publisher(Bool, "zmp/at_support_edge", LATCHED_QOS)
        self._fallen_pub = self.create_publisher(Bool, "foot/fallen", LATCHED_QOS)
        self._fallen_pub.publish(Bool(data=False))
        self._diag_pub = self.create_publisher(DiagnosticArray, "~/diagnostics", RELIABLE_QOS)
        self._topic = TOPICS[config.command_interface]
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
        self.create_subscription(Float64MultiArray, "push", self._on_push, EVENT_QOS)
        self.create_subscription(Float64, "push/hip", self._on_push_hip, EVENT_QOS)
        self.create_service(Trigger, "~/push", self._on_push_service)
        if self._planes is not None:
            self.create_subscription(Float64MultiArray, "push/lateral", self._on_push_lateral,
                                     EVENT_QOS)
            self.create_service(Trigger, "~/push_lateral", self._on_push_lateral_service)
            if hasattr(self._plant, "push_hip_lateral"):
                self.create_subscription(Float64, "push/hip_lateral", self._on_push_hip_lateral,
                                         EVENT_QOS)
        self.create_timer(1.0 / config.publish_rate_hz, self._tick)
        self.create_timer(1.0 / FOOT_DIAGNOSTICS_RATE_HZ, self._publish_diagnostics)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.get_logger().info(
            f"simulating {js.name} on engine '{config.engine}' at "
            f"{config.physics_rate_hz:g} Hz ({self._zmp_source()}), publishing at "
            f"{config.publish_rate_hz:g} Hz; joints held at rest until "
            f"{self._topic} arrives{self._servo_text()}")

    def _servo_text(self) -> str:
        servo = self._config.servo
        if self._config.command_interface == "acceleration":
            return ""
        return (f" ({servo.interface} servos at {list(servo.bandwidth_hz)} Hz, damping "
                f"{servo.damping_ratio:g}, {servo.interpolation} interpolation)")

    def _mujoco_warning(self, text: str) -> None:
        self._warn("mujoco", f"MuJoCo: {text.strip()}")

    def _zmp_source(self) -> str:
        if self._config.engine == "mujoco":
            return "ZMP = centre of pressure of the sole's contact forces"
        if self._config.tipping:
            return f"{self._config.zmp_model} ZMP, the foot tips about its toe or heel"
        return f"{self._config.zmp_model} ZMP"

    def _on_command(self, msg: Float64MultiArray) -> None:
        data = msg.data
        planes = self._planes
        expected = 2 if planes is None else 4
        if len(data) != expected:
            names = list(self._config.joint_names)
            if self._config.lateral is not None:
                names += list(self._config.lateral.joint_names)
            self._warn("command_length", f"ignored {self._topic} with {len(data)} "
                                         f"values (expected {expected}: {names})")
            self._plant.commands_rejected += 1
            return
        if planes is not None:
            ok = planes.command_planes((data[0], data[1], data[2], data[3]), self._now())
        else:
            ok = self._plant.command(data[0], data[1], self._now())
        if not ok:
            self._warn("command_nan", f"ignored non-finite {self._topic} {list(data)}")

    def _on_push(self, msg: Float64MultiArray) -> None:
        data = msg.data
        if self._fallen:
            self._warn("push_fallen", f"ignored push {list(data)}: the robot has fallen")
            return
        if len(data) != 2 or not self._plant.push(data[0], data[1]):
            self._warn("push", f"ignored push {list(data)}: expected 2 finite velocity "
                               f"impulses [rad/s]")
            return
        self.get_logger().info(f"push: joint velocities changed by {list(data)} rad/s")

    def _on_push_lateral(self, msg: Float64MultiArray) -> None:
        data = msg.data
        assert self._planes is not None
        if len(data) != 2 or not self._planes.push_lateral(data[0], data[1]):
            self._warn("push_lateral", f"ignored push/lateral {list(data)}: expected 2 finite "
                                       f"velocity impulses [rad/s]")
            return
        self.get_logger().info(f"push/lateral: roll joint velocities changed by {list(data)} "
                               f"rad/s")

    def _on_push_lateral_service(self, request: Trigger.Request, response: Trigger.Response
                                 ) -> Trigger.Response:
        assert self._planes is not None
        values = [float(x) for x in self.get_parameter("lateral.push.impulse").value]
        ok = len(values) == 2 and self._planes.push_lateral(values[0], values[1])
        response.success = bool(ok)
        response.message = (f"applied lateral velocity impulse {values} rad/s" if ok
                            else f"lateral.push.impulse {values} is not 2 finite numbers")
        self.get_logger().info(f"~/push_lateral: {response.message}")
        return response

    def _on_push_hip(self, msg: Float64) -> None:
        impulse = msg.data
        push_hip = getattr(self._plant, "push_hip", None)
        if self._fallen or push_hip is None or not push_hip(impulse):
            why = ("the robot has fallen" if self._fallen else
                   f"engine '{self._config.engine}' has no hip to push (use engine mujoco "
                   f"or point_mass.tipping)"
                   if push_hip is None else "not a finite impulse [N*s]")
            self._warn("push_hip", f"ignored push/hip {impulse!r}: {why}")
            return
        self.get_logger().info(f"push/hip: {impulse:g} N*s on the hip")

    def _on_push_hip_lateral(self, msg: Float64) -> None:
        impulse = msg.data
        if self._fallen or not self._plant.push_hip_lateral(impulse):
            why = "the robot has fallen" if self._fallen else "not a finite impulse [N*s]"
            self._warn("push_hip_lateral", f"ignored push/hip_lateral {impulse!r}: {why}")
            return
        self.get_logger().info(f"push/hip_lateral: {impulse:g} N*s on the hip (+y)")

    def _on_push_service(self, request: Trigger.Request, response: Trigger.Response
                         ) -> Trigger.Response:
        impulse = self.get_parameter("push.impulse").value
        values = [float(x) for x in impulse]
        ok = not self._fallen and len(values) == 2 and all(math.isfinite(x) for x in values) \
            and self._plant.push(values[0], values[1])
        response.success = bool(ok)
        response.message = (f"applied velocity impulse {values} rad/s" if ok
                            else "the robot has fallen: restart the simulator" if self._fallen
                            else f"push.impulse {values} is not 2 finite numbers")
        self.get_logger().info(f"~/push: {response.message}")
        return response

    def _validate_parameters(self, parameters: list) -> SetParametersResult:
        # The writable ones (push.impulse) obey the same rules as at start.
        merged = {**self._values, **{p.name: plain(p.value) for p in parameters}}
        try:
            plant_config(merged)
        except ParameterError as error:
            return SetParametersResult(successful=False, reason=str(error))
        self._values = merged
        return SetParametersResult(successful=True)

    def _warn(self, key: str, message: str) -> None:
        if self._throttle.due(key, self._now()):
            self.get_logger().warning(message)

    def _take_command(self) -> None:
        sub = self._command_sub
        with sub.handle:
            taken = sub.handle.take_message(Float64MultiArray, False)
        if taken is not None:
            self._on_command(taken[0])

    def destroy_node(self) -> None:
        if getattr(self, "_poll_commands", False):  # back in the list the node destroys
            self._subscriptions.append(self._command_sub)
            self._poll_commands = False
        super().destroy_node()

    def _tick(self) -> None:
        if self._fallen:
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
        force, torque = sample.force, sample.torque
        planes = self._planes
        if planes is None:
            values: tuple[float, ...] = (sample.theta1, sample.theta2, sample.dtheta1,
                                         sample.dtheta2)
            zmp: tuple[float, ...] = (sample.zmp,)
        else:
            lat = planes.lateral_sample
            assert lat is not None
            values = (sample.theta1, sample.theta2, lat.theta1, lat.theta2,
                      sample.dtheta1, sample.dtheta2, lat.dtheta1, lat.dtheta2)
            zmp = (sample.zmp, planes.zmp_y)
        # One sum is finite only if every term is: the cheap check before anything goes out.
        if not math.isfinite(sum(values) + sum(zmp) + sum(force) + sum(torque)):
            self._diverged(f"{self._config.engine} physics gave a non-finite sample {sample}")
            return
        foot = sample.foot
        if foot.fallen:
            self._fall(sample)
            return
        sec, nanosec = self._stamp()
        # ZMP first: a controller driven by joint_states (loop_mode on_state) then computes
        # with the ZMP of the same instant, not the previous sample's.
        self._zmp_pub.publish(self._zmp.pack(sec, nanosec, zmp))
        self._js_pub.publish(self._js.pack(sec, nanosec, values))
        self._wrench_pub.publish(self._wrench.pack(sec, nanosec, force + torque))
        if self._foot_pose is not None and plant.time >= self._pose_next:
            # By the plant's time, not by ticks: late ticks (a busy CPU) keep the rate.
            self._pose_next = max(self._pose_next + 1.0 / FOOT_POSE_RATE_HZ, plant.time)
            self._publish_foot_pose(sec, nanosec)
        self._foot = foot
        if abs(foot.tilt) > self._max_tilt:  # signed on the tipping engine (toe +, heel −)
            self._max_tilt = abs(foot.tilt)
        if foot.slip > self._max_slip:
            self._max_slip = foot.slip
        if foot.in_contact != self._in_contact:
            self._contact_changed(foot.in_contact)
        if sample.at_support_edge != self._edge_state:
            self._edge_changed(sample)
        if sample.commanded != self._commanded:
            previous, self._commanded = self._commanded, sample.commanded
            if sample.commanded:
                self.get_logger().info(f"{self._topic} arriving: following it")
            elif previous is not None:
                self.get_logger().warning(
                    f"no {self._topic} for {self._config.command_timeout:g} s: "
                    f"{self._timeout_action()}")

    def _timeout_action(self) -> str:
        return {"acceleration": "bringing the joints to rest",
                "velocity": "the drives bring their velocity setpoints to 0",
                "position": "the drives hold their last position setpoints"
                }[self._config.command_interface]

    def _publish_foot_pose(self, sec: int, nanosec: int) -> None:
        values = self._plant.foot_pose()
        if math.isfinite(sum(values)):
            self._pose_pub.publish(self._foot_pose.pack(sec, nanosec, values))

    def _edge_changed(self, sample: PlantSample) -> None:
        previous, self._edge_state = self._edge_state, sample.at_support_edge
        low, high = self._config.support_interval
        if sample.at_support_edge and self._planes is not None and low < sample.zmp_true < high:
            low, high = self._config.lateral.support_interval  # type: ignore[union-attr]
            self.get_logger().warning(
                f"ZMP at an edge of the lateral support interval [{-high:g}, {-low:g}] m: "
                f"y = {self._planes.zmp_y_true:.4f} m (a real foot would tip)")
        elif sample.at_support_edge:
            side = "toe" if sample.zmp_true >= high else "heel"
            tips = ("the foot may tip" if self._config.engine == "mujoco"
                    or self._config.tipping else "a real foot would tip")
            self.get_logger().warning(
                f"ZMP at the {side} edge of the support interval [{low:g}, {high:g}] m: "
                f"x = {sample.zmp_true:.4f} m ({tips})")
        elif previous is not None:
            self.get_logger().info("ZMP back inside the support interval")
        self._edge.data = sample.at_support_edge  # after the log: the log is never late
        self._edge_pub.publish(self._edge)

    def _contact_changed(self, in_contact: bool) -> None:
        previous, self._in_contact = self._in_contact, in_contact
        if not in_contact:
            self._contact_losses += 1
            self.get_logger().warning("the foot lost contact with the floor")
        elif previous is not None:
            self.get_logger().info("the foot is back on the floor")

    def _fall(self, sample: PlantSample) -> None:
        self._fallen = True
        self._foot = sample.foot
        self._max_tilt = max(self._max_tilt, abs(sample.foot.tilt))
        self._max_slip = max(self._max_slip, sample.foot.slip)
        self._fell_at = self._plant.time
        reason = getattr(self._plant, "fall_reason", "") or "the foot state says fallen"
        self.get_logger().warning(
            f"the robot has fallen ({reason}; tilt {math.degrees(sample.foot.tilt):.1f} deg, "
            f"slip {1000 * sample.foot.slip:.1f} mm): no longer simulated, joint_states, "
            f"zmp/measured and foot/wrench stopped; restart plant_simulator to stand it up")
        self._fallen_pub.publish(Bool(data=True))  # after the log: the log is never late
        self._publish_diagnostics()

    def _diverged(self, reason: str) -> None:
        """One [FATAL] line, nothing more published, then the clean stop of a SIGTERM
        (:func:`zmp_balance.nodes.common.run`'s handler); :func:`main` returns 1. Raising
        from the callback instead would print the executor's traceback (EventsExecutor)."""
        self._fallen = True  # nothing more is published
        _DIVERGED.set()
        first = reason.strip().splitlines()[0] if reason.strip() else "no detail"
        self.get_logger().fatal(f"physics diverged, stopping: {first}")
        os.kill(os.getpid(), signal.SIGTERM)

    def _publish_diagnostics(self) -> None:
        foot = self._foot
        plant = self._plant
        if self._fallen:
            level, message = DiagnosticStatus.ERROR, "fallen: no longer simulated"
        elif foot is None:
            level, message = DiagnosticStatus.OK, "starting"
        elif not foot.in_contact:
            level, message = DiagnosticStatus.WARN, "foot off the floor"
        elif foot.tilt > TILT_WARN or foot.slip > SLIP_WARN:
            level, message = DiagnosticStatus.WARN, "foot tilting or slipping"
        else:
            level, message = DiagnosticStatus.OK, "foot flat on the floor"
        values = {
            "engine": self._config.engine,
            "tipping": self._config.tipping,
            "tilt_deg": math.degrees(foot.tilt) if foot else 0.0,
            "slip_m": foot.slip if foot else 0.0,
            "in_contact": bool(foot.in_contact) if foot else True,
            "fallen": self._fallen,
            "max_tilt_deg": math.degrees(self._max_tilt),
            "max_slip_m": self._max_slip,
            "contact_losses": self._contact_losses,
            "fell_at_s": "" if self._fell_at is None else f"{self._fell_at:.3f}",
            "physics_steps": plant.steps,
            "dropped_steps": plant.dropped_steps,
            "commands": plant.commands,
            "commands_clipped": plant.commands_clipped,
            "commands_rejected": plant.commands_rejected,
            "pushes": plant.pushes,
        }
        status = DiagnosticStatus(
            level=level, name=f"{self.get_name()}: foot", message=message,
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
