"""One parameter schema for the nodes and for ``zmp_analysis``.

Every parameter a user can set lives in :data:`SCHEMA`: its ROS name (dots are YAML nesting),
default, description, the nodes that read it, and the rule its value must obey. The nodes declare
their parameters from it; ``zmp_analysis --params FILE`` reads the same ROS 2 parameter YAML
(``<node>: ros__parameters:``) through :func:`load_parameter_file`. Invalid values raise
:class:`ParameterError`, whose message is one line naming the parameter, the value and the rule.

Units are SI (REP 103): kg, m, s, rad, rad/s, rad/s^2, Hz.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "LATERAL",
    "LATERAL_PREFIX",
    "LATERAL_ZMP_SIGN",
    "PLANE_PARAMETERS",
    "SAGITTAL",
    "SCHEMA",
    "SCHEMA_BY_NAME",
    "ControllerConfig",
    "LqWeights",
    "MpcOptions",
    "MujocoOptions",
    "ParamSpec",
    "ParameterError",
    "PlantConfig",
    "RobotParameters",
    "SetpointConfig",
    "WrenchInput",
    "WrenchSensor",
    "load_parameter_file",
    "parse_weight_matrix",
    "plane_values",
    "specs_for",
]


class ParameterError(ValueError):
    """A parameter value broke its rule. ``str()`` is one line: name, value and rule."""

    def __init__(self, name: str, value: Any, rule: str) -> None:
        self.name = name
        self.value = value
        self.rule = rule
        super().__init__(f"parameter '{name}' = {_show(value)}: {rule}")


def _show(value: Any) -> str:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def _finite(name: str, value: Any) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a number") from None
    if isinstance(value, bool) or not math.isfinite(number):
        raise ParameterError(name, value, "must be a finite number")
    return number


def _positive(name: str, value: Any, what: str = "") -> float:
    number = _finite(name, value)
    if number <= 0.0:
        raise ParameterError(name, value, f"must be > 0{what}")
    return number


def _non_negative(name: str, value: Any, what: str = "") -> float:
    number = _finite(name, value)
    if number < 0.0:
        raise ParameterError(name, value, f"must be >= 0{what}")
    return number


RATE_LIMITS_HZ: dict[str, tuple[float, str]] = {
    "control_rate_hz": (2000.0, "a rclpy control loop over DDS keeps its period up to about "
                                "2 kHz (docs/performance.md); ros2_control loops run at 1 kHz"),
    "physics_rate_hz": (10000.0, "every physics step runs in the plant's Python timer; above "
                                 "10 kHz it falls behind real time"),
    "publish_rate_hz": (2000.0, "a subscriber over DDS keeps up with about 2 kHz of joint "
                                "states (docs/performance.md)"),
    "diagnostics_rate_hz": (50.0, "diagnostics are read by people and monitors (the "
                                  "diagnostic aggregator expects about 1 Hz)"),
    "rate_hz": (1000.0, "a ZMP reference changes far slower than the control loop"),
}
"""Upper bound [Hz] of every rate parameter and the reason a real loop cannot honour more."""


def _rate(name: str, value: Any) -> float:
    number = _positive(name, value, " (a rate in Hz)")
    high, why = RATE_LIMITS_HZ[name]
    if number > high:
        raise ParameterError(name, value, f"must be <= {high:g} Hz: {why}")
    return number


def _finite_vector(name: str, value: Any, length: int | None = None) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a list of numbers") from None
    if array.ndim != 1:
        raise ParameterError(name, value, "must be a flat list of numbers")
    if length is not None and array.size != length:
        raise ParameterError(name, value, f"must have {length} elements, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ParameterError(name, value, "every element must be finite")
    return array


# --------------------------------------------------------------------------------------------
# Robot and weights


@dataclass(frozen=True)
class RobotParameters:
    """Two-mass inverted pendulum (paper Fig. 6): point masses at the link tips.

    m1, m2: lower- and upper-body masses [kg]; l1: ankle to m1 [m]; l2: m1 to m2 [m]
    (l2 = 0 collapses the model to the one-mass pendulum); g: gravity [m/s^2].
    The defaults are the paper's (Sec. 4.3).
    """

    m1: float = 30.0
    m2: float = 40.0
    l1: float = 1.0
    l2: float = 0.5
    g: float = 9.81

    def __post_init__(self) -> None:
        for name, unit in (("m1", " (a mass in kg)"), ("m2", " (a mass in kg)"),
                           ("l1", " (a length in m)"), ("g", " (gravity in m/s^2)")):
            object.__setattr__(self, name, _positive(f"robot.{name}", getattr(self, name), unit))
        object.__setattr__(self, "l2", _non_negative("robot.l2", self.l2, " (a length in m)"))
        # Valid numbers can still overflow eq. (7) (l1 = 1e154: m1 l1² = inf); the model
        # module owns that formula, and imports this one, hence the late import.
        from zmp_balance.control.model import check_finite_model

        check_finite_model(self)

    @property
    def total_mass(self) -> float:
        return self.m1 + self.m2


def parse_weight_matrix(name: str, value: Any, size: int, *, positive_definite: bool = False
                        ) -> np.ndarray:
    """A weight from a flat list: ``size`` diagonal entries or ``size*size`` row-major entries.

    The result is symmetric and positive semidefinite (definite if asked), else ParameterError.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a list of numbers") from None
    if array.ndim == 2:
        if array.shape != (size, size):
            raise ParameterError(name, value, f"must be {size}x{size}, got {array.shape[0]}x"
                                              f"{array.shape[1]}")
        matrix = array
    elif array.ndim == 1 and array.size == size:
        matrix = np.diag(array)
    elif array.ndim == 1 and array.size == size * size:
        matrix = array.reshape(size, size)
    else:
        raise ParameterError(name, value, f"must have {size} (diagonal) or {size * size} "
                                          f"(row-major {size}x{size}) elements, got {array.size}")
    if not np.all(np.isfinite(matrix)):
        raise ParameterError(name, value, "every element must be finite")
    scale = max(1.0, float(np.max(np.abs(matrix))))
    if not np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-12 * scale):
        raise ParameterError(name, value, "must be symmetric")
    min_eig = float(np.min(np.linalg.eigvalsh(matrix)))
    if positive_definite and min_eig <= 0.0:
        raise ParameterError(name, value, f"must be positive definite (smallest eigenvalue "
                                          f"{min_eig:.3g})")
    if min_eig < -1e-12 * scale:
        raise ParameterError(name, value, f"must be positive semidefinite (smallest eigenvalue "
                                          f"{min_eig:.3g})")
    matrix.setflags(write=False)
    return matrix


