"""The one parameter schema of the nodes and of ``zmp_analysis``.

Every parameter a user can set lives in :data:`SCHEMA`: its ROS name (dots are YAML nesting),
default, description, the nodes that read it, its range and choices, and whether a running
node takes a change of it. The nodes declare their parameters from it (type, description,
range, read-only), the parsers of :mod:`zmp_balance.config.parse` validate values against it,
and the README's parameter table is generated from it: each default and each rule is written
here once.

Each plane (docs/planes.md) has the parameters of :data:`PLANE_PARAMETERS` of its own: the
sagittal plane's are the plain names, the lateral plane's the same names under ``lateral.``,
generated from the sagittal ones (:func:`_plane_specs`) with the lateral defaults of
:data:`_LATERAL`.

Units are SI (REP 103): kg, m, s, rad, rad/s, rad/s^2, Hz.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from zmp_balance.control.design import DEFAULT_CONTROL_RATE_HZ, LqWeights
from zmp_balance.control.model import LATERAL, SAGITTAL, RobotParameters
from zmp_balance.control.mpc import (
    DEFAULT_BLOCKS,
    DEFAULT_HORIZON,
    DEFAULT_SLACK_WEIGHT,
    DEFAULT_ZMP_MARGIN,
)
from zmp_balance.errors import ParameterError

__all__ = [
    "ANALYSIS",
    "CONTROLLER",
    "LATERAL_PREFIX",
    "PLANE_CHOICES",
    "PLANE_PARAMETERS",
    "PLANT",
    "ROS_BUILTIN_PARAMETERS",
    "SCHEMA",
    "SCHEMA_BY_NAME",
    "SETPOINT",
    "ParamSpec",
    "check_known",
    "defaults",
    "node_values",
    "specs_for",
]

CONTROLLER = "controller"
PLANT = "plant_simulator"
SETPOINT = "setpoint"
ANALYSIS = "zmp_analysis"

PLANE_CHOICES = ((SAGITTAL,), (SAGITTAL, LATERAL))
"""The values ``planes`` may take."""
LATERAL_PREFIX = "lateral."
"""Prefix of the lateral plane's parameters: ``lateral.<name>`` for each PLANE_PARAMETERS name."""

