"""The point-mass physics (ROS-free): the two-mass kinematics of eq. (7), one per plane.

Each plane is a :class:`PointMassPlane`: two point masses on two joints, the foot bolted down
(or a :class:`~zmp_balance.plants.tipping.TippingPlane`, a foot that tips), its joints moved by
the drive's θ̈ (plants/drives.py). A step of length h integrates θ̈ = a exactly for a held
(θ += h θ̇ + h²/2 a, θ̇ += h a); under a servo, whose law depends on the state, the step is
split into the drive's substeps, each with θ̈ evaluated at the midpoint state (predicted half a
substep ahead) and held: second order. A joint at a ``joint_position_limits`` end stops there
(its velocity into the limit zeroed, its acceleration into it ignored).

The ZMP of a plane is the nonlinear one (``zmp_model: nonlinear``, ``model.nonlinear_zmp``) or
eq. (7)'s linear one, with the acceleration in force. ``at_support_edge`` is true while the
true ZMP is on or past an end of the plane's ``support_interval``: a real foot would start to
tip there; the bolted model keeps integrating.

The foot force/torque sensor (:func:`ground_wrench`) reads the ground reaction on the robot,
in a frame at the ankle on the floor (height 0, axes those of the floor: x forward, z up). The
foot is massless and bolted down, so by Newton and Euler for the two point masses i (positions
r_i = (x_i, 0, z_i) from the ankle, accelerations a_i):

    f = Σ m_i (a_i + g e_z),        τ = Σ r_i × m_i (a_i + g e_z),

that is f_x = Σ m_i ẍ_i, f_y = 0, f_z = Σ m_i (z̈_i + g), τ_x = τ_z = 0 and
τ_y = Σ m_i (z_i ẍ_i − x_i (z̈_i + g)); the ZMP is −τ_y / f_z (Kajita eq. 3.26 at d = 0),
the nonlinear ZMP. With both planes (:class:`PointMassPhysics`) the robot is two decoupled
planar robots (docs/planes.md): a point mass at (x_i, y_i, z_i) whose x follows the pitch
angles and y the roll angles; the lateral plane's ZMP p is −y (``model.LATERAL_ZMP_SIGN``).
The sensor's wrench then is f = (f_x, −f_p, f_z), τ = (y f_z, τ_y, 0) with f_x, f_z, τ_y the
sagittal plane's, f_p the lateral plane's horizontal force and y its ZMP, so that
``zmp_from_wrench`` gives (x, y) exactly (the normal force is the sagittal plane's: one robot
has one weight). It is the true wrench: sensor noise goes on the ZMP sample only.
"""

from __future__ import annotations

import math

from zmp_balance.control.model import LATERAL_ZMP_SIGN
from zmp_balance.plants.base import FOOT_POSE, HIP_PUSH, FootState, Measurement, Physics
from zmp_balance.plants.drives import Drive
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.planar import PointMassPlane, ground_wrench
from zmp_balance.plants.tipping import TippingPlane

__all__ = ["PointMassPhysics", "PointMassPlane", "ground_wrench"]


class PointMassPhysics(Physics):
    """Every plane's point masses, stepped together (module docstring); with
    ``point_mass.tipping`` each plane's foot tips about its edges."""

    def __init__(self, config: PlantConfig) -> None:
        self.config = config
        if config.tipping:
            self.planes: list[PointMassPlane] = [TippingPlane(plane, 2 * k)
                                                 for k, plane in enumerate(config.planes)]
            self.capabilities = frozenset({HIP_PUSH, FOOT_POSE})
        else:
            self.planes = [PointMassPlane(plane, config.zmp_model, 2 * k)
                           for k, plane in enumerate(config.planes)]

    @property
    def fallen(self) -> bool:  # type: ignore[override]
        return any(plane.fallen for plane in self.planes)

    @property
    def fall_reason(self) -> str:  # type: ignore[override]
        return "; ".join(plane.fall_reason for plane in self.planes if plane.fallen)

    def step(self, t: float, h: float, drive: Drive) -> None:
        for plane in self.planes:
            plane.step(t, h, drive)

    def measure(self) -> Measurement:
        sagittal = self.planes[0]
        wrench = sagittal.wrench()
        fx, fz, _ = wrench
        x = sagittal.zmp(wrench)
        edge = sagittal.at_edge(x)
        positions = [sagittal.theta1, sagittal.theta2]
        velocities = [sagittal.dtheta1, sagittal.dtheta2]
        force, torque = (fx, 0.0, fz), (0.0, sagittal.moment_y(wrench), 0.0)
        foot = sagittal.foot(fz)
        y = 0.0
        for plane in self.planes[1:]:  # the lateral plane (docs/planes.md)
            lateral_wrench = plane.wrench()
            p = plane.zmp(lateral_wrench)
            edge = edge or plane.at_edge(p)
            y = LATERAL_ZMP_SIGN * p
            force = (fx, LATERAL_ZMP_SIGN * lateral_wrench[0], fz)
            torque = (y * fz, torque[1], 0.0)
            positions += [plane.theta1, plane.theta2]
            velocities += [plane.dtheta1, plane.dtheta2]
            foot = _combined(foot, plane.foot(fz))
        return Measurement(tuple(positions), tuple(velocities), (x, y), edge, force, torque,
                           foot)

    def push_joints(self, plane: int, deltas: tuple[float, float]) -> bool:
        if self.fallen:
            return False
        return self.planes[plane].push(*deltas)

    def push_hip(self, axis: int, impulse: float) -> bool:
        for plane in self.planes:
            if plane.plane.axis == axis:
                return plane.push_hip(plane.plane.sign * impulse)
        return False

    def foot_pose(self) -> tuple[float, float, float, float, float, float, float]:
        return self.planes[0].foot_pose()  # type: ignore[attr-defined]


def _combined(sagittal: FootState, lateral: FootState) -> FootState:
    """The foot of both planes: tilted by both (the decoupled tilts' norm, the sagittal
    sign), fallen if either fell."""
    if lateral.tilt == 0.0 and not lateral.fallen:
        return sagittal
    tilt = math.copysign(math.hypot(sagittal.tilt, lateral.tilt), sagittal.tilt)
    return FootState(tilt=tilt, slip=0.0, in_contact=sagittal.in_contact and lateral.in_contact,
                     fallen=sagittal.fallen or lateral.fallen)
