"""The plant simulator's typed options (ROS-free): what an engine is built from.

Plain values, checked where they are read: the configuration package (``zmp_balance.config``)
builds them from the parameters and owns every default and rule.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from zmp_balance.control.model import SAGITTAL, RobotParameters

__all__ = ["MujocoOptions", "PlantConfig"]


@dataclass(frozen=True)
class MujocoOptions:
    """What engine 'mujoco' needs beyond the robot: ``model_file`` (MJCF or URDF; "" generates
    the model from ``robot.*``), the ``sole`` geom or site, per-joint ``torque_limits`` [N·m]
    and the sole-floor ``friction`` coefficient."""

    model_file: str = ""
    sole: str = "sole"
    torque_limits: tuple[float, float] = (500.0, 300.0)
    friction: float = 1.0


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