MPC_MAX_HORIZON = 5.0
"""Largest ``mpc.horizon`` [s]: the MPC's build time grows with horizon x rate (1.2 s at
500 Hz: 64 ms) and its QP rows with the horizon."""
MPC_REFERENCE_GAP = 0.002
"""Least ``reference_margin − mpc.zmp_margin`` [m]. A reference clamped onto the MPC's own ZMP
bound winds the servo's integrator up against the constraint: the linear prediction's
equilibrium there lies 0.7 mm past the true one (default robot at the toe clamp), so the MPC
holds the ZMP below the reference, z = ∫(r − p) grows and after ~4.5 s the ZMP chatters by
3 cm (docs/support_constraints.md). With the reference 2 mm (about 3x that) inside the bound
it settles."""
MPC_MAX_BLOCKS = 40
"""Most ``mpc.blocks``: the QP has two variables per block and is solved every period."""
MAX_WRENCH_SENSORS = 2
"""One foot, or both feet in double support."""


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default (fixes the ROS type), description, readers, range.

    ``max_value`` comes with ``max_reason``, why a real loop cannot honour more (shown in the
    error). ``live``: the nodes that take a change while running; every other reader
    declares it read-only.
    """

    name: str
    default: Any
    description: str
    nodes: frozenset[str]
    min_value: float | None = None
    max_value: float | None = None
    max_reason: str = ""
    choices: tuple[str, ...] = ()
    live: frozenset[str] = frozenset()
    array_kind: str = ""
    """The kind of a parameter whose default is an empty list (nothing to infer it from)."""

    @property
    def kind(self) -> str:
        """ROS type name: bool, integer, double, string, double_array, integer_array,
        string_array."""
        if self.array_kind:
            return self.array_kind
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "integer"
        if isinstance(d, float):
            return "double"
        if isinstance(d, str):
            return "string"
        if isinstance(d, list | tuple) and d and all(isinstance(x, str) for x in d):
            return "string_array"
        if isinstance(d, list | tuple) and d and all(
                isinstance(x, int) and not isinstance(x, bool) for x in d):
            return "integer_array"
        return "double_array"

    def read_only(self, node: str) -> bool:
        """Whether ``node`` declares it read-only (fixed after start)."""
        return node not in self.live


def _spec(name: str, default: Any, description: str, nodes: Iterable[str], *,
          live: Iterable[str] = (), **kw: Any) -> ParamSpec:
    return ParamSpec(name, default, description, frozenset(nodes), live=frozenset(live), **kw)


_ROBOT = (CONTROLLER, PLANT, ANALYSIS)
_CTRL = (CONTROLLER, ANALYSIS)
_ALL = (CONTROLLER, PLANT, SETPOINT, ANALYSIS)
_NODES = (CONTROLLER, PLANT, SETPOINT)
_LIVE = (CONTROLLER,)
"""The controller takes a change of these while running (re-designs, rebuilds, re-limits)."""
_ROBOT_DEFAULT = RobotParameters()
_WEIGHTS_DEFAULT = LqWeights()

_PLANE: tuple[ParamSpec, ...] = (
    _spec("robot.m1", _ROBOT_DEFAULT.m1, "Lower-body point mass m1 [kg]", _ROBOT, live=_LIVE,
          min_value=0.0),
    _spec("robot.m2", _ROBOT_DEFAULT.m2, "Upper-body point mass m2 [kg]", _ROBOT, live=_LIVE,
          min_value=0.0),
    _spec("robot.l1", _ROBOT_DEFAULT.l1, "Ankle to m1, length of the lower link l1 [m]", _ROBOT,
          live=_LIVE, min_value=0.0),
    _spec("robot.l2", _ROBOT_DEFAULT.l2,
          "m1 to m2, length of the upper link l2 [m]; 0 is the one-mass model", _ROBOT,
          live=_LIVE, min_value=0.0),
    _spec("joint_names", ["ankle_pitch", "waist_pitch"],
          "Robot joints of theta1 (ankle, lower link from vertical) and theta2 (waist, upper "
          "link relative to lower): the theta1 group, then the theta2 group "
          "(joint_groups); the command's order", (CONTROLLER, PLANT)),
    _spec("joint_groups", [1, 1],
          "How many joint_names entries make theta1 and theta2: a group moves together (both "
          "ankle pitches of a robot on two feet; control/joints.py)", (CONTROLLER, PLANT)),
    _spec("joint_signs", [1.0, 1.0],
          "Per joint_names entry, +1 or -1: theta = sign * (q - offset), the joint's direction "
          "against the model's (zmp_analysis fit prints it)", (CONTROLLER, PLANT)),
    _spec("joint_offsets", [0.0, 0.0],
          "Per joint_names entry, the joint angle q0 [rad] at which the model joint is 0 (the "
          "standing posture)", (CONTROLLER, PLANT)),
    _spec("support_interval", [-0.05, 0.2],
          "Foot support interval along x [heel, toe] in m, in frame_id", _ALL, live=_LIVE),
    _spec("weights.W", float(_WEIGHTS_DEFAULT.W), "Output weight W on the ZMP p, eq. (11)",
          _CTRL, live=_LIVE, min_value=0.0),
    _spec("weights.Q_tilde", [float(x) for x in np.diag(_WEIGHTS_DEFAULT.Q_tilde)],
          "State weight Q~ over [theta1, theta2, dtheta1, dtheta2, z, v]: 6 diagonal entries or "
          "36 row-major", _CTRL, live=_LIVE),
    _spec("weights.R_tilde", [float(x) for x in np.diag(_WEIGHTS_DEFAULT.R_tilde)],
          "Input weight R~ over [ddtheta1, ddtheta2]: 2 diagonal entries or 4 row-major", _CTRL,
          live=_LIVE),
    _spec("acceleration_limits", [10.0, 30.0],
          "Per-joint |command| limit [ddtheta1, ddtheta2] in rad/s^2", (CONTROLLER, PLANT),
          live=_LIVE, min_value=0.0),
    _spec("velocity_limits", [2.0, 4.0],
          "Per-joint |velocity setpoint| and |position setpoint rate| limit [dtheta1, dtheta2] "
          "in rad/s (interfaces velocity and position)", (CONTROLLER,), min_value=0.0),
    _spec("joint_position_limits", [-0.5, 0.5, -1.5, 1.5],
          "[theta1_min, theta1_max, theta2_min, theta2_max] [rad]: the plant stops the joints "
          "there; the controller keeps its velocity/position setpoints inside",
          (CONTROLLER, PLANT)),
    _spec("initial_state", [0.0, 0.0, 0.0, 0.0],
          "Initial [theta1, theta2, dtheta1, dtheta2] [rad, rad/s]", (PLANT,)),
    _spec("push.impulse", [0.1, 0.0],
          "Velocity impulse [d dtheta1, d dtheta2] in rad/s that the ~/push service applies "
          "(the default: a push every engine's default robot recovers)",
          (PLANT,), live=(PLANT,)),
    _spec("mpc.joint_bounds", [-0.3, 0.3, -0.7, 0.5],
          "balance_mode mpc: [theta1_min, theta1_max, theta2_min, theta2_max] [rad] the "
          "prediction keeps (where the linear ZMP of eq. 7 holds; theta2 <= 0.5 rad: past it "
          "the rebound after a forward push reaches the heel, docs/support_constraints.md)",
          (CONTROLLER,), live=_LIVE),
)
"""The parameters each plane has of its own (the sagittal plane's, unprefixed)."""

PLANE_PARAMETERS = tuple(spec.name for spec in _PLANE)

_LATERAL: dict[str, tuple[Any, str]] = {
    "robot.l1": (_ROBOT_DEFAULT.l1, "Ankle (roll axis) to m1 [m]"),
    "robot.l2": (_ROBOT_DEFAULT.l2, "m1 to m2 (from the waist roll axis) [m]"),
    "joint_names": (["ankle_roll", "waist_roll"],
                    "Robot joints of theta1 (ankle roll, lower link from vertical, about +x) and "
                    "theta2 (waist roll, upper link relative to lower), as joint_names; positive "
                    "roll moves the body towards -y"),
    "support_interval": ([-0.05, 0.05],
                         "Foot support interval along y [min y, max y] in m, in frame_id (a "
                         "left foot: [inner edge, outer edge])"),
    "push.impulse": ([0.02, 0.0], "Velocity impulse [d dtheta1, d dtheta2] in rad/s of the "
                                  "~/push_lateral service (the default: one the narrow "
                                  "default foot recovers in roll)"),
    "mpc.joint_bounds": ([-0.3, 0.3, -0.5, 0.5],
                         "balance_mode mpc: [theta1_min, theta1_max, theta2_min, theta2_max] "
                         "[rad] of the roll joints the prediction keeps"),
}
"""The lateral plane's defaults and descriptions where they differ from the sagittal ones."""


def _plane_specs() -> tuple[ParamSpec, ...]:
    """The lateral plane's specs: the sagittal ones under ``lateral.``."""
    specs = []
    for spec in _PLANE:
        default, description = _LATERAL.get(spec.name, (spec.default, spec.description))
        specs.append(replace(spec, name=LATERAL_PREFIX + spec.name, default=default,
                             description="Lateral plane: " + description[0].lower()
                             + description[1:]))
    return tuple(specs)


SCHEMA: tuple[ParamSpec, ...] = (
    *_PLANE,
    _spec("robot.g", _ROBOT_DEFAULT.g, "Gravity g [m/s^2]", _ROBOT, live=_LIVE, min_value=0.0),
    _spec("allow_l2_zero", False, "Accept robot.l2 = 0 (non-minimum-phase one-mass model: "
          "undershoot and waterbed limits apply)", _ROBOT, live=_LIVE),
    _spec("frame_id", "base_footprint", "Frame of the ZMP points (x forward, on the floor)",
          (CONTROLLER, PLANT, SETPOINT)),
    # Planes (docs/planes.md): each plane is the two-mass servo on its own joints.
    _spec("planes", [SAGITTAL],
          "Balanced planes: [sagittal] (ZMP x, pitch joints joint_names) or [sagittal, lateral] "
          "(also ZMP y, roll joints lateral.joint_names; command [joint_names, "
          "lateral.joint_names]; docs/planes.md)", (CONTROLLER, PLANT, ANALYSIS)),
    *_plane_specs(),
    _spec("support_polygon", [],
          "The support polygon [x1, y1, x2, y2, ...] in frame_id, counterclockwise (e.g. the "
          "hull of both soles in double support; zmp_analysis fit prints it); empty: the "
          "rectangle support_interval x lateral.support_interval. With two planes the "
          "references are clamped to it and balance_mode mpc keeps the ZMP inside it; one "
          "plane uses support_interval",
          (CONTROLLER, ANALYSIS), live=_LIVE, array_kind="double_array"),
    _spec("posture.joint_names", [],
          "Joints in no group that the robot holds at a posture (knees, hip yaw, ...; "
          "zmp_analysis fit prints them): plant_simulator holds them there, the controller "
          "commands them there with command_interface position", (CONTROLLER, PLANT),
          array_kind="string_array"),
    _spec("posture.positions", [],
          "The posture of posture.joint_names [rad], one each", (CONTROLLER, PLANT),
          array_kind="double_array"),
    _spec("joint_group_tolerance", 0.05,
          "Largest disagreement [rad] within a joint group, |sign (q - offset) - theta|, "
          "before safe mode (a robot whose legs no longer move together)", (CONTROLLER,),
          live=_LIVE, min_value=0.0),
    # Controller design.
    _spec("control_rate_hz", DEFAULT_CONTROL_RATE_HZ, "Control loop rate [Hz]", _CTRL,
          min_value=0.0, max_value=2000.0,
          max_reason="a rclpy control loop over DDS keeps its period up to about 2 kHz "
                     "(docs/performance.md); ros2_control loops run at 1 kHz"),
    _spec("design", "discrete", "LQ design: 'discrete' (ZOH at control_rate_hz) or 'continuous'",
          _CTRL, live=_LIVE, choices=("discrete", "continuous")),
    # Controller runtime.
    _spec("state_timeout", 0.1, "Joint state or measured ZMP older than this [s] -> safe mode",
          (CONTROLLER,), live=_LIVE, min_value=0.0),
    _spec("reference_margin", 0.01, "References are clamped to support_interval shrunk by this [m]",
          (CONTROLLER,), live=_LIVE, min_value=0.0),
    _spec("safe_mode_damping", 4.0,
          "Safe mode command u = -safe_mode_damping * dtheta [1/s] (joints brought to rest)",
          (CONTROLLER,), live=_LIVE, min_value=0.0),
    _spec("loop_mode", "timer",
          "'timer' (at control_rate_hz) or 'on_state' (each joint state: a bare relay's latency, "
          "but the loop then runs at the sensor's rate, which must equal control_rate_hz for "
          "the discrete design, and without joint states safe mode ticks at only "
          "4/state_timeout Hz; hence not the default)",
          (CONTROLLER,), choices=("timer", "on_state")),
    _spec("diagnostics_rate_hz", 2.0, "Diagnostics publishing rate [Hz]", (CONTROLLER,),
          min_value=0.0, max_value=50.0,
          max_reason="diagnostics are read by people and monitors (the diagnostic aggregator "
                     "expects about 1 Hz)"),
    _spec("markers_rate_hz", 10.0,
          "zmp/markers (visualization_msgs/MarkerArray in frame_id: support polygon, measured "
          "ZMP, reference, centre of mass) rate [Hz] while active; 0: off", (CONTROLLER,),
          min_value=0.0, max_value=50.0,
          max_reason="markers are looked at by people (RViz, Foxglove)"),
    _spec("resume_blend_time", 0.2,
          "When fresh data returns after safe mode, the command blends linearly from the last "
          "safe command to the LQ command over this time [s] (0: switch at once)",
          (CONTROLLER,), live=_LIVE, min_value=0.0),
    # Support-aware balance (docs/support_constraints.md): controller mode and MPC options,
    # and the point-mass engine's tipping foot.
    _spec("balance_mode", "lq",
          "'lq': the LQ servo (eq. 10-12); 'mpc': the LQ servo corrected by a linear MPC that "
          "keeps the ZMP inside support_interval less mpc.zmp_margin (needs design discrete; "
          "docs/support_constraints.md)", (CONTROLLER,), live=_LIVE, choices=("lq", "mpc")),
    _spec("mpc.zmp_margin", DEFAULT_ZMP_MARGIN,
          "balance_mode mpc: the predicted ZMP is kept inside support_interval shrunk by this "
          "[m]; at most reference_margin - 0.002 (a clamped reference must settle inside it)",
          (CONTROLLER,), live=_LIVE, min_value=0.0),
    _spec("mpc.horizon", DEFAULT_HORIZON,
          "balance_mode mpc: prediction over which the ZMP, joint and command constraints are "
          "checked [s]", (CONTROLLER,), live=_LIVE, min_value=0.0,
          max_value=MPC_MAX_HORIZON,
          max_reason="the MPC's build time and QP grow with the horizon"),
    _spec("mpc.blocks", list(DEFAULT_BLOCKS),
          "balance_mode mpc: durations [s] over which the correction is held (the LQ law after "
          "their sum, which must not exceed mpc.horizon)", (CONTROLLER,), live=_LIVE),
    _spec("mpc.time_budget", 0.25,
          "balance_mode mpc: a QP solve longer than this fraction of the control period (wall "
          "time) falls back to the LQ law for that period", (CONTROLLER,), live=_LIVE,
          min_value=0.0, max_value=1.0, max_reason="a fraction of the control period"),
    _spec("mpc.slack_weight", DEFAULT_SLACK_WEIGHT,
          "balance_mode mpc: exact penalty of a soft-constraint violation [cost per m]",
          (CONTROLLER,), live=_LIVE, min_value=0.0),
    _spec("mpc.inject_failure_every", 0,
          "Test hook: every n-th QP solve raises (the period falls back to the LQ law, counted "
          "in mpc_failures); 0: never. Not for robots", (CONTROLLER,), live=_LIVE, min_value=0),
    _spec("point_mass.tipping", False,
          "Engine point_mass: the foot rotates about its toe or heel when the ZMP reaches it "
          "and the robot falls past 0.2 rad (zmp_balance.plants.tipping); false: bolted down",
          (PLANT,)),
    # ZMP input of the controller: a measured point or foot force/torque wrenches
    # (docs/wrench_input.md). Sensor i reads wrench.topics[i] in frame wrench.frame_ids[i].
    _spec("zmp_source", "point",
          "'point': zmp/measured (PointStamped) is the ZMP; 'wrench': the ZMP is computed from "
          "the foot force/torque wrenches of wrench.topics (docs/wrench_input.md)",
          (CONTROLLER,), choices=("point", "wrench")),
    _spec("wrench.topics", ["foot/wrench"],
          "zmp_source 'wrench': geometry_msgs/WrenchStamped topics, one per foot sensor (one "
          "foot, or two in double support)", (CONTROLLER,)),
    _spec("wrench.frame_ids", ["foot_ft"],
          "Expected header.frame_id of each wrench topic (another frame is rejected)",
          (CONTROLLER,), live=_LIVE),
    _spec("wrench.positions", [0.0, 0.0],
          "Each sensor frame's origin [x, y] in frame_id, flat [x1, y1, x2, y2] [m]; its axes "
          "are frame_id's (x forward, z up, normal to the sole)", (CONTROLLER,), live=_LIVE),
    _spec("wrench.heights", [0.0],
          "Each sensor frame's origin height above its sole [m]", (CONTROLLER,), live=_LIVE,
          min_value=0.0),
    _spec("wrench.min_normal_force", 20.0,
          "A foot with normal force f_z at or below this is out of contact [N]; f_z below "
          "minus this is a faulty reading (rejected); no foot in contact: no ZMP, safe mode",
          (CONTROLLER,), live=_LIVE, min_value=0.0),
    # Process: every node's main loop (zmp_balance.nodes.common.run); fixed after start.
    _spec("executor", "events",
          "rclpy executor: 'events' (rclpy.experimental.EventsExecutor, about half the CPU of "
          "'single' at 1 kHz; docs/performance.md) or 'single' (SingleThreadedExecutor)",
          _NODES, choices=("single", "events")),
    _spec("thread_priority", 0,
          "SCHED_FIFO priority 1..99 of the node's threads, 0: normal scheduling (needs root, "
          "CAP_SYS_NICE or an rtprio limit, else a warning)", _NODES, min_value=0,
          max_value=99, max_reason="SCHED_FIFO priorities are 1..99"),
    _spec("autostart", True,
          "Controller lifecycle: configure and activate by itself at start (true), or wait "
          "unconfigured for a manager (false: ros2 lifecycle set /controller configure, then "
          "activate; docs/safety.md)", (CONTROLLER,)),
    # Plant simulator.
    _spec("physics_rate_hz", 1000.0, "Plant integration rate [Hz]", (PLANT,), min_value=0.0,
          max_value=10000.0,
          max_reason="every physics step runs in the plant's Python timer; above 10 kHz it "
                     "falls behind real time"),
    _spec("publish_rate_hz", 1000.0, "joint_states and zmp/measured rate [Hz]", (PLANT,),
          min_value=0.0, max_value=2000.0,
          max_reason="a subscriber over DDS keeps up with about 2 kHz of joint states "
                     "(docs/performance.md)"),
    _spec("zmp_model", "nonlinear", "'nonlinear' ZMP of the two point masses or 'linear' (eq. 7)",
          (PLANT,), choices=("nonlinear", "linear")),
    _spec("command_timeout", 0.2, "No command for this long [s] -> plant brings joints to rest",
          (PLANT,), min_value=0.0),
    _spec("timeout_damping", 4.0,
          "After command_timeout the plant applies ddtheta = -timeout_damping * dtheta [1/s]",
          (PLANT,), min_value=0.0),
    _spec("noise.seed", 0, "Seed of the sensor noise generator", (PLANT,)),
    _spec("noise.joint_position_std", 0.0, "Joint position noise std [rad]", (PLANT,),
          min_value=0.0),
    _spec("noise.joint_velocity_std", 0.0, "Joint velocity noise std [rad/s]", (PLANT,),
          min_value=0.0),
    _spec("noise.zmp_std", 0.0, "Measured ZMP noise std [m]", (PLANT,), min_value=0.0),
    _spec("engine", "point_mass",
          "Plant physics: 'point_mass' (the two point masses of eq. 7, foot bolted down) or "
          "'mujoco' (rigid bodies, the foot free on the floor; docs/mujoco.md)", (PLANT,),
          choices=("point_mass", "mujoco")),
    _spec("mujoco.model_file", "",
          "MJCF or URDF of the robot for engine 'mujoco'; empty: generated from robot.* and "
          "support_interval", (PLANT,)),
    _spec("mujoco.sole", "sole",
          "Geom or site of model_file whose contacts with the floor are the sole's", (PLANT,)),
    _spec("mujoco.torque_limits", [500.0, 300.0],
          "Per-joint |torque| limit [ankle, waist] in N*m for engine 'mujoco'", (PLANT,),
          min_value=0.0),
    _spec("mujoco.friction", 1.0, "Sole-floor friction coefficient for engine 'mujoco'",
          (PLANT,), min_value=0.0),
    _spec("mujoco.computed_torque", "auto",
          "Engine 'mujoco', command_interface acceleration: how the commanded accelerations "
          "become hinge torques: 'foot_fixed' (inverse dynamics with the foot held, inexact "
          "once it rocks), 'contacts' (solved through the contacts: the hinges accelerate as "
          "commanded), 'auto' (foot_fixed with one plane, contacts with two: the narrow "
          "foot's roll mode is unstable under the foot-fixed torque; docs/mujoco.md)",
          (PLANT,), choices=("auto", "foot_fixed", "contacts")),
    # Plant simulator outputs of both engines (docs/plant_simulator.md).
    _spec("wrench_frame_id", "foot_ft",
          "Frame of foot/wrench: the foot F/T sensor at the ankle on the sole plane (x forward "
          "along the sole, z normal to it, up)", (PLANT,)),
    # Command interfaces (docs/command_interfaces.md): what the controller sends, what the
    # simulated drives take.
    _spec("command_interface", "acceleration",
          "What the controller publishes and the plant takes: 'acceleration' "
          "(joint_acceleration_command, rad/s^2), 'velocity' (joint_velocity_command, rad/s) or "
          "'position' (joint_position_command, rad): setpoints integrated from the LQ "
          "acceleration", (CONTROLLER, PLANT), choices=("acceleration", "velocity", "position")),
    _spec("setpoint_leak_time_constant", 1.0,
          "Time constant [s] pulling the integrated setpoints toward the measured joints "
          "(bounds their drift; .inf: none)", (CONTROLLER,), min_value=0.0),
    _spec("setpoint_resync_error", 0.05,
          "On a resume after safe mode the setpoints continue from their last values unless a "
          "joint is farther than this [rad] from its position setpoint (a restarted robot): "
          "then they restart from the measured joints", (CONTROLLER,), min_value=0.0),
    _spec("servo.lead", True,
          "Add the drives' inverse to the setpoints (r + 2 zeta/omega w + a/omega^2, w + "
          "a/omega) so the joints follow the LQ acceleration despite the servo lag", (CONTROLLER,)),
    _spec("servo.bandwidth_hz", [20.0, 20.0],
          "Joint servo bandwidth [ankle, waist] in Hz (omega = 2 pi f): the plant's drives, "
          "the controller's servo.lead model", (CONTROLLER, PLANT), min_value=0.0),
    _spec("servo.damping_ratio", 0.7, "Damping ratio zeta of the position servos",
          (CONTROLLER, PLANT), min_value=0.0),
    _spec("servo.interpolation", "linear",
          "How the simulated drives move between setpoints: 'linear' over the last arrival "
          "interval or 'hold'", (PLANT,), choices=("linear", "hold")),
    _spec("servo.interpolation_period", 0.0,
          "Segment length [s] of the drives' linear interpolation (their own sync cycle, e.g. "
          "the controller's period); 0: the last arrival interval", (PLANT,), min_value=0.0,
          max_value=0.05, max_reason="the drives' longest interpolation segment"),
    _spec("mujoco.servo_kp", [0.0, 0.0],
          "Engine 'mujoco', command_interface position: drive stiffness [ankle, waist] in "
          "N*m/rad, tau = kp (r - theta) - kd dtheta; 0: I omega^2 (I: the hinge's inertia)",
          (PLANT,), min_value=0.0),
    _spec("mujoco.servo_kd", [0.0, 0.0],
          "Engine 'mujoco': drive damping [ankle, waist] in N*m*s/rad (velocity: tau = kd (w - "
          "dtheta)); 0: 2 zeta omega I (position), I omega (velocity)", (PLANT,),
          min_value=0.0),
    # Setpoint publisher.
    _spec("profile", "constant", "'constant' (value), 'step', 'square' or 'sine'", (SETPOINT,),
          choices=("constant", "step", "square", "sine")),
    _spec("value", 0.1, "ZMP reference x for profile 'constant' [m]", (SETPOINT,)),
    _spec("amplitude", 0.1, "Profile amplitude [m]", (SETPOINT,)),
    _spec("offset", 0.0, "Profile offset [m]", (SETPOINT,)),
    _spec("period", 4.0, "Square or sine period [s]", (SETPOINT,), min_value=0.0),
    _spec("step_time", 1.0, "Time of the step after start [s] for profile 'step'", (SETPOINT,),
          min_value=0.0),
    _spec("rate_hz", 20.0, "Setpoint publishing rate [Hz]", (SETPOINT,), min_value=0.0,
          max_value=1000.0,
          max_reason="a ZMP reference changes far slower than the control loop"),
)

SCHEMA_BY_NAME: dict[str, ParamSpec] = {spec.name: spec for spec in SCHEMA}

ROS_BUILTIN_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})
"""Parameters every rclpy node has; never "unknown"."""


