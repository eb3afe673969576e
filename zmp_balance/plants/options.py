"""The plant simulator's typed options (ROS-free): what a plant is built from.

Plain values, checked where they are read: the configuration package (``zmp_balance.config``)
builds them from the parameters and owns every default and rule. A :class:`PlantConfig` is
the simulated robot: one :class:`PlantPlane` per modelled plane (the sagittal plane first),
the physics engine and its options, and the drives of its joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from zmp_balance.control.joints import PlaneJoints
from zmp_balance.control.model import PLANE_AXES, SAGITTAL, RobotParameters

__all__ = [
    "COMPUTED_TORQUES",
    "DRIVE_INTERFACES",
    "DriveOptions",
    "MujocoOptions",
    "NoiseOptions",
    "PlantConfig",
    "PlantPlane",
]

DRIVE_INTERFACES = ("acceleration", "velocity", "position")
COMPUTED_TORQUES = ("auto", "foot_fixed", "contacts")


@dataclass(frozen=True)
class PlantPlane:
    """One plane of the simulated robot: the two-mass model on its joints.

    ``name``: sagittal (pitch, ZMP x) or lateral (roll, ZMP y); its ZMP coordinate is
    p = sign · (x, y)[axis] (``model.PLANE_AXES``) and ``support_interval`` [m] is in p.
    ``joints``: the robot joints of its model joints (groups with signs and offsets);
    ``initial_state`` [θ1, θ2, θ̇1, θ̇2], ``acceleration_limits`` [rad/s²] and
    ``position_limits`` [θ1_min, θ1_max, θ2_min, θ2_max] [rad] of the model joints;
    ``push_impulse`` [Δθ̇1, Δθ̇2] [rad/s] of its push service.
    """

    name: str
    robot: RobotParameters
    joints: PlaneJoints
    initial_state: tuple[float, float, float, float]
    acceleration_limits: tuple[float, float]
    position_limits: tuple[float, float, float, float]
    support_interval: tuple[float, float]
    push_impulse: tuple[float, float]

    @property
    def axis(self) -> int:
        return PLANE_AXES[self.name][0]

    @property
    def sign(self) -> float:
        return PLANE_AXES[self.name][1]


@dataclass(frozen=True)
class NoiseOptions:
    """Seeded Gaussian sensor noise: ``seed`` (plane k draws from seed + k), standard
    deviations of the joint positions [rad], velocities [rad/s] and the ZMP [m]."""

    seed: int
    joint_position_std: float
    joint_velocity_std: float
    zmp_std: float

    @property
    def any(self) -> bool:
        return bool(self.joint_position_std or self.joint_velocity_std or self.zmp_std)


@dataclass(frozen=True)
class DriveOptions:
    """The joints' drives (plants/drives.py): ``interface`` acceleration | velocity | position;
    ``bandwidth_hz`` [ankle, waist] (ω = 2π f) and ``damping_ratio`` ζ of the servos;
    ``interpolation`` linear | hold of the setpoints between arrivals, over the last arrival
    interval (at most ``max_interpolation_time`` [s], the longest a drive interpolates) or a
    fixed ``interpolation_period`` [s] (0: the arrival interval)."""

    interface: str
    bandwidth_hz: tuple[float, float]
    damping_ratio: float
    interpolation: str
    interpolation_period: float
    max_interpolation_time: float = 0.05

    @property
    def omega(self) -> tuple[float, float]:
        return tuple(2.0 * math.pi * f for f in self.bandwidth_hz)  # type: ignore[return-value]


@dataclass(frozen=True)
class MujocoOptions:
    """Engine 'mujoco' beyond the robot: ``model_file`` (MJCF or URDF; "" generates the model
    from ``robot.*``), the ``sole`` geom, site or body, per-joint ``torque_limits`` [N·m]
    [ankle, waist], the sole-floor ``friction`` coefficient, explicit servo gains ``servo_kp``
    [N·m/rad] and ``servo_kd`` [N·m·s/rad] (0: from the drives' bandwidth and the hinge's
    inertia) and the ``computed_torque`` of the acceleration drives (plants/mujoco.py)."""

    model_file: str
    sole: str
    torque_limits: tuple[float, float]
    friction: float
    servo_kp: tuple[float, float]
    servo_kd: tuple[float, float]
    computed_torque: str


@dataclass(frozen=True)
class PlantConfig:
    """The plant simulator's options: the robot's planes, the engine and the drives."""

    planes: tuple[PlantPlane, ...]
    physics_rate_hz: float
    publish_rate_hz: float
    zmp_model: str
    command_timeout: float
    timeout_damping: float
    noise: NoiseOptions
    engine: str
    tipping: bool
    mujoco: MujocoOptions
    drive: DriveOptions
    frame_id: str
    wrench_frame_id: str

    @property
    def sagittal(self) -> PlantPlane:
        assert self.planes[0].name == SAGITTAL
        return self.planes[0]

    @property
    def plane_names(self) -> tuple[str, ...]:
        return tuple(plane.name for plane in self.planes)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The robot joints of every plane, plane by plane: the command's and joint_states'
        order."""
        return tuple(name for plane in self.planes for name in plane.joints.names)
