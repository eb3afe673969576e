"""What every plant engine provides (ROS-free): the physics interface, samples, foot state.

A plant is physics × drive (:mod:`zmp_balance.plants.plant`): the :class:`Physics` moves the
robot with the joint laws its :class:`~zmp_balance.plants.drives.Drive` gives, and reports
what the sensors see. Joints are the model joints of every plane, plane by plane ([θ1, θ2]
sagittal, then lateral); the ZMP is a point (x, y) on the floor in ``frame_id``.

Joint conventions (REP 103): x forward, y left, z up; θ1 is the lower link's angle from the
vertical at the ankle (pitch about +y positive leans forward; roll about +x moves the body
towards −y), θ2 the upper link's angle relative to the lower one at the waist.
"""

from __future__ import annotations

from dataclasses import dataclass

from zmp_balance.plants.drives import Drive

__all__ = [
    "FOOT_POSE",
    "HIP_PUSH",
    "FootState",
    "Measurement",
    "Physics",
    "PlantDivergedError",
    "PlantSample",
]

HIP_PUSH = "hip_push"
"""Capability: a horizontal impulse at the hip moves a free body (:meth:`Physics.push_hip`)."""
FOOT_POSE = "foot_pose"
"""Capability: the foot moves and has a pose (:meth:`Physics.foot_pose`)."""


@dataclass(frozen=True, slots=True)
class FootState:
    """What the foot does: ``tilt`` [rad] of the sole from the floor plane (the tipping
    point-mass foot: signed, positive about the toe), ``slip`` [m] of the sole's origin along
    the floor since the start, ``in_contact`` (the sole presses on the floor), ``fallen`` (the
    robot is down: the engine stops simulating)."""

    tilt: float = 0.0
    slip: float = 0.0
    in_contact: bool = True
    fallen: bool = False


@dataclass(frozen=True, slots=True)
class Measurement:
    """The true state of the physics now: model joint angles [rad] and rates [rad/s], the ZMP
    (x, y) [m] on the floor, whether it is on or past an edge of the support, the foot
    force/torque sensor's reading (force [N], torque [N·m], in its frame) and the foot."""

    positions: tuple[float, ...]
    velocities: tuple[float, ...]
    zmp: tuple[float, float]
    at_support_edge: bool
    force: tuple[float, float, float]
    torque: tuple[float, float, float]
    foot: FootState


@dataclass(frozen=True, slots=True)
class PlantSample:
    """One published sample: model joint angles [rad] and rates [rad/s] and the ZMP (x, y)
    [m] as the sensors see them (noise added); ``zmp_true`` without noise;
    ``at_support_edge`` from the true ZMP; ``commanded``: false while the command timeout
    holds; the foot force/torque sensor's ``force`` [N] and ``torque`` [N·m]; the foot."""

    positions: tuple[float, ...]
    velocities: tuple[float, ...]
    zmp: tuple[float, float]
    zmp_true: tuple[float, float]
    at_support_edge: bool
    commanded: bool
    force: tuple[float, float, float]
    torque: tuple[float, float, float]
    foot: FootState


class Physics:
    """An engine's physics, behind the interface the plant uses.

    ``capabilities``: the optional features it has, among :data:`HIP_PUSH` and
    :data:`FOOT_POSE` (a plant offers them only then; the node reports their absence).
    ``fallen``/``fall_reason``: once fallen the engine stops simulating.
    """

    capabilities: frozenset[str] = frozenset()
    fallen = False
    fall_reason = ""

    def step(self, t: float, h: float, drive: Drive) -> None:
        """One physics step of length ``h`` [s] from time ``t`` with ``drive``'s laws."""
        raise NotImplementedError

    def measure(self) -> Measurement:
        """What is true now (the last step's state and forces)."""
        raise NotImplementedError

    def push_joints(self, plane: int, deltas: tuple[float, float]) -> bool:
        """A velocity impulse [Δθ̇1, Δθ̇2] [rad/s] on ``plane``'s joints; False if not finite
        or fallen."""
        raise NotImplementedError

    def push_hip(self, axis: int, impulse: float) -> bool:
        """A horizontal impulse [N·s] at the hip along x (``axis`` 0) or y (1); False if not
        finite or fallen. Only with :data:`HIP_PUSH`."""
        raise NotImplementedError

    def foot_pose(self) -> tuple[float, float, float, float, float, float, float]:
        """The sole frame's pose in the floor frame: x, y, z [m], quaternion w, x, y, z.
        Only with :data:`FOOT_POSE`."""
        raise NotImplementedError


class PlantDivergedError(RuntimeError):
    """The physics blew up (non-finite state, or the engine's own instability warning): the
    simulation cannot go on. The node reports it in one line and exits; nothing non-finite is
    ever published."""
