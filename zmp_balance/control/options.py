"""The controller core's typed options (ROS-free): what each part of it is built from.

These are plain values, checked where they are read: the configuration package
(``zmp_balance.config``) builds them from the parameters and owns every default and rule; the
core takes them as they are. A :class:`ControllerConfig` is the whole controller: one
:class:`PlaneConfig` per balanced plane (the sagittal plane first), and the options of the
parts that serve every plane (supervisor, command output, support MPC, ZMP input).
"""

from __future__ import annotations

from dataclasses import dataclass

from zmp_balance.control.design import LqWeights
from zmp_balance.control.joints import PlaneJoints
from zmp_balance.control.model import PLANE_AXES, SAGITTAL, RobotParameters

__all__ = [
    "ControllerConfig",
    "MpcOptions",
    "OutputOptions",
    "PlaneConfig",
    "Posture",
    "SupervisorOptions",
    "WrenchInput",
    "WrenchSensor",
]


@dataclass(frozen=True)
class PlaneConfig:
    """One balanced plane: the paper's two-mass servo on its own joints (docs/planes.md).

    ``name``: ``sagittal`` (ZMP x, pitch joints) or ``lateral`` (ZMP y, roll joints); the
    plane's ZMP coordinate is p = sign · (x, y)[axis] (``model.PLANE_AXES``: p = x, p = −y),
    and ``support_interval`` [m] is in p (the lateral plane's y interval mirrored).
    ``acceleration_limits`` [rad/s²] and ``velocity_limits`` [rad/s] per model joint
    [θ1, θ2], ``position_limits`` [θ1_min, θ1_max, θ2_min, θ2_max] [rad] of the model
    joints, ``mpc_joint_bounds`` the same form, kept by the support MPC's prediction.
    """

    name: str
    robot: RobotParameters
    weights: LqWeights
    joints: PlaneJoints
    acceleration_limits: tuple[float, float]
    velocity_limits: tuple[float, float]
    position_limits: tuple[float, float, float, float]
    support_interval: tuple[float, float]
    mpc_joint_bounds: tuple[float, float, float, float]

    @property
    def axis(self) -> int:
        """0: the plane's ZMP is x on the floor; 1: y."""
        return PLANE_AXES[self.name][0]

    @property
    def sign(self) -> float:
        """p = sign · (x, y)[axis]."""
        return PLANE_AXES[self.name][1]


@dataclass(frozen=True)
class SupervisorOptions:
    """The watchdog and input rules (control/supervisor.py): ``state_timeout`` [s],
    ``reference_margin`` [m] (references clamped to each support interval shrunk by it),
    ``safe_mode_damping`` [1/s], ``resume_blend_time`` [s], ``group_tolerance`` [rad] (the
    largest disagreement within a joint group before safe mode)."""

    state_timeout: float
    reference_margin: float
    safe_mode_damping: float
    resume_blend_time: float
    group_tolerance: float


@dataclass(frozen=True)
class OutputOptions:
    """The command output (control/command_output.py): ``interface`` acceleration | velocity |
    position; the setpoint integrator's ``leak_time_constant`` [s] and ``resync_error``
    [rad]; ``servo_lead`` with the drives' ``bandwidth_hz`` [ankle, waist] and
    ``damping_ratio``."""

    interface: str
    leak_time_constant: float
    resync_error: float
    servo_lead: bool
    bandwidth_hz: tuple[float, float]
    damping_ratio: float


@dataclass(frozen=True)
class MpcOptions:
    """``balance_mode: mpc`` (control/mpc.py, docs/support_constraints.md): ``zmp_margin`` [m],
    ``horizon`` [s], ``blocks`` [s], ``time_budget`` (a fraction of the control period),
    ``slack_weight`` [cost per m], ``inject_failure_every`` (a test hook, 0: off)."""

    zmp_margin: float
    horizon: float
    blocks: tuple[float, ...]
    time_budget: float
    slack_weight: float
    inject_failure_every: int


@dataclass(frozen=True)
class WrenchSensor:
    """One foot force/torque sensor (``zmp_source: wrench``): its topic, the frame_id its
    messages must carry, its origin (x, y) in ``frame_id`` [m] and its height above the sole
    [m] (control/wrench.py: FootWrench)."""

    topic: str
    frame_id: str
    position: tuple[float, float]
    height: float


@dataclass(frozen=True)
class WrenchInput:
    """One or two sensors and the contact threshold ``min_normal_force`` [N]."""

    sensors: tuple[WrenchSensor, ...]
    min_normal_force: float


@dataclass(frozen=True)
class Posture:
    """Robot joints in no group that are held at ``positions`` [rad] (knees, hip yaw, ...):
    commanded there with the position interface."""

    joint_names: tuple[str, ...]
    positions: tuple[float, ...]


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the controller node (and ``zmp_analysis design/simulate``) needs."""

    planes: tuple[PlaneConfig, ...]
    control_rate_hz: float
    design: str
    loop_mode: str
    diagnostics_rate_hz: float
    supervisor: SupervisorOptions
    balance_mode: str
    mpc: MpcOptions
    zmp_source: str
    wrench: WrenchInput
    frame_id: str
    output: OutputOptions
    support_polygon: tuple[tuple[float, float], ...] | None
    """The support polygon [(x, y), ...] [m] in frame_id (two planes), or None: each plane's
    support interval (the rectangle)."""
    posture: Posture

    @property
    def sagittal(self) -> PlaneConfig:
        """The first plane (always the sagittal one)."""
        assert self.planes[0].name == SAGITTAL
        return self.planes[0]

    @property
    def plane_names(self) -> tuple[str, ...]:
        return tuple(plane.name for plane in self.planes)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Every commanded robot joint, plane by plane, then the posture joints of a position
        command: the command's order."""
        names = tuple(name for plane in self.planes for name in plane.joints.names)
        if self.output.interface == "position":
            names += self.posture.joint_names
        return names