@dataclass(frozen=True)
class LqWeights:
    """Weights of the output-weighted LQ cost, eq. (11).

    J = ∫ p W p + xᵀ Q̃ x + uᵀ R̃ u dt, with x = [θ1, θ2, θ̇1, θ̇2, z, v] and u = [θ̈1, θ̈2].
    ``Q_tilde`` and ``R_tilde`` accept diagonals or full matrices. The defaults are the paper's:
    W = 1000, Q̃ = diag[1, 1, 0.01, 0.01, 5000, 1], R̃ = diag[1, 0.01].
    """

    W: float = 1000.0
    Q_tilde: Any = field(default_factory=lambda: [1.0, 1.0, 0.01, 0.01, 5000.0, 1.0])
    R_tilde: Any = field(default_factory=lambda: [1.0, 0.01])

    def __post_init__(self) -> None:
        object.__setattr__(self, "W", _non_negative("weights.W", self.W))
        q = np.asarray(self.Q_tilde, dtype=float)
        r = np.asarray(self.R_tilde, dtype=float)
        n = q.shape[0] if q.ndim == 2 else _side(q.size)
        m = r.shape[0] if r.ndim == 2 else _side(r.size)
        object.__setattr__(self, "Q_tilde", parse_weight_matrix("weights.Q_tilde", q, n))
        object.__setattr__(self, "R_tilde", parse_weight_matrix("weights.R_tilde", r, m))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LqWeights):
            return NotImplemented
        return (self.W == other.W and np.array_equal(self.Q_tilde, other.Q_tilde)
                and np.array_equal(self.R_tilde, other.R_tilde))

    __hash__ = None  # type: ignore[assignment]


def _side(size: int) -> int:
    """Side of a weight given as a flat list: a diagonal unless the size is a perfect square > 1
    that only a full matrix explains (4 for 2x2, 36 for 6x6, 9 for 3x3)."""
    root = math.isqrt(size)
    return root if root * root == size and size in (4, 9, 36) else size


# --------------------------------------------------------------------------------------------
# The schema

MPC_DEFAULT_BLOCKS = (0.002, 0.004, 0.008, 0.016, 0.03, 0.05, 0.08, 0.12, 0.2, 0.3)
"""Default ``mpc.blocks`` [s] (zmp_balance.control.mpc.DEFAULT_BLOCKS, kept equal by a test)."""
MPC_DEFAULT_JOINT_BOUNDS = (-0.3, 0.3, -0.7, 0.5)
"""Default ``mpc.joint_bounds`` [θ1_min, θ1_max, θ2_min, θ2_max] [rad]. θ2 <= 0.5 rad: past it
(the upper body bent forward after a forward push) the linear prediction lets the rebound
reach the heel (docs/support_constraints.md, *MuJoCo engine*); θ2 >= -0.7 rad leaves the 0.1 m
step (θ2 down to -0.65 rad) unconstrained."""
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

SAGITTAL = "sagittal"
LATERAL = "lateral"
PLANE_CHOICES = ((SAGITTAL,), (SAGITTAL, LATERAL))
"""The values ``planes`` may take."""
LATERAL_PREFIX = "lateral."
"""Prefix of the lateral plane's parameters: ``lateral.<name>`` for each PLANE_PARAMETERS name."""
PLANE_PARAMETERS = ("robot.m1", "robot.m2", "robot.l1", "robot.l2", "joint_names",
                    "support_interval", "weights.W", "weights.Q_tilde", "weights.R_tilde",
                    "acceleration_limits", "initial_state", "joint_position_limits",
                    "push.impulse")
"""The parameters each plane has of its own (the sagittal plane's unprefixed, as before planes
existed); everything else (robot.g, rates, timeouts, margins, design) is the robot's."""
LATERAL_ZMP_SIGN = -1.0
"""The lateral plane is the two-mass model of the sagittal plane in the roll angles, whose
ZMP coordinate is p = LATERAL_ZMP_SIGN * y (docs/planes.md): a roll θ about +x takes a point
at height z to y = −z sin θ (REP 103), where a pitch θ about +y takes it to x = +z sin θ."""

