"""The parameters of each node as the core's typed options: every rule, checked once.

:func:`controller_config`, :func:`plant_config` and :func:`setpoint_config` take a flat
``{name: value}`` (a node's parameters, a parameter file's, a test's overrides), overlay it on
the schema's defaults (:func:`~zmp_balance.config.schema.node_values`: an unknown name is an
error) and return the options the core is built from. A value that breaks a rule raises
:class:`~zmp_balance.errors.ParameterError`, one line naming the parameter (with its
``lateral.`` prefix for the lateral plane), the value and the rule.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from zmp_balance.config.schema import (
    CONTROLLER,
    LATERAL_PREFIX,
    MAX_WRENCH_SENSORS,
    MPC_MAX_BLOCKS,
    MPC_REFERENCE_GAP,
    PLANE_CHOICES,
    PLANT,
    SCHEMA_BY_NAME,
    SETPOINT,
    node_values,
)
from zmp_balance.control.design import LqWeights, parse_weight_matrix
from zmp_balance.control.joints import JointGroup, PlaneJoints
from zmp_balance.control.model import PLANE_AXES, SAGITTAL, RobotParameters
from zmp_balance.control.options import (
    ControllerConfig,
    MpcOptions,
    OutputOptions,
    PlaneConfig,
    Posture,
    SupervisorOptions,
    WrenchInput,
    WrenchSensor,
)
from zmp_balance.control.reference import SetpointConfig
from zmp_balance.errors import (
    ParameterError,
    finite,
    finite_vector,
    non_negative,
    positive,
)
from zmp_balance.plants.options import (
    DriveOptions,
    MujocoOptions,
    NoiseOptions,
    PlantConfig,
    PlantPlane,
)

__all__ = ["controller_config", "markers_rate", "plane_prefix", "plant_config", "setpoint_config"]


# --------------------------------------------------------------------------------------------
# One value


def rate(values: Mapping[str, Any], name: str) -> float:
    """A rate [Hz] > 0 and within its spec's ceiling (with the reason)."""
    number = positive(name, values[name], " (a rate in Hz)")
    spec = SCHEMA_BY_NAME[name]
    if spec.max_value is not None and number > spec.max_value:
        raise ParameterError(name, values[name],
                             f"must be <= {spec.max_value:g} Hz: {spec.max_reason}")
    return number


def markers_rate(values: Mapping[str, Any]) -> float:
    """``markers_rate_hz``: 0 (no markers) or a rate within its ceiling."""
    number = non_negative("markers_rate_hz", values["markers_rate_hz"], " (a rate in Hz; 0: off)")
    return rate(values, "markers_rate_hz") if number > 0.0 else 0.0


def at_most(values: Mapping[str, Any], name: str, number: float) -> float:
    """``number`` (``name``'s parsed value), within its spec's ceiling (with the reason)."""
    spec = SCHEMA_BY_NAME[name]
    if spec.max_value is not None and number > spec.max_value:
        raise ParameterError(name, values[name], f"must be <= {spec.max_value:g}: "
                                                 f"{spec.max_reason}")
    return number


def choice(values: Mapping[str, Any], name: str) -> str:
    """One of the spec's choices."""
    value = values[name]
    spec = SCHEMA_BY_NAME[name]
    if not isinstance(value, str) or value not in spec.choices:
        raise ParameterError(name, value, f"must be one of {', '.join(spec.choices)}")
    return value


def flag(values: Mapping[str, Any], name: str) -> bool:
    value = values[name]
    if not isinstance(value, bool):
        raise ParameterError(name, value, "must be true or false")
    return value


def interval(name: str, value: Any) -> tuple[float, float]:
    low, high = finite_vector(name, value, 2)
    if not low < high:
        raise ParameterError(name, value, "must be [low, high] with low < high")
    return float(low), float(high)


def limits(name: str, value: Any) -> tuple[float, float]:
    """Two limits > 0 (per model joint)."""
    array = finite_vector(name, value, 2)
    if np.any(array <= 0.0):
        raise ParameterError(name, value, "every limit must be > 0")
    return float(array[0]), float(array[1])


def ranges(name: str, value: Any) -> tuple[float, float, float, float]:
    """[θ1_min, θ1_max, θ2_min, θ2_max] with min < max."""
    array = finite_vector(name, value, 4)
    if not (array[0] < array[1] and array[2] < array[3]):
        raise ParameterError(name, value, "must be [theta1_min, theta1_max, theta2_min, "
                                          "theta2_max] with min < max")
    return tuple(float(x) for x in array)  # type: ignore[return-value]