def specs_for(node: str) -> tuple[ParamSpec, ...]:
    """The parameters a node (or ``zmp_analysis``) reads."""
    return tuple(spec for spec in SCHEMA if node in spec.nodes)


def defaults(node: str) -> dict[str, Any]:
    """Default ``{name: value}`` for ``node``."""
    return {spec.name: spec.default for spec in specs_for(node)}


def node_values(node: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """Defaults of ``node``'s parameters overlaid with ``values``; unknown names are errors,
    names of other nodes are dropped."""
    check_known(values)
    merged = defaults(node)
    merged.update({k: v for k, v in values.items() if k in merged})
    return merged


def check_known(values: Iterable[str] | Mapping[str, Any]) -> None:
    """ParameterError for the first name that no node of this package knows."""
    items = values.items() if isinstance(values, Mapping) else ((k, None) for k in values)
    for name, value in items:
        if name not in SCHEMA_BY_NAME and name not in ROS_BUILTIN_PARAMETERS:
            close = [s.name for s in SCHEMA if s.name.split(".")[-1] == name.split(".")[-1]]
            if not close:  # a typo: the closest name, ignoring case
                lower = {known.lower(): known for known in SCHEMA_BY_NAME}
                close = [lower[m] for m in difflib.get_close_matches(name.lower(), lower, 1, 0.8)]
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ParameterError(name, value, f"unknown parameter{hint}")