CONTROLLER = "controller"
PLANT = "plant_simulator"
SETPOINT = "setpoint"
ANALYSIS = "zmp_analysis"


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: name, default (fixes the ROS type), description, readers, range."""

    name: str
    default: Any
    description: str
    nodes: frozenset[str]
    min_value: float | None = None
    max_value: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False

    @property
    def kind(self) -> str:
        """ROS type name: bool, integer, double, string, double_array, string_array."""
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "integer"
        if isinstance(d, float):
            return "double"
        if isinstance(d, str):
            return "string"
        if isinstance(d, list | tuple) and all(isinstance(x, str) for x in d) and d:
            return "string_array"
        return "double_array"


def _spec(name: str, default: Any, description: str, nodes: Iterable[str], **kw: Any) -> ParamSpec:
    return ParamSpec(name, default, description, frozenset(nodes), **kw)


_ROBOT = (CONTROLLER, PLANT, ANALYSIS)
_CTRL = (CONTROLLER, ANALYSIS)
_ALL = (CONTROLLER, PLANT, SETPOINT, ANALYSIS)
_NODES = (CONTROLLER, PLANT, SETPOINT)
_DEFAULT_W = LqWeights()

SCHEMA: tuple[ParamSpec, ...] = (
    # Robot (shared by the controller's model and the plant simulator).
    _spec("robot.m1", 30.0, "Lower-body point mass m1 [kg]", _ROBOT, min_value=0.0),
    _spec("robot.m2", 40.0, "Upper-body point mass m2 [kg]", _ROBOT, min_value=0.0),
    _spec("robot.l1", 1.0, "Ankle to m1, length of the lower link l1 [m]", _ROBOT, min_value=0.0),
    _spec("robot.l2", 0.5, "m1 to m2, length of the upper link l2 [m]; 0 is the one-mass model",
          _ROBOT, min_value=0.0),
    _spec("robot.g", 9.81, "Gravity g [m/s^2]", _ROBOT, min_value=0.0),
    _spec("allow_l2_zero", False, "Accept robot.l2 = 0 (non-minimum-phase one-mass model: "
          "undershoot and waterbed limits apply)", _ROBOT),
    _spec("joint_names", ["ankle_pitch", "waist_pitch"],
          "Joint names [theta1 (ankle, lower link from vertical), theta2 (waist, upper link "
          "relative to lower)]", (CONTROLLER, PLANT)),
    _spec("support_interval", [-0.05, 0.2],
          "Foot support interval along x [heel, toe] in m, in frame_id", _ALL),
    _spec("frame_id", "base_footprint", "Frame of the ZMP points (x forward, on the floor)",
          (CONTROLLER, PLANT, SETPOINT)),
    # Planes (issue 10; docs/planes.md): each plane is the two-mass servo on its own joint pair.
    # The sagittal plane's parameters are the unprefixed ones above and below; the lateral
    # plane's are the same names under "lateral." (PLANE_PARAMETERS).
    _spec("planes", [SAGITTAL],
          "Balanced planes: [sagittal] (ZMP x, pitch joints joint_names) or [sagittal, lateral] "
          "(also ZMP y, roll joints lateral.joint_names; command [joint_names, "
          "lateral.joint_names]; docs/planes.md)", (CONTROLLER, PLANT, ANALYSIS),
          read_only=True),
    _spec("lateral.robot.m1", 30.0, "Lateral plane: lower-body point mass m1 [kg]", _ROBOT,
          min_value=0.0),
    _spec("lateral.robot.m2", 40.0, "Lateral plane: upper-body point mass m2 [kg]", _ROBOT,
          min_value=0.0),
    _spec("lateral.robot.l1", 1.0, "Lateral plane: ankle (roll axis) to m1 [m]", _ROBOT,
          min_value=0.0),
    _spec("lateral.robot.l2", 0.5, "Lateral plane: m1 to m2 (from the waist roll axis) [m]",
          _ROBOT, min_value=0.0),
    _spec("lateral.joint_names", ["ankle_roll", "waist_roll"],
          "Lateral plane joints [theta1 (ankle roll, lower link from vertical, about +x), "
          "theta2 (waist roll, upper link relative to lower)]; positive roll moves the body "
          "towards -y", (CONTROLLER, PLANT)),
    _spec("lateral.support_interval", [-0.05, 0.05],
          "Lateral plane: foot support interval along y [min y, max y] in m, in frame_id "
          "(a left foot: [inner edge, outer edge])", (CONTROLLER, PLANT, ANALYSIS)),
    _spec("lateral.weights.W", float(_DEFAULT_W.W), "Lateral plane: output weight W on the ZMP",
          _CTRL, min_value=0.0),
    _spec("lateral.weights.Q_tilde", [float(x) for x in np.diag(_DEFAULT_W.Q_tilde)],
          "Lateral plane: state weight Q~ over [theta1, theta2, dtheta1, dtheta2, z, v]", _CTRL),
    _spec("lateral.weights.R_tilde", [float(x) for x in np.diag(_DEFAULT_W.R_tilde)],
          "Lateral plane: input weight R~ over [ddtheta1, ddtheta2]", _CTRL),
    _spec("lateral.acceleration_limits", [10.0, 30.0],
          "Lateral plane: per-joint |command| limit [ddtheta1, ddtheta2] in rad/s^2",
          (CONTROLLER, PLANT), min_value=0.0),
    _spec("lateral.initial_state", [0.0, 0.0, 0.0, 0.0],
          "Lateral plane: initial [theta1, theta2, dtheta1, dtheta2] [rad, rad/s]", (PLANT,)),
    _spec("lateral.joint_position_limits", [-0.5, 0.5, -1.5, 1.5],
          "Lateral plane: [theta1_min, theta1_max, theta2_min, theta2_max] [rad]",
          (CONTROLLER, PLANT)),
    _spec("lateral.push.impulse", [0.1, 0.0],
          "Lateral plane: velocity impulse [d dtheta1, d dtheta2] in rad/s of the "
          "~/push_lateral service", (PLANT,)),
    # Controller design.
    _spec("weights.W", float(_DEFAULT_W.W), "Output weight W on the ZMP p, eq. (11)", _CTRL,
          min_value=0.0),
    _spec("weights.Q_tilde", [float(x) for x in np.diag(_DEFAULT_W.Q_tilde)],
          "State weight Q~ over [theta1, theta2, dtheta1, dtheta2, z, v]: 6 diagonal entries or "
          "36 row-major", _CTRL),
    _spec("weights.R_tilde", [float(x) for x in np.diag(_DEFAULT_W.R_tilde)],
          "Input weight R~ over [ddtheta1, ddtheta2]: 2 diagonal entries or 4 row-major", _CTRL),
    _spec("control_rate_hz", 500.0, "Control loop rate [Hz]", _CTRL, min_value=0.0,
          max_value=2000.0),
    _spec("design", "discrete", "LQ design: 'discrete' (ZOH at control_rate_hz) or 'continuous'",
          _CTRL, choices=("discrete", "continuous")),
    # Controller runtime.
    _spec("acceleration_limits", [10.0, 30.0],
          "Per-joint |command| limit [ddtheta1, ddtheta2] in rad/s^2", (CONTROLLER, PLANT),
          min_value=0.0),
    _spec("state_timeout", 0.1, "Joint state or measured ZMP older than this [s] -> safe mode",
          (CONTROLLER,), min_value=0.0),
    _spec("reference_margin", 0.01, "References are clamped to support_interval shrunk by this [m]",
          (CONTROLLER,), min_value=0.0),
    _spec("safe_mode_damping", 4.0,
          "Safe mode command u = -safe_mode_damping * dtheta [1/s] (joints brought to rest)",
          (CONTROLLER,), min_value=0.0),
    _spec("loop_mode", "timer",
          "'timer' (at control_rate_hz) or 'on_state' (each joint state: a bare relay's latency, "
          "but the loop then runs at the sensor's rate, which must equal control_rate_hz for "
          "the discrete design, and without joint states safe mode ticks at only "
          "4/state_timeout Hz; hence not the default)",
          (CONTROLLER,), choices=("timer", "on_state")),
    _spec("diagnostics_rate_hz", 2.0, "Diagnostics publishing rate [Hz]", (CONTROLLER,),
          min_value=0.0, max_value=50.0),
    _spec("resume_blend_time", 0.2,
          "When fresh data returns after safe mode, the command blends linearly from the last "
          "safe command to the LQ command over this time [s] (0: switch at once)",
          (CONTROLLER,), min_value=0.0),
    # Support-aware balance (docs/support_constraints.md): controller mode and MPC options,
    # and the point-mass engine's tipping foot.
    _spec("balance_mode", "lq",
          "'lq': the LQ servo (eq. 10-12); 'mpc': the LQ servo corrected by a linear MPC that "
          "keeps the ZMP inside support_interval less mpc.zmp_margin (needs design discrete; "
          "docs/support_constraints.md)", (CONTROLLER,), choices=("lq", "mpc")),
    _spec("mpc.zmp_margin", 0.005,
          "balance_mode mpc: the predicted ZMP is kept inside support_interval shrunk by this "
          "[m]; at most reference_margin - 0.002 (a clamped reference must settle inside it)",
          (CONTROLLER,), min_value=0.0),
    _spec("mpc.horizon", 1.2,
          "balance_mode mpc: prediction over which the ZMP, joint and command constraints are "
          "checked [s]", (CONTROLLER,), min_value=0.0, max_value=MPC_MAX_HORIZON),
    _spec("mpc.blocks", list(MPC_DEFAULT_BLOCKS),
          "balance_mode mpc: durations [s] over which the correction is held (the LQ law after "
          "their sum, which must not exceed mpc.horizon)", (CONTROLLER,)),
    _spec("mpc.joint_bounds", list(MPC_DEFAULT_JOINT_BOUNDS),
          "balance_mode mpc: [theta1_min, theta1_max, theta2_min, theta2_max] [rad] the "
          "prediction keeps (where the linear ZMP of eq. 7 holds)", (CONTROLLER,)),
    _spec("mpc.time_budget", 0.25,
          "balance_mode mpc: a QP solve longer than this fraction of the control period (wall "
          "time) falls back to the LQ law for that period", (CONTROLLER,), min_value=0.0,
          max_value=1.0),
    _spec("mpc.slack_weight", 1e4,
          "balance_mode mpc: exact penalty of a soft-constraint violation [cost per m]",
          (CONTROLLER,), min_value=0.0),
    _spec("mpc.inject_failure_every", 0,
          "Test hook: every n-th QP solve raises (the period falls back to the LQ law, counted "
          "in mpc_failures); 0: never. Not for robots", (CONTROLLER,), min_value=0),
    _spec("point_mass.tipping", False,
          "Engine point_mass: the foot rotates about its toe or heel when the ZMP reaches it "
          "and the robot falls past 0.2 rad (zmp_balance.plants.tipping); false: bolted down",
          (PLANT,)),
    # ZMP input of the controller: a measured point or foot force/torque wrenches (issue 10;
    # docs/wrench_input.md). Sensor i reads wrench.topics[i] in frame wrench.frame_ids[i].
    _spec("zmp_source", "point",
          "'point': zmp/measured (PointStamped) is the ZMP; 'wrench': the ZMP is computed from "
          "the foot force/torque wrenches of wrench.topics (docs/wrench_input.md)",
          (CONTROLLER,), choices=("point", "wrench"), read_only=True),
    _spec("wrench.topics", ["foot/wrench"],
          "zmp_source 'wrench': geometry_msgs/WrenchStamped topics, one per foot sensor (one "
          "foot, or two in double support)", (CONTROLLER,), read_only=True),
    _spec("wrench.frame_ids", ["foot_ft"],
          "Expected header.frame_id of each wrench topic (another frame is rejected)",
          (CONTROLLER,)),
    _spec("wrench.positions", [0.0, 0.0],
          "Each sensor frame's origin [x, y] in frame_id, flat [x1, y1, x2, y2] [m]; its axes "
          "are frame_id's (x forward, z up, normal to the sole)", (CONTROLLER,)),
    _spec("wrench.heights", [0.0],
          "Each sensor frame's origin height above its sole [m]", (CONTROLLER,), min_value=0.0),
    _spec("wrench.min_normal_force", 20.0,
          "A foot with normal force f_z at or below this is out of contact [N]; f_z below "
          "minus this is a faulty reading (rejected); no foot in contact: no ZMP, safe mode",
          (CONTROLLER,), min_value=0.0),
    # Process: every node's main loop (zmp_balance.nodes.common.run); fixed after start.
    _spec("executor", "events",
          "rclpy executor: 'events' (rclpy.experimental.EventsExecutor, about half the CPU of "
          "'single' at 1 kHz; docs/performance.md) or 'single' (SingleThreadedExecutor)",
          _NODES, choices=("single", "events"), read_only=True),
    _spec("thread_priority", 0,
          "SCHED_FIFO priority 1..99 of the node's threads, 0: normal scheduling (needs root, "
          "CAP_SYS_NICE or an rtprio limit, else a warning)", _NODES, min_value=0,
          max_value=99, read_only=True),
    # Plant simulator.
    _spec("physics_rate_hz", 1000.0, "Plant integration rate [Hz]", (PLANT,), min_value=0.0,
          max_value=10000.0),
    _spec("publish_rate_hz", 1000.0, "joint_states and zmp/measured rate [Hz]", (PLANT,),
          min_value=0.0, max_value=2000.0),
    _spec("zmp_model", "nonlinear", "'nonlinear' ZMP of the two point masses or 'linear' (eq. 7)",
          (PLANT,), choices=("nonlinear", "linear")),
    _spec("initial_state", [0.0, 0.0, 0.0, 0.0],
          "Initial [theta1, theta2, dtheta1, dtheta2] [rad, rad/s]", (PLANT,)),
    _spec("joint_position_limits", [-0.5, 0.5, -1.5, 1.5],
          "[theta1_min, theta1_max, theta2_min, theta2_max] [rad]: the plant stops the joints "
          "there; the controller keeps its velocity/position setpoints inside",
          (CONTROLLER, PLANT)),
    _spec("command_timeout", 0.2, "No command for this long [s] -> plant brings joints to rest",
          (PLANT,), min_value=0.0),
    _spec("timeout_damping", 4.0,
          "After command_timeout the plant applies ddtheta = -timeout_damping * dtheta [1/s]",
          (PLANT,), min_value=0.0),
    _spec("push.impulse", [0.2, 0.0],
          "Velocity impulse [d dtheta1, d dtheta2] in rad/s that the ~/push service applies",
          (PLANT,)),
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
          "acceleration", (CONTROLLER, PLANT), choices=("acceleration", "velocity", "position"),
          read_only=True),
    _spec("velocity_limits", [2.0, 4.0],
          "Per-joint |velocity setpoint| and |position setpoint rate| limit [dtheta1, dtheta2] "
          "in rad/s (interfaces velocity and position)", (CONTROLLER,), min_value=0.0,
          read_only=True),
    _spec("setpoint_leak_time_constant", 1.0,
          "Time constant [s] pulling the integrated setpoints toward the measured joints "
          "(bounds their drift; .inf: none)", (CONTROLLER,), min_value=0.0, read_only=True),
    _spec("setpoint_resync_error", 0.05,
          "On a resume after safe mode the setpoints continue from their last values unless a "
          "joint is farther than this [rad] from its position setpoint (a restarted robot): "
          "then they restart from the measured joints", (CONTROLLER,), min_value=0.0,
          read_only=True),
    _spec("servo.lead", True,
          "Add the drives' inverse to the setpoints (r + 2 zeta/omega w + a/omega^2, w + "
          "a/omega) so the joints follow the LQ acceleration despite the servo lag", (CONTROLLER,),
          read_only=True),
    _spec("servo.bandwidth_hz", [20.0, 20.0],
          "Joint servo bandwidth [ankle, waist] in Hz (omega = 2 pi f): the plant's drives, "
          "the controller's servo.lead model", (CONTROLLER, PLANT), min_value=0.0,
          read_only=True),
    _spec("servo.damping_ratio", 0.7, "Damping ratio zeta of the position servos",
          (CONTROLLER, PLANT), min_value=0.0, read_only=True),
    _spec("servo.interpolation", "linear",
          "How the simulated drives move between setpoints: 'linear' over the last arrival "
          "interval or 'hold'", (PLANT,), choices=("linear", "hold"), read_only=True),
    _spec("servo.interpolation_period", 0.0,
          "Segment length [s] of the drives' linear interpolation (their own sync cycle, e.g. "
          "the controller's period); 0: the last arrival interval", (PLANT,), min_value=0.0,
          max_value=0.05, read_only=True),
    _spec("mujoco.servo_kp", [0.0, 0.0],
          "Engine 'mujoco', command_interface position: drive stiffness [ankle, waist] in "
          "N*m/rad, tau = kp (r - theta) - kd dtheta; 0: I omega^2 (I: the hinge's inertia)",
          (PLANT,), min_value=0.0, read_only=True),
    _spec("mujoco.servo_kd", [0.0, 0.0],
          "Engine 'mujoco': drive damping [ankle, waist] in N*m*s/rad (velocity: tau = kd (w - "
          "dtheta)); 0: 2 zeta omega I (position), I omega (velocity)", (PLANT,),
          min_value=0.0, read_only=True),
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
          max_value=1000.0),
)

SCHEMA_BY_NAME: dict[str, ParamSpec] = {spec.name: spec for spec in SCHEMA}

# Parameters every rclpy node has; never "unknown".
ROS_BUILTIN_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})


def specs_for(node: str) -> tuple[ParamSpec, ...]:
    """The parameters a node (or ``zmp_analysis``) reads."""
    return tuple(spec for spec in SCHEMA if node in spec.nodes)


def _values(node: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """Defaults of ``node``'s parameters overlaid with ``values``; unknown names are errors."""
    check_known(values)
    merged = {spec.name: spec.default for spec in specs_for(node)}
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