def frame_name(values: Mapping[str, Any], name: str) -> str:
    """A TF frame name: a non-empty string."""
    frame = values[name]
    if not isinstance(frame, str) or not frame:
        raise ParameterError(name, frame, "must be a non-empty string")
    return frame


def count(values: Mapping[str, Any], name: str) -> int:
    """An integer >= 0."""
    value = values[name]
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ParameterError(name, value, "must be an integer >= 0")
    return value


def plane_prefix(plane: str) -> str:
    """The prefix of a plane's own parameters: '' (sagittal) or 'lateral.'."""
    return "" if plane == SAGITTAL else LATERAL_PREFIX


def planes(values: Mapping[str, Any]) -> tuple[str, ...]:
    value = values["planes"]
    if not isinstance(value, list | tuple) or tuple(value) not in PLANE_CHOICES:
        raise ParameterError("planes", value, "must be [sagittal] or [sagittal, lateral]")
    return tuple(value)


def plane_interval(values: Mapping[str, Any], plane: str) -> tuple[float, float]:
    """The plane's support interval in its ZMP coordinate p = sign · (x or y): the lateral
    plane's y interval mirrored."""
    name = plane_prefix(plane) + "support_interval"
    low, high = interval(name, values[name])
    sign = PLANE_AXES[plane][1]
    a, b = sign * low, sign * high
    return (a, b) if a < b else (b, a)


# --------------------------------------------------------------------------------------------
# A plane


def robot(values: Mapping[str, Any], plane: str = SAGITTAL) -> RobotParameters:
    """The plane's two-mass robot (its own m1, m2, l1, l2; the robot's g)."""
    prefix = plane_prefix(plane)
    try:
        result = RobotParameters(*(values[f"{prefix}robot.{k}"] for k in ("m1", "m2", "l1", "l2")),
                                 values["robot.g"])
    except ParameterError as error:
        name = error.name if error.name == "robot.g" else prefix + error.name
        raise ParameterError(name, error.value, error.rule) from None
    allow = flag(values, "allow_l2_zero")
    if result.l2 == 0.0 and not allow:
        raise ParameterError(
            f"{prefix}robot.l2", result.l2,
            "must be > 0: l2 = 0 collapses the model to the one-mass pendulum, whose ZMP has a "
            "right-half-plane zero (undershoot, waterbed); set allow_l2_zero: true to accept it")
    return result


def weights(values: Mapping[str, Any], plane: str = SAGITTAL) -> LqWeights:
    prefix = plane_prefix(plane)
    return LqWeights(
        W=non_negative(f"{prefix}weights.W", values[f"{prefix}weights.W"]),
        Q_tilde=parse_weight_matrix(f"{prefix}weights.Q_tilde", values[f"{prefix}weights.Q_tilde"],
                                    6),
        R_tilde=parse_weight_matrix(f"{prefix}weights.R_tilde", values[f"{prefix}weights.R_tilde"],
                                    2),
    )


def plane_joints(values: Mapping[str, Any], plane: str = SAGITTAL) -> PlaneJoints:
    """joint_names split into the θ1 and θ2 groups (joint_groups), with their signs and
    offsets (control/joints.py)."""
    prefix = plane_prefix(plane)
    names = values[f"{prefix}joint_names"]
    key = f"{prefix}joint_names"
    if (not isinstance(names, list | tuple) or len(names) < 2
            or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names)):
        raise ParameterError(key, names, "must be at least two distinct non-empty names (the "
                                         "theta1 group, then the theta2 group)")
    groups = values[f"{prefix}joint_groups"]
    if (not isinstance(groups, list | tuple) or len(groups) != 2
            or not all(isinstance(g, int) and not isinstance(g, bool) and g >= 1 for g in groups)
            or sum(groups) != len(names)):
        raise ParameterError(f"{prefix}joint_groups", groups,
                             f"must be two integers >= 1 [n1, n2] that add up to the "
                             f"{len(names)} joint_names entries")
    signs = finite_vector(f"{prefix}joint_signs", values[f"{prefix}joint_signs"])
    if signs.size != len(names) or not np.all(np.abs(signs) == 1.0):
        raise ParameterError(f"{prefix}joint_signs", values[f"{prefix}joint_signs"],
                             f"must be {len(names)} values, each +1 or -1, one per joint_names "
                             f"entry")
    offsets = finite_vector(f"{prefix}joint_offsets", values[f"{prefix}joint_offsets"])
    if offsets.size != len(names) or np.any(np.abs(offsets) > math.pi):
        raise ParameterError(f"{prefix}joint_offsets", values[f"{prefix}joint_offsets"],
                             f"must be {len(names)} angles in [-pi, pi] rad, one per "
                             f"joint_names entry")
    n1 = groups[0]
    return PlaneJoints(
        JointGroup(tuple(names[:n1]), tuple(float(s) for s in signs[:n1]),
                   tuple(float(o) for o in offsets[:n1])),
        JointGroup(tuple(names[n1:]), tuple(float(s) for s in signs[n1:]),
                   tuple(float(o) for o in offsets[n1:])))


