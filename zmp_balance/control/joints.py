"""The model's joints on the robot's joints (ROS-free): groups with signs and offsets.

Each plane's two-mass model has two joints, θ1 (ankle: the lower link from the vertical) and
θ2 (waist: the upper link relative to the lower). On a robot each is one joint or a group of
joints that move together: both ankle pitches of a robot standing on two feet, both hip
pitches. A group lists robot joints j with a sign s_j = ±1 and an offset q0_j [rad]:

    θ = s_j (q_j − q0_j)        for every j of the group,

so the model angle is the robot's angle relative to its standing posture q0, turned by s.
The sign carries the kinematic direction: in a tree rooted at the pelvis the ankle joint
lives in the foot's body, so with the foot on the floor the shank pitches by minus the joint
angle (s = −1); a joint whose child is away from the floor has s = +1 (``zmp_analysis fit``
prints them). Read back, θ is the group's mean of s_j (q_j − q0_j) and θ̇ the mean of
s_j q̇_j; their largest deviation from the mean is the group's disagreement (a robot whose
legs do not move together). Commanded, every joint of a group gets the model joint's value
turned back: s_j a (acceleration), s_j w (velocity), q0_j + s_j r (position).

With one joint, sign +1 and offset 0 (the default) θ is the joint's angle, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["JointGroup", "JointReading", "PlaneJoints"]


@dataclass(frozen=True)
class JointGroup:
    """Robot joints ``names`` that make one model joint: θ = s (q − q0) for each, with
    ``signs`` s = ±1 and ``offsets`` q0 [rad], one per name."""

    names: tuple[str, ...]
    signs: tuple[float, ...]
    offsets: tuple[float, ...]

    def __post_init__(self) -> None:
        if not self.names or not (len(self.names) == len(self.signs) == len(self.offsets)):
            raise ValueError(f"a joint group needs one sign and one offset per joint, got "
                             f"{list(self.names)}, {list(self.signs)}, {list(self.offsets)}")

    @classmethod
    def single(cls, name: str) -> JointGroup:
        """One joint, sign +1, offset 0: θ is its angle."""
        return cls((name,), (1.0,), (0.0,))


@dataclass(frozen=True, slots=True)
class JointReading:
    """A plane's model joints read from a joint state: θ1, θ2 [rad], θ̇1, θ̇2 [rad/s] and
    the largest disagreement within a group [rad] (0 for single joints)."""

    theta1: float
    theta2: float
    dtheta1: float
    dtheta2: float
    disagreement: float


@dataclass(frozen=True)
class PlaneJoints:
    """The groups of a plane's θ1 (ankle) and θ2 (waist)."""

    theta1: JointGroup
    theta2: JointGroup

    @classmethod
    def single(cls, ankle: str, waist: str) -> PlaneJoints:
        return cls(JointGroup.single(ankle), JointGroup.single(waist))

    @property
    def groups(self) -> tuple[JointGroup, JointGroup]:
        return self.theta1, self.theta2

    @property
    def names(self) -> tuple[str, ...]:
        """Every robot joint, θ1's group then θ2's: the order of the command."""
        return self.theta1.names + self.theta2.names

    @property
    def signs(self) -> tuple[float, ...]:
        return self.theta1.signs + self.theta2.signs

    @property
    def offsets(self) -> tuple[float, ...]:
        return self.theta1.offsets + self.theta2.offsets

    @property
    def identity(self) -> bool:
        """One joint per model joint, sign +1, offset 0: the robot's values are the model's."""
        return self.sizes == (1, 1) and self.signs == (1.0, 1.0) and self.offsets == (0.0, 0.0)

    @property
    def sizes(self) -> tuple[int, int]:
        return len(self.theta1.names), len(self.theta2.names)

    def fan_out(self, values: Sequence[float], position: bool) -> list[float]:
        """The robot joints' command for model-joint values [v1, v2]: s v per joint, plus the
        offset q0 for a position (``position``)."""
        out = []
        for group, value in zip(self.groups, values, strict=True):
            for sign, offset in zip(group.signs, group.offsets, strict=True):
                out.append(offset + sign * value if position else sign * value)
        return out

    def model_values(self, values: Sequence[float], position: bool) -> tuple[float, float]:
        """[v1, v2] of the model joints from their robot joints' values in :attr:`names`
        order (the inverse of :meth:`fan_out`: each group's mean of s (v − q0) for a
        position, of s v otherwise)."""
        out = []
        k = 0
        for group in self.groups:
            total = 0.0
            for sign, offset in zip(group.signs, group.offsets, strict=True):
                total += sign * (values[k] - offset) if position else sign * values[k]
                k += 1
            out.append(total / len(group.names))
        return out[0], out[1]

    def model_angles(self, positions: Sequence[float]) -> tuple[float, float]:
        """[θ1, θ2] of robot joint angles in :attr:`names` order (the mean per group)."""
        out = []
        k = 0
        for group in self.groups:
            total = 0.0
            for sign, offset in zip(group.signs, group.offsets, strict=True):
                total += sign * (positions[k] - offset)
                k += 1
            out.append(total / len(group.names))
        return out[0], out[1]


def disagreement(values: Sequence[float], mean: float) -> float:
    """Largest |value − mean| (NaN-safe: a NaN gives NaN)."""
    worst = 0.0
    for value in values:
        gap = abs(value - mean)
        if not gap <= worst:
            worst = gap
    return worst if not math.isnan(worst) else math.nan