def _choice(values: Mapping[str, Any], name: str) -> str:
    value = values[name]
    spec = SCHEMA_BY_NAME[name]
    if not isinstance(value, str) or value not in spec.choices:
        raise ParameterError(name, value, f"must be one of {', '.join(spec.choices)}")
    return value


def _interval(name: str, value: Any) -> tuple[float, float]:
    low, high = _finite_vector(name, value, 2)
    if not low < high:
        raise ParameterError(name, value, "must be [low, high] with low < high")
    return float(low), float(high)


def robot_from(values: Mapping[str, Any]) -> RobotParameters:
    robot = RobotParameters(*(values[f"robot.{k}"] for k in ("m1", "m2", "l1", "l2", "g")))
    allow = values.get("allow_l2_zero", False)
    if not isinstance(allow, bool):
        raise ParameterError("allow_l2_zero", allow, "must be true or false")
    if robot.l2 == 0.0 and not allow:
        raise ParameterError(
            "robot.l2", robot.l2,
            "must be > 0: l2 = 0 collapses the model to the one-mass pendulum, whose ZMP has a "
            "right-half-plane zero (undershoot, waterbed); set allow_l2_zero: true to accept it")
    return robot


def weights_from(values: Mapping[str, Any]) -> LqWeights:
    return LqWeights(
        W=values["weights.W"],
        Q_tilde=parse_weight_matrix("weights.Q_tilde", values["weights.Q_tilde"], 6),
        R_tilde=parse_weight_matrix("weights.R_tilde", values["weights.R_tilde"], 2),
    )