def _distinct(joints: Sequence[PlaneJoints]) -> None:
    seen = [name for plane in joints for name in plane.names]
    if len(set(seen)) != len(seen):
        raise ParameterError("lateral.joint_names", list(joints[-1].names),
                             f"must differ from joint_names {list(joints[0].names)}")


def _plane(values: Mapping[str, Any], plane: str, reference_margin: float) -> PlaneConfig:
    prefix = plane_prefix(plane)
    support = plane_interval(values, plane)
    if support[0] + reference_margin >= support[1] - reference_margin:
        raise ParameterError("reference_margin", reference_margin,
                             f"must leave a non-empty interval inside {prefix}support_interval")
    bounds = finite_vector(f"{prefix}mpc.joint_bounds", values[f"{prefix}mpc.joint_bounds"], 4)
    if not (bounds[0] < 0.0 < bounds[1] and bounds[2] < 0.0 < bounds[3]):
        raise ParameterError(f"{prefix}mpc.joint_bounds", values[f"{prefix}mpc.joint_bounds"],
                             "must be [theta1_min, theta1_max, theta2_min, theta2_max] with "
                             "min < 0 < max (upright must be inside)")
    return PlaneConfig(
        name=plane,
        robot=robot(values, plane),
        weights=weights(values, plane),
        joints=plane_joints(values, plane),
        acceleration_limits=limits(f"{prefix}acceleration_limits",
                                   values[f"{prefix}acceleration_limits"]),
        velocity_limits=limits(f"{prefix}velocity_limits", values[f"{prefix}velocity_limits"]),
        position_limits=ranges(f"{prefix}joint_position_limits",
                               values[f"{prefix}joint_position_limits"]),
        support_interval=support,
        mpc_joint_bounds=tuple(float(b) for b in bounds),  # type: ignore[arg-type]
    )


# --------------------------------------------------------------------------------------------
# The controller