def _joint_names(values: Mapping[str, Any]) -> tuple[str, str]:
    names = values["joint_names"]
    if (not isinstance(names, list | tuple) or len(names) != 2
            or not all(isinstance(n, str) and n for n in names) or names[0] == names[1]):
        raise ParameterError("joint_names", names, "must be two distinct non-empty names")
    return names[0], names[1]


def _limits(name: str, value: Any) -> tuple[float, float]:
    limits = _finite_vector(name, value, 2)
    if np.any(limits <= 0.0):
        raise ParameterError(name, value, "every limit must be > 0")
    return float(limits[0]), float(limits[1])


MAX_WRENCH_SENSORS = 2
"""One foot, or both feet in double support."""

_TOPIC_NAME = re.compile(r"^(~/|/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class WrenchSensor:
    """One foot force/torque sensor (``zmp_source: wrench``): its topic, the frame_id its
    messages must carry, its origin (x, y) in ``frame_id`` [m] and its height above the sole
    [m] (control/wrench.py: FootWrench)."""

    topic: str = "foot/wrench"
    frame_id: str = "foot_ft"
    position: tuple[float, float] = (0.0, 0.0)
    height: float = 0.0


@dataclass(frozen=True)
class WrenchInput:
    """The ``wrench.*`` parameters: one or two sensors and the contact threshold [N]."""

    sensors: tuple[WrenchSensor, ...] = (WrenchSensor(),)
    min_normal_force: float = 20.0

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> WrenchInput:
        topics = values["wrench.topics"]
        if (not isinstance(topics, list | tuple) or not 1 <= len(topics) <= MAX_WRENCH_SENSORS
                or not all(isinstance(t, str) and _TOPIC_NAME.match(t) for t in topics)
                or len(set(topics)) != len(topics)):
            raise ParameterError("wrench.topics", topics,
                                 f"must be 1 to {MAX_WRENCH_SENSORS} distinct ROS topic names "
                                 f"(one foot, or two in double support)")
        n = len(topics)
        frames = values["wrench.frame_ids"]
        if (not isinstance(frames, list | tuple) or len(frames) != n
                or not all(isinstance(f, str) and f for f in frames)):
            raise ParameterError("wrench.frame_ids", frames,
                                 f"must be {n} non-empty frame name(s), one per wrench.topics")
        positions = values["wrench.positions"]
        if not isinstance(positions, list | tuple) or len(positions) != 2 * n:
            raise ParameterError("wrench.positions", positions,
                                 f"must be {2 * n} numbers, [x, y] per wrench.topics entry")
        xy = _finite_vector("wrench.positions", positions, 2 * n)
        heights = _finite_vector("wrench.heights", values["wrench.heights"])
        if heights.size != n:
            raise ParameterError("wrench.heights", values["wrench.heights"],
                                 f"must be {n} number(s), one per wrench.topics entry")
        if np.any(heights < 0.0):
            raise ParameterError("wrench.heights", values["wrench.heights"],
                                 "must be >= 0 (the sensor sits above its sole) [m]")
        sensors = tuple(WrenchSensor(topics[i], frames[i], (float(xy[2 * i]),
                                                            float(xy[2 * i + 1])),
                                     float(heights[i])) for i in range(n))
        return cls(sensors=sensors, min_normal_force=_non_negative(
            "wrench.min_normal_force", values["wrench.min_normal_force"], " (a force in N)"))


def _frame_id(values: Mapping[str, Any]) -> str:
    frame = values["frame_id"]
    if not isinstance(frame, str) or not frame:
        raise ParameterError("frame_id", frame, "must be a non-empty string")
    return frame


@dataclass(frozen=True)
class MpcOptions:
    """``mpc.*``: what :class:`zmp_balance.control.mpc.SupportMpc` needs beyond the design,
    the foot and the limits (docs/support_constraints.md). ``time_budget`` is a fraction of
    the control period; ``inject_failure_every`` is a test hook (0: off)."""

    zmp_margin: float = 0.005
    horizon: float = 1.2
    blocks: tuple[float, ...] = MPC_DEFAULT_BLOCKS
    joint_bounds: tuple[float, float, float, float] = MPC_DEFAULT_JOINT_BOUNDS
    time_budget: float = 0.25
    slack_weight: float = 1e4
    inject_failure_every: int = 0

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any], support: tuple[float, float],
                        reference_margin: float | None = None) -> MpcOptions:
        """``reference_margin``: with balance_mode mpc, the margin must stay at least
        :data:`MPC_REFERENCE_GAP` below it."""
        margin = _non_negative("mpc.zmp_margin", values["mpc.zmp_margin"], " (a length in m)")
        if support[0] + margin >= support[1] - margin:
            raise ParameterError("mpc.zmp_margin", margin,
                                 f"must leave a non-empty interval inside support_interval "
                                 f"{list(support)}")
        if reference_margin is not None and margin > reference_margin - MPC_REFERENCE_GAP + 1e-12:
            raise ParameterError("mpc.zmp_margin", margin,
                                 f"must be <= reference_margin - {MPC_REFERENCE_GAP:g} m = "
                                 f"{reference_margin - MPC_REFERENCE_GAP:g} m: a reference "
                                 f"clamped onto the MPC's ZMP bound winds the integrator up "
                                 f"against it")
        horizon = _positive("mpc.horizon", values["mpc.horizon"], " (a time in s)")
        if horizon > MPC_MAX_HORIZON:
            raise ParameterError("mpc.horizon", horizon,
                                 f"must be <= {MPC_MAX_HORIZON:g} s: the MPC's build time and QP "
                                 f"grow with the horizon")
        blocks = _finite_vector("mpc.blocks", values["mpc.blocks"])
        if not 1 <= blocks.size <= MPC_MAX_BLOCKS:
            raise ParameterError("mpc.blocks", values["mpc.blocks"],
                                 f"must have 1 to {MPC_MAX_BLOCKS} durations, got {blocks.size}")
        if np.any(blocks <= 0.0):
            raise ParameterError("mpc.blocks", values["mpc.blocks"],
                                 "every duration must be > 0 s")
        if float(blocks.sum()) > horizon + 1e-9:
            raise ParameterError("mpc.blocks", values["mpc.blocks"],
                                 f"must sum to at most mpc.horizon = {horizon:g} s, got "
                                 f"{float(blocks.sum()):g} s")
        bounds = _finite_vector("mpc.joint_bounds", values["mpc.joint_bounds"], 4)
        if not (bounds[0] < 0.0 < bounds[1] and bounds[2] < 0.0 < bounds[3]):
            raise ParameterError("mpc.joint_bounds", values["mpc.joint_bounds"],
                                 "must be [theta1_min, theta1_max, theta2_min, theta2_max] with "
                                 "min < 0 < max (upright must be inside)")
        budget = _positive("mpc.time_budget", values["mpc.time_budget"],
                           " (a fraction of the control period)")
        if budget > 1.0:
            raise ParameterError("mpc.time_budget", budget,
                                 "must be <= 1: a fraction of the control period")
        every = values["mpc.inject_failure_every"]
        if isinstance(every, bool) or not isinstance(every, int) or every < 0:
            raise ParameterError("mpc.inject_failure_every", every, "must be an integer >= 0")
        return cls(zmp_margin=margin, horizon=horizon,
                   blocks=tuple(float(b) for b in blocks),
                   joint_bounds=tuple(float(b) for b in bounds),  # type: ignore[arg-type]
                   time_budget=budget,
                   slack_weight=_positive("mpc.slack_weight", values["mpc.slack_weight"]),
                   inject_failure_every=every)