_TOPIC_NAME = re.compile(r"^(~/|/)?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


def wrench_input(values: Mapping[str, Any]) -> WrenchInput:
    """The ``wrench.*`` parameters: one or two sensors and the contact threshold [N]."""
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
    xy = finite_vector("wrench.positions", positions, 2 * n)
    heights = finite_vector("wrench.heights", values["wrench.heights"])
    if heights.size != n:
        raise ParameterError("wrench.heights", values["wrench.heights"],
                             f"must be {n} number(s), one per wrench.topics entry")
    if np.any(heights < 0.0):
        raise ParameterError("wrench.heights", values["wrench.heights"],
                             "must be >= 0 (the sensor sits above its sole) [m]")
    sensors = tuple(WrenchSensor(topics[i], frames[i], (float(xy[2 * i]), float(xy[2 * i + 1])),
                                 float(heights[i])) for i in range(n))
    return WrenchInput(sensors=sensors, min_normal_force=non_negative(
        "wrench.min_normal_force", values["wrench.min_normal_force"], " (a force in N)"))


def mpc_options(values: Mapping[str, Any], supports: Sequence[tuple[float, float]],
                reference_margin: float | None) -> MpcOptions:
    """``mpc.*``; ``reference_margin`` (with balance_mode mpc): the margin must stay at least
    MPC_REFERENCE_GAP below it."""
    margin = non_negative("mpc.zmp_margin", values["mpc.zmp_margin"], " (a length in m)")
    for support in supports:
        if support[0] + margin >= support[1] - margin:
            raise ParameterError("mpc.zmp_margin", margin,
                                 f"must leave a non-empty interval inside the support interval "
                                 f"{list(support)}")
    if reference_margin is not None and margin > reference_margin - MPC_REFERENCE_GAP + 1e-12:
        raise ParameterError("mpc.zmp_margin", margin,
                             f"must be <= reference_margin - {MPC_REFERENCE_GAP:g} m = "
                             f"{reference_margin - MPC_REFERENCE_GAP:g} m: a reference "
                             f"clamped onto the MPC's ZMP bound winds the integrator up "
                             f"against it")
    horizon = positive("mpc.horizon", values["mpc.horizon"], " (a time in s)")
    spec = SCHEMA_BY_NAME["mpc.horizon"]
    if horizon > spec.max_value:  # type: ignore[operator]
        raise ParameterError("mpc.horizon", horizon,
                             f"must be <= {spec.max_value:g} s: {spec.max_reason}")
    blocks = finite_vector("mpc.blocks", values["mpc.blocks"])
    if not 1 <= blocks.size <= MPC_MAX_BLOCKS:
        raise ParameterError("mpc.blocks", values["mpc.blocks"],
                             f"must have 1 to {MPC_MAX_BLOCKS} durations, got {blocks.size}")
    if np.any(blocks <= 0.0):
        raise ParameterError("mpc.blocks", values["mpc.blocks"], "every duration must be > 0 s")
    if float(blocks.sum()) > horizon + 1e-9:
        raise ParameterError("mpc.blocks", values["mpc.blocks"],
                             f"must sum to at most mpc.horizon = {horizon:g} s, got "
                             f"{float(blocks.sum()):g} s")
    budget = positive("mpc.time_budget", values["mpc.time_budget"],
                      " (a fraction of the control period)")
    if budget > 1.0:
        raise ParameterError("mpc.time_budget", budget,
                             "must be <= 1: a fraction of the control period")
    return MpcOptions(zmp_margin=margin, horizon=horizon,
                      blocks=tuple(float(b) for b in blocks), time_budget=budget,
                      slack_weight=positive("mpc.slack_weight", values["mpc.slack_weight"]),
                      inject_failure_every=count(values, "mpc.inject_failure_every"))


def servo_options(values: Mapping[str, Any]) -> tuple[tuple[float, float], float]:
    """servo.bandwidth_hz (> 0 Hz per joint) and servo.damping_ratio (> 0)."""
    bandwidth = finite_vector("servo.bandwidth_hz", values["servo.bandwidth_hz"], 2)
    if np.any(bandwidth <= 0.0):
        raise ParameterError("servo.bandwidth_hz", values["servo.bandwidth_hz"],
                             "every bandwidth must be > 0 Hz")
    return ((float(bandwidth[0]), float(bandwidth[1])),
            positive("servo.damping_ratio", values["servo.damping_ratio"]))


def output_options(values: Mapping[str, Any]) -> OutputOptions:
    tau = values["setpoint_leak_time_constant"]
    if isinstance(tau, bool) or not isinstance(tau, int | float) or not tau > 0.0:
        raise ParameterError("setpoint_leak_time_constant", tau, "must be > 0 s (.inf: no leak)")
    bandwidth, zeta = servo_options(values)
    return OutputOptions(interface=choice(values, "command_interface"),
                         leak_time_constant=float(tau),
                         resync_error=positive("setpoint_resync_error",
                                               values["setpoint_resync_error"]),
                         servo_lead=flag(values, "servo.lead"), bandwidth_hz=bandwidth,
                         damping_ratio=zeta)


def controller_config(values: Mapping[str, Any]) -> ControllerConfig:
    """The controller's options from its parameters (module docstring)."""
    v = node_values(CONTROLLER, values)
    names = planes(v)
    margin = non_negative("reference_margin", v["reference_margin"])
    plane_configs = tuple(_plane(v, name, margin) for name in names)
    _distinct([plane.joints for plane in plane_configs])
    mode = choice(v, "balance_mode")
    design = choice(v, "design")
    if mode == "mpc" and design != "discrete":
        raise ParameterError("balance_mode", mode,
                             f"needs design: discrete (the MPC predicts with the sampled "
                             f"design), got design {design!r}")
    mpc = mpc_options(v, [p.support_interval for p in plane_configs],
                      margin if mode == "mpc" else None)
    flag(v, "autostart")  # the node's own (nodes/controller.py): checked with the rest
    markers_rate(v)
    return ControllerConfig(
        planes=plane_configs,
        control_rate_hz=rate(v, "control_rate_hz"),
        design=design,
        loop_mode=choice(v, "loop_mode"),
        diagnostics_rate_hz=rate(v, "diagnostics_rate_hz"),
        supervisor=SupervisorOptions(
            state_timeout=positive("state_timeout", v["state_timeout"]),
            reference_margin=margin,
            safe_mode_damping=non_negative("safe_mode_damping", v["safe_mode_damping"]),
            resume_blend_time=non_negative("resume_blend_time", v["resume_blend_time"]),
            group_tolerance=positive("joint_group_tolerance", v["joint_group_tolerance"])),
        balance_mode=mode,
        mpc=mpc,
        zmp_source=choice(v, "zmp_source"),
        wrench=wrench_input(v),
        frame_id=frame_name(v, "frame_id"),
        output=output_options(v),
        support_polygon=support_polygon(v, len(names), margin,
                                        mpc.zmp_margin if mode == "mpc" else None),
        posture=posture(v, [name for plane in plane_configs for name in plane.joints.names]),
    )


def support_polygon(values: Mapping[str, Any], planes: int, reference_margin: float,
                    zmp_margin: Any) -> tuple[tuple[float, float], ...] | None:
    """``support_polygon``: None (empty), or >= 3 vertices (x, y), convex, counterclockwise,
    with room inside for the reference margin (and the MPC's)."""
    from zmp_balance.control.support import SupportPolygon

    value = values["support_polygon"]
    if isinstance(value, list | tuple) and len(value) == 0:
        return None
    flat = finite_vector("support_polygon", value)
    if flat.size < 6 or flat.size % 2:
        raise ParameterError("support_polygon", value, "must be [x1, y1, x2, y2, ...]: at least "
                                                       "3 vertices (x, y), or empty")
    vertices = tuple((float(flat[2 * k]), float(flat[2 * k + 1])) for k in range(flat.size // 2))
    for margin in (reference_margin, zmp_margin):
        if margin is None:
            continue
        try:
            SupportPolygon(vertices, float(margin))
        except ValueError as error:
            raise ParameterError("support_polygon", value, str(error)) from None
    # One plane bounds only x, by support_interval: the polygon (a fact about the feet, as
    # zmp_analysis fit prints it) is checked but not used.
    return vertices if planes > 1 else None


def posture(values: Mapping[str, Any], grouped: Sequence[str]) -> Posture:
    """``posture.joint_names`` (distinct, in no joint group) and ``posture.positions``."""
    names = values["posture.joint_names"]
    if (not isinstance(names, list | tuple)
            or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names)):
        raise ParameterError("posture.joint_names", names, "must be distinct non-empty names")
    clash = sorted(set(names) & set(grouped))
    if clash:
        raise ParameterError("posture.joint_names", list(names),
                             f"must not name joints of the joint groups ({clash})")
    positions = values["posture.positions"]
    array = finite_vector("posture.positions", positions) if len(positions) else np.zeros(0)
    if array.size != len(names) or np.any(np.abs(array) > math.pi):
        raise ParameterError("posture.positions", positions,
                             f"must be {len(names)} angles in [-pi, pi] rad, one per "
                             f"posture.joint_names entry")
    return Posture(tuple(names), tuple(float(q) for q in array))


# --------------------------------------------------------------------------------------------
# The plant simulator


def mujoco_options(values: Mapping[str, Any]) -> MujocoOptions:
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
    return MujocoOptions(model_file=model_file, sole=sole,
                         torque_limits=limits("mujoco.torque_limits",
                                              values["mujoco.torque_limits"]),
                         friction=positive("mujoco.friction", values["mujoco.friction"]),
                         servo_kp=_gains("mujoco.servo_kp", values["mujoco.servo_kp"]),
                         servo_kd=_gains("mujoco.servo_kd", values["mujoco.servo_kd"]),
                         computed_torque=choice(values, "mujoco.computed_torque"))


def _gains(name: str, value: Any) -> tuple[float, float]:
    gains = finite_vector(name, value, 2)
    if np.any(gains < 0.0):
        raise ParameterError(name, value, "every gain must be >= 0 (0: from servo.bandwidth_hz)")
    return float(gains[0]), float(gains[1])


def _tipping(values: Mapping[str, Any]) -> bool:
    tipping = flag(values, "point_mass.tipping")
    if tipping and values["engine"] != "point_mass":
        raise ParameterError("point_mass.tipping", tipping,
                             f"applies to engine point_mass only (engine {values['engine']!r} "
                             f"tips by its own physics)")
    if tipping and values["zmp_model"] != "nonlinear":
        raise ParameterError("point_mass.tipping", tipping,
                             "needs zmp_model nonlinear (the tipping foot's ZMP is the point "
                             "masses' nonlinear one)")
    return tipping


def _plant_plane(v: Mapping[str, Any], plane: str) -> PlantPlane:
    prefix = plane_prefix(plane)
    position = ranges(f"{prefix}joint_position_limits", v[f"{prefix}joint_position_limits"])
    initial = finite_vector(f"{prefix}initial_state", v[f"{prefix}initial_state"], 4)
    if not (position[0] <= initial[0] <= position[1] and position[2] <= initial[1] <= position[3]):
        raise ParameterError(f"{prefix}initial_state", v[f"{prefix}initial_state"],
                             "angles must lie within joint_position_limits")
    return PlantPlane(
        name=plane,
        robot=robot(v, plane),
        joints=plane_joints(v, plane),
        initial_state=tuple(float(x) for x in initial),  # type: ignore[arg-type]
        acceleration_limits=limits(f"{prefix}acceleration_limits",
                                   v[f"{prefix}acceleration_limits"]),
        position_limits=position,
        support_interval=plane_interval(v, plane),
        push_impulse=tuple(float(x) for x in finite_vector(  # type: ignore[arg-type]
            f"{prefix}push.impulse", v[f"{prefix}push.impulse"], 2)),
    )


def plant_config(values: Mapping[str, Any]) -> PlantConfig:
    """The plant simulator's options from its parameters (module docstring)."""
    v = node_values(PLANT, values)
    names = planes(v)
    plane_configs = tuple(_plant_plane(v, name) for name in names)
    _distinct([plane.joints for plane in plane_configs])
    engine = choice(v, "engine")
    mujoco = mujoco_options(v)
    if engine == "mujoco" and len(plane_configs) > 1 and not mujoco.model_file:
        # The generated robot is one 3-D robot: one set of bodies for both planes.
        sagittal, lateral = plane_configs
        for name in ("m1", "m2", "l1", "l2"):
            if getattr(lateral.robot, name) != getattr(sagittal.robot, name):
                raise ParameterError(f"lateral.robot.{name}", getattr(lateral.robot, name),
                                     f"must equal robot.{name} "
                                     f"({getattr(sagittal.robot, name)!r}) with engine mujoco "
                                     "and the generated model (one robot, docs/mujoco.md)")
    bandwidth, zeta = servo_options(v)
    return PlantConfig(
        planes=plane_configs,
        physics_rate_hz=rate(v, "physics_rate_hz"),
        publish_rate_hz=rate(v, "publish_rate_hz"),
        zmp_model=choice(v, "zmp_model"),
        command_timeout=positive("command_timeout", v["command_timeout"]),
        timeout_damping=non_negative("timeout_damping", v["timeout_damping"]),
        noise=NoiseOptions(
            seed=count(v, "noise.seed"),
            joint_position_std=non_negative("noise.joint_position_std",
                                            v["noise.joint_position_std"]),
            joint_velocity_std=non_negative("noise.joint_velocity_std",
                                            v["noise.joint_velocity_std"]),
            zmp_std=non_negative("noise.zmp_std", v["noise.zmp_std"])),
        engine=engine,
        tipping=_tipping(v),
        mujoco=mujoco,
        drive=DriveOptions(
            interface=choice(v, "command_interface"), bandwidth_hz=bandwidth,
            damping_ratio=zeta, interpolation=choice(v, "servo.interpolation"),
            interpolation_period=at_most(v, "servo.interpolation_period", non_negative(
                "servo.interpolation_period", v["servo.interpolation_period"])),
            max_interpolation_time=float(SCHEMA_BY_NAME["servo.interpolation_period"].max_value)),
        frame_id=frame_name(v, "frame_id"),
        wrench_frame_id=frame_name(v, "wrench_frame_id"),
    )


# --------------------------------------------------------------------------------------------
# The setpoint publisher


def setpoint_config(values: Mapping[str, Any]) -> SetpointConfig:
    v = node_values(SETPOINT, values)
    return SetpointConfig(
        profile=choice(v, "profile"),
        value=finite("value", v["value"]),
        amplitude=finite("amplitude", v["amplitude"]),
        offset=finite("offset", v["offset"]),
        period=positive("period", v["period"]),
        step_time=non_negative("step_time", v["step_time"]),
        rate_hz=rate(v, "rate_hz"),
        frame_id=frame_name(v, "frame_id"),
        support_interval=interval("support_interval", v["support_interval"]),
    )