def _planes(values: Mapping[str, Any]) -> tuple[str, ...]:
    planes = values["planes"]
    if not isinstance(planes, list | tuple) or tuple(planes) not in PLANE_CHOICES:
        raise ParameterError("planes", planes,
                             "must be [sagittal] or [sagittal, lateral]")
    return tuple(planes)


def plane_values(values: Mapping[str, Any], plane: str) -> dict[str, Any]:
    """``values`` as the sagittal plane's parsers read them, for ``plane``: for the lateral
    plane each PLANE_PARAMETERS name takes the value of its ``lateral.`` twin (and ``planes``
    is [sagittal]: one plane), so one parser and one set of rules serve both planes."""
    out = dict(values)
    if plane == LATERAL:
        for name in PLANE_PARAMETERS:
            key = LATERAL_PREFIX + name
            if key in values:
                out[name] = values[key]
        out["planes"] = [SAGITTAL]
    return out


def _lateral(parse: Any, values: Mapping[str, Any]) -> Any:
    """``parse(plane_values(values, LATERAL))`` with the errors naming the ``lateral.`` key."""
    try:
        return parse(plane_values(values, LATERAL))
    except ParameterError as error:
        if error.name in PLANE_PARAMETERS:
            raise ParameterError(LATERAL_PREFIX + error.name, error.value, error.rule) from None
        raise


def _mirrored(interval: tuple[float, float]) -> tuple[float, float]:
    """A y interval as the lateral model's p = −y interval (LATERAL_ZMP_SIGN)."""
    return -interval[1], -interval[0]


def _distinct_joints(planes: Sequence[Any]) -> None:
    names = [n for plane in planes for n in plane.joint_names]
    if len(set(names)) != len(names):
        raise ParameterError("lateral.joint_names", list(planes[-1].joint_names),
                             f"must differ from joint_names {list(planes[0].joint_names)}")
def _servo_options(v: Mapping[str, Any]) -> tuple[tuple[float, float], float]:
    """servo.bandwidth_hz (> 0 Hz per joint) and servo.damping_ratio (> 0)."""
    bandwidth = _finite_vector("servo.bandwidth_hz", v["servo.bandwidth_hz"], 2)
    if np.any(bandwidth <= 0.0):
        raise ParameterError("servo.bandwidth_hz", v["servo.bandwidth_hz"],
                             "every bandwidth must be > 0 Hz")
    return ((float(bandwidth[0]), float(bandwidth[1])),
            _positive("servo.damping_ratio", v["servo.damping_ratio"]))


def _interface_options(v: Mapping[str, Any]) -> dict[str, Any]:
    """The controller's command-interface fields (docs/command_interfaces.md)."""
    from zmp_balance.control.interfaces import InterfaceLimits  # imports this module

    position = _finite_vector("joint_position_limits", v["joint_position_limits"], 4)
    if not (position[0] < position[1] and position[2] < position[3]):
        raise ParameterError("joint_position_limits", v["joint_position_limits"],
                             "must be [theta1_min, theta1_max, theta2_min, theta2_max] with "
                             "min < max")
    limits = InterfaceLimits(position=tuple(float(x) for x in position),
                             velocity=_limits("velocity_limits", v["velocity_limits"]),
                             acceleration=_limits("acceleration_limits",
                                                  v["acceleration_limits"]))
    tau = v["setpoint_leak_time_constant"]
    if isinstance(tau, bool) or not isinstance(tau, int | float) or not tau > 0.0:
        raise ParameterError("setpoint_leak_time_constant", tau, "must be > 0 s (.inf: no leak)")
    lead = v["servo.lead"]
    if not isinstance(lead, bool):
        raise ParameterError("servo.lead", lead, "must be true or false")
    bandwidth, zeta = _servo_options(v)
    return {"command_interface": _choice(v, "command_interface"), "interface_limits": limits,
            "setpoint_leak_time_constant": float(tau),
            "setpoint_resync_error": _positive("setpoint_resync_error",
                                               v["setpoint_resync_error"]),
            "servo_lead": lead, "servo_bandwidth_hz": bandwidth, "servo_damping_ratio": zeta}


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller node (and ``zmp_analysis design/simulate``) needs."""

    robot: RobotParameters
    weights: LqWeights
    control_rate_hz: float
    design: str
    joint_names: tuple[str, str]
    acceleration_limits: tuple[float, float]
    support_interval: tuple[float, float]
    state_timeout: float
    reference_margin: float
    safe_mode_damping: float
    loop_mode: str
    diagnostics_rate_hz: float
    resume_blend_time: float = 0.2
    balance_mode: str = "lq"
    mpc: MpcOptions = field(default_factory=MpcOptions)
    zmp_source: str = "point"
    wrench: WrenchInput = field(default_factory=WrenchInput)
    frame_id: str = "base_footprint"
    planes: tuple[str, ...] = (SAGITTAL,)
    lateral: ControllerConfig | None = None
    """With planes [sagittal, lateral]: the lateral plane's configuration, its own robot,
    weights, joints, limits and support interval, in the lateral model's coordinate
    p = LATERAL_ZMP_SIGN * y (so ``lateral.support_interval`` is the y interval mirrored)."""

    def plane_configs(self) -> tuple[tuple[str, ControllerConfig], ...]:
        """(plane, its configuration) for each balanced plane, in command order."""
        if self.lateral is None:
            return ((SAGITTAL, self),)
        return ((SAGITTAL, self), (LATERAL, self.lateral))
    command_interface: str = "acceleration"
    interface_limits: Any = None
    setpoint_leak_time_constant: float = 1.0
    setpoint_resync_error: float = 0.05
    servo_lead: bool = True
    servo_bandwidth_hz: tuple[float, float] = (20.0, 20.0)
    servo_damping_ratio: float = 0.7

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> ControllerConfig:
        v = _values(CONTROLLER, values)
        planes = _planes(v)
        config = cls._plane_from(v)
        if LATERAL not in planes:
            return config
        if config.balance_mode == "mpc":
            raise ParameterError("balance_mode", "mpc",
                                 "needs planes [sagittal]: the support MPC constrains the "
                                 "sagittal ZMP only so far (docs/planes.md)")
        if config.command_interface != "acceleration":
            raise ParameterError("command_interface", config.command_interface,
                                 "needs planes [sagittal]: velocity and position setpoints "
                                 "of the lateral plane are not done yet (docs/planes.md)")
        lateral = _lateral(cls._plane_from, v)
        lateral = replace(lateral, support_interval=_mirrored(lateral.support_interval))
        _distinct_joints((config, lateral))
        return replace(config, planes=planes, lateral=lateral)

    @classmethod
    def _plane_from(cls, v: Mapping[str, Any]) -> ControllerConfig:
        get = v.__getitem__
        support = _interval("support_interval", get("support_interval"))
        margin = _non_negative("reference_margin", get("reference_margin"))
        if support[0] + margin >= support[1] - margin:
            raise ParameterError("reference_margin", margin,
                                 "must leave a non-empty interval inside support_interval")
        mode = _choice(v, "balance_mode")
        if mode == "mpc" and v["design"] != "discrete":
            raise ParameterError("balance_mode", mode,
                                 f"needs design: discrete (the MPC predicts with the sampled "
                                 f"design), got design {v['design']!r}")
        return cls(
            robot=robot_from(v),
            weights=weights_from(v),
            control_rate_hz=_rate("control_rate_hz", get("control_rate_hz")),
            design=_choice(v, "design"),
            joint_names=_joint_names(v),
            acceleration_limits=_limits("acceleration_limits", get("acceleration_limits")),
            support_interval=support,
            state_timeout=_positive("state_timeout", get("state_timeout")),
            reference_margin=margin,
            safe_mode_damping=_non_negative("safe_mode_damping", get("safe_mode_damping")),
            loop_mode=_choice(v, "loop_mode"),
            diagnostics_rate_hz=_rate("diagnostics_rate_hz", get("diagnostics_rate_hz")),
            resume_blend_time=_non_negative("resume_blend_time", get("resume_blend_time")),
            balance_mode=mode,
            mpc=MpcOptions.from_parameters(v, support, margin if mode == "mpc" else None),
            zmp_source=_choice(v, "zmp_source"),
            wrench=WrenchInput.from_parameters(v),
            frame_id=_frame_id(v),
            **_interface_options(v),
        )


@dataclass(frozen=True)
class MujocoOptions:
    """What engine 'mujoco' needs beyond the robot: ``model_file`` (MJCF or URDF; "" generates
    the model from ``robot.*``), the ``sole`` geom or site, per-joint ``torque_limits`` [N·m]
    and the sole-floor ``friction`` coefficient."""

    model_file: str = ""
    sole: str = "sole"
    torque_limits: tuple[float, float] = (500.0, 300.0)
    friction: float = 1.0

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> MujocoOptions:
        model_file = values["mujoco.model_file"]
        if not isinstance(model_file, str):
            raise ParameterError("mujoco.model_file", model_file, "must be a path (a string)")
        if model_file and not Path(model_file).is_file():
            raise ParameterError("mujoco.model_file", model_file, "no such file")
        if model_file and not model_file.lower().endswith((".xml", ".mjcf", ".urdf")):
            raise ParameterError("mujoco.model_file", model_file,
                                 "must be an MJCF (.xml) or URDF (.urdf) file")
        sole = values["mujoco.sole"]
        if not isinstance(sole, str) or not sole:
            raise ParameterError("mujoco.sole", sole, "must be a non-empty geom or site name")
        return cls(model_file=model_file, sole=sole,
                   torque_limits=_limits("mujoco.torque_limits", values["mujoco.torque_limits"]),
                   friction=_positive("mujoco.friction", values["mujoco.friction"]))


def _gains(name: str, value: Any) -> tuple[float, float]:
    gains = _finite_vector(name, value, 2)
    if np.any(gains < 0.0):
        raise ParameterError(name, value, "every gain must be >= 0 (0: from servo.bandwidth_hz)")
    return float(gains[0]), float(gains[1])


def _plant_servo(v: Mapping[str, Any]) -> Any:
    """The simulated drives (a :class:`~zmp_balance.plants.servo.ServoConfig`)."""
    from zmp_balance.plants.servo import ServoConfig  # imports this module

    bandwidth, zeta = _servo_options(v)
    period = _non_negative("servo.interpolation_period", v["servo.interpolation_period"])
    return ServoConfig(_choice(v, "command_interface"), bandwidth, zeta,
                       _choice(v, "servo.interpolation"), interpolation_period=period)


@dataclass(frozen=True)
class PlantConfig:
    """The plant simulator's parameters."""

    robot: RobotParameters
    joint_names: tuple[str, str]
    physics_rate_hz: float
    publish_rate_hz: float
    zmp_model: str
    initial_state: tuple[float, float, float, float]
    acceleration_limits: tuple[float, float]
    joint_position_limits: tuple[float, float, float, float]
    command_timeout: float
    support_interval: tuple[float, float]
    frame_id: str
    noise_seed: int
    joint_position_std: float
    joint_velocity_std: float
    zmp_std: float
    timeout_damping: float = 4.0
    push_impulse: tuple[float, float] = (0.2, 0.0)
    engine: str = "point_mass"
    mujoco: MujocoOptions = field(default_factory=MujocoOptions)
    wrench_frame_id: str = "foot_ft"
    tipping: bool = False
    planes: tuple[str, ...] = (SAGITTAL,)
    lateral: PlantConfig | None = None
    """With planes [sagittal, lateral]: the lateral plant (second two-mass plant on the roll
    joints), in the lateral model's coordinate p = LATERAL_ZMP_SIGN * y (docs/planes.md)."""
    command_interface: str = "acceleration"
    servo: Any = None
    mujoco_servo_kp: tuple[float, float] = (0.0, 0.0)
    mujoco_servo_kd: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> PlantConfig:
        v = _values(PLANT, values)
        planes = _planes(v)
        config = cls._plane_from(v)
        if LATERAL not in planes:
            return config
        if config.tipping or config.command_interface != "acceleration" or (
                config.engine == "mujoco" and config.mujoco.model_file):
            raise ParameterError("planes", list(planes),
                                 "[sagittal, lateral] needs command_interface acceleration, "
                                 "engine point_mass without point_mass.tipping or engine "
                                 "mujoco without mujoco.model_file, so far (docs/planes.md)")
        lateral = _lateral(cls._plane_from, v)
        if config.engine == "mujoco":  # one 3-D robot: one set of bodies for both planes
            for name in ("m1", "m2", "l1", "l2"):
                if getattr(lateral.robot, name) != getattr(config.robot, name):
                    raise ParameterError(f"lateral.robot.{name}", getattr(lateral.robot, name),
                                         f"must equal robot.{name} "
                                         f"({getattr(config.robot, name)!r}) with engine mujoco "
                                         "(one robot, docs/mujoco.md)")
        # Its own noise stream (the same seed would repeat the sagittal plane's noise).
        lateral = replace(lateral, support_interval=_mirrored(lateral.support_interval),
                          noise_seed=lateral.noise_seed + 1)
        _distinct_joints((config, lateral))
        return replace(config, planes=planes, lateral=lateral)

    @classmethod
    def _plane_from(cls, v: Mapping[str, Any]) -> PlantConfig:
        limits = _finite_vector("joint_position_limits", v["joint_position_limits"], 4)
        if not (limits[0] < limits[1] and limits[2] < limits[3]):
            raise ParameterError("joint_position_limits", v["joint_position_limits"],
                                 "must be [theta1_min, theta1_max, theta2_min, theta2_max] with "
                                 "min < max")
        initial = _finite_vector("initial_state", v["initial_state"], 4)
        if not (limits[0] <= initial[0] <= limits[1] and limits[2] <= initial[1] <= limits[3]):
            raise ParameterError("initial_state", v["initial_state"],
                                 "angles must lie within joint_position_limits")
        seed = v["noise.seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ParameterError("noise.seed", seed, "must be an integer >= 0")
        frame = v["frame_id"]
        if not isinstance(frame, str) or not frame:
            raise ParameterError("frame_id", frame, "must be a non-empty string")
        wrench_frame = v["wrench_frame_id"]
        if not isinstance(wrench_frame, str) or not wrench_frame:
            raise ParameterError("wrench_frame_id", wrench_frame, "must be a non-empty string")
        return cls(
            robot=robot_from(v),
            joint_names=_joint_names(v),
            physics_rate_hz=_rate("physics_rate_hz", v["physics_rate_hz"]),
            publish_rate_hz=_rate("publish_rate_hz", v["publish_rate_hz"]),
            zmp_model=_choice(v, "zmp_model"),
            initial_state=tuple(float(x) for x in initial),  # type: ignore[arg-type]
            acceleration_limits=_limits("acceleration_limits", v["acceleration_limits"]),
            joint_position_limits=tuple(float(x) for x in limits),  # type: ignore[arg-type]
            command_timeout=_positive("command_timeout", v["command_timeout"]),
            support_interval=_interval("support_interval", v["support_interval"]),
            frame_id=frame,
            noise_seed=seed,
            joint_position_std=_non_negative("noise.joint_position_std",
                                             v["noise.joint_position_std"]),
            joint_velocity_std=_non_negative("noise.joint_velocity_std",
                                             v["noise.joint_velocity_std"]),
            zmp_std=_non_negative("noise.zmp_std", v["noise.zmp_std"]),
            timeout_damping=_non_negative("timeout_damping", v["timeout_damping"]),
            push_impulse=tuple(float(x) for x in _finite_vector(  # type: ignore[arg-type]
                "push.impulse", v["push.impulse"], 2)),
            engine=_choice(v, "engine"),
            mujoco=MujocoOptions.from_parameters(v),
            wrench_frame_id=wrench_frame,
            tipping=_tipping(v),
            command_interface=_choice(v, "command_interface"),
            servo=_plant_servo(v),
            mujoco_servo_kp=_gains("mujoco.servo_kp", v["mujoco.servo_kp"]),
            mujoco_servo_kd=_gains("mujoco.servo_kd", v["mujoco.servo_kd"]),
        )


def _tipping(values: Mapping[str, Any]) -> bool:
    tipping = values["point_mass.tipping"]
    if not isinstance(tipping, bool):
        raise ParameterError("point_mass.tipping", tipping, "must be true or false")
    if tipping and values["engine"] != "point_mass":
        raise ParameterError("point_mass.tipping", tipping,
                             f"applies to engine point_mass only (engine {values['engine']!r} "
                             f"tips by its own physics)")
    if tipping and values["zmp_model"] != "nonlinear":
        raise ParameterError("point_mass.tipping", tipping,
                             "needs zmp_model nonlinear (the tipping foot's ZMP is the point "
                             "masses' nonlinear one)")
    return tipping


@dataclass(frozen=True)
class SetpointConfig:
    """The setpoint publisher's parameters."""

    profile: str
    value: float
    amplitude: float
    offset: float
    period: float
    step_time: float
    rate_hz: float
    frame_id: str
    support_interval: tuple[float, float]

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> SetpointConfig:
        v = _values(SETPOINT, values)
        frame = v["frame_id"]
        if not isinstance(frame, str) or not frame:
            raise ParameterError("frame_id", frame, "must be a non-empty string")
        return cls(
            profile=_choice(v, "profile"),
            value=_finite("value", v["value"]),
            amplitude=_finite("amplitude", v["amplitude"]),
            offset=_finite("offset", v["offset"]),
            period=_positive("period", v["period"]),
            step_time=_non_negative("step_time", v["step_time"]),
            rate_hz=_rate("rate_hz", v["rate_hz"]),
            frame_id=frame,
            support_interval=_interval("support_interval", v["support_interval"]),
        )


# --------------------------------------------------------------------------------------------
# ROS 2 parameter YAML, read without ROS


def _flatten(prefix: str, tree: Mapping[str, Any], out: dict[str, Any]) -> None:
    for key, value in tree.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            _flatten(name, value, out)
        else:
            out[name] = value


def _section_matches(section: str, node: str) -> bool:
    """Whether a YAML top-level key selects ``node`` (rcl's rules, for an un-namespaced node)."""
    key = section.strip()
    return key in ("/**", node, f"/{node}", f"/**/{node}")


def load_parameter_file(path: str | Path, node: str = CONTROLLER) -> dict[str, Any]:
    """Flat ``{name: value}`` that a ROS 2 parameter file gives ``node``.

    Sections ``/**`` and ``node`` (also ``/node``, ``/**/node``) are merged, specific over
    general. Every key of every section must be in :data:`SCHEMA`. Raises FileNotFoundError,
    ParameterError (unknown key, bad layout) with one-line messages.
    """
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"parameter file '{path}' does not exist")
    try:
        document = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise ParameterError(str(path), "...", f"is not valid YAML{where}") from None
    if not isinstance(document, Mapping):
        raise ParameterError(str(path), type(document).__name__,
                             "must map node names to {ros__parameters: ...}")
    merged: dict[str, Any] = {}
    general: dict[str, Any] = {}
    for section, body in document.items():
        if not isinstance(body, Mapping) or "ros__parameters" not in body:
            raise ParameterError(str(section), "...", "section must contain 'ros__parameters'")
        flat: dict[str, Any] = {}
        params = body["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise ParameterError(f"{section}.ros__parameters", params, "must be a mapping")
        _flatten("", params, flat)
        check_known(flat)
        if str(section).strip() == "/**":
            general.update(flat)
        elif _section_matches(str(section), node):
            merged.update(flat)
    return {**general, **merged}


def defaults(node: str) -> dict[str, Any]:
    """Default ``{name: value}`` for ``node``."""
    return {spec.name: spec.default for spec in specs_for(node)}



def markdown_table() -> str:
    """The README's parameter table, generated from :data:`SCHEMA` (a test keeps them equal)."""
    order = (CONTROLLER, PLANT, SETPOINT)
    lines = ["| parameter | default | nodes | description |", "| --- | --- | --- | --- |"]
    for spec in SCHEMA:
        default = spec.default
        if isinstance(default, bool):
            shown = str(default).lower()
        elif isinstance(default, list | tuple):
            shown = "[" + ", ".join(str(x) for x in default) + "]"
        else:
            shown = str(default)
        nodes = ", ".join(n for n in order if n in spec.nodes)
        description = spec.description.replace("|", "\\|")
        if spec.choices:
            description += f" (one of: {', '.join(spec.choices)})"
        if spec.max_value is not None:
            description += f" (at most {spec.max_value:g})"
        lines.append(f"| `{spec.name}` | `{shown}` | {nodes} | {description} |")
    return "\n".join(lines)


def update_readme(path: str | Path) -> bool:
    """Rewrite the generated parameter table of the README at ``path``; True if it changed."""
    path = Path(path)
    text = path.read_text()
    start = text.index("<!-- parameter table")
    start = text.index("\n", start) + 1
    end = text.index("<!-- end parameter table -->")
    new = text[:start] + markdown_table() + "\n" + text[end:]
    path.write_text(new)
    return new != text


if __name__ == "__main__":
    import sys

    if sys.argv[1:2] == ["--update-readme"]:  # python -m zmp_balance.params --update-readme
        update_readme(sys.argv[2] if len(sys.argv) > 2 else "README.md")
    else:
        print(markdown_table())
