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

from zmp_balance.control.model import LATERAL_ZMP_SIGN, RobotParameters, two_mass_output_matrices
from zmp_balance.plants.base import (
    FOOT_POSE,
    HIP_PUSH,
    FootState,
    Measurement,
    Physics,
)
from zmp_balance.plants.drives import Drive
from zmp_balance.plants.options import PlantConfig, PlantPlane

__all__ = ["PointMassPhysics", "PointMassPlane", "ground_wrench"]

_STANDING = FootState()
_LIFTED = FootState(in_contact=False)


def ground_wrench(robot: RobotParameters, theta1: float, theta2: float, dtheta1: float,
                  dtheta2: float, ddtheta1: float, ddtheta2: float
                  ) -> tuple[float, float, float]:
    """(f_x, f_z, τ_y) [N, N, N·m] of the ground on the two point masses, about the ankle on
    the floor: f = Σ m_i (a_i + g e_z), τ_y = Σ m_i (z_i ẍ_i − x_i (z̈_i + g)).

    m1 sits at l1 (sin θ1, cos θ1) from the ankle, m2 at l2 (sin φ, cos φ) from m1, with
    φ = θ1 + θ2; their accelerations are the second time derivatives of those positions.
    """
    m1, m2, l1, l2, g = robot.m1, robot.m2, robot.l1, robot.l2, robot.g
    s1, c1 = math.sin(theta1), math.cos(theta1)
    phi, dphi, ddphi = theta1 + theta2, dtheta1 + dtheta2, ddtheta1 + ddtheta2
    sp, cp = math.sin(phi), math.cos(phi)
    w1, w2 = dtheta1 * dtheta1, dphi * dphi
    x1, z1 = l1 * s1, l1 * c1
    ax1 = l1 * (c1 * ddtheta1 - s1 * w1)
    az1 = -l1 * (s1 * ddtheta1 + c1 * w1)
    x2, z2 = x1 + l2 * sp, z1 + l2 * cp
    ax2 = ax1 + l2 * (cp * ddphi - sp * w2)
    az2 = az1 - l2 * (sp * ddphi + cp * w2)
    fx1, fz1 = m1 * ax1, m1 * (az1 + g)
    fx2, fz2 = m2 * ax2, m2 * (az2 + g)
    return fx1 + fx2, fz1 + fz2, z1 * fx1 - x1 * fz1 + z2 * fx2 - x2 * fz2


class PointMassPlane:
    """One plane's two point masses, the foot bolted down; joint ``offset`` is its θ1 among
    the drive's joints (2 k for plane k)."""

    fallen = False
    fall_reason = ""

    def __init__(self, plane: PlantPlane, zmp_model: str, offset: int) -> None:
        self.plane = plane
        self.robot = plane.robot
        self.offset = offset
        self.theta1, self.theta2, self.dtheta1, self.dtheta2 = plane.initial_state
        self.a1 = self.a2 = 0.0
        self._nonlinear = zmp_model == "nonlinear"
        c, d = two_mass_output_matrices(plane.robot)  # eq. (7): p = C1 θ + D u, once
        self._linear = (float(c[0, 0]), float(c[0, 1]), float(d[0, 0]), float(d[0, 1]))

    # -- the step ------------------------------------------------------------------------

    def step(self, t: float, h: float, drive: Drive) -> None:
        """One step of length h from time t with the drive's θ̈ (module docstring)."""
        j = self.offset
        lo1, hi1, lo2, hi2 = self.plane.position_limits
        if not drive.midpoint:
            a1 = drive.acceleration(j, t, self.theta1, self.dtheta1)
            a2 = drive.acceleration(j + 1, t, self.theta2, self.dtheta2)
            if (self.theta1 >= hi1 and a1 > 0.0) or (self.theta1 <= lo1 and a1 < 0.0):
                a1 = 0.0
            if (self.theta2 >= hi2 and a2 > 0.0) or (self.theta2 <= lo2 and a2 < 0.0):
                a2 = 0.0
            self.theta1 += h * self.dtheta1 + 0.5 * h * h * a1
            self.theta2 += h * self.dtheta2 + 0.5 * h * h * a2
            self.dtheta1 += h * a1
            self.dtheta2 += h * a2
            self.a1, self.a2 = a1, a2
            self.stop_at_limits()
            return
        n = drive.substeps(h)
        hs = h / n
        for i in range(n):
            a1, a2 = self.midpoint_accelerations(t + i * hs, hs, drive)
            if (self.theta1 >= hi1 and a1 > 0.0) or (self.theta1 <= lo1 and a1 < 0.0):
                a1 = 0.0
            if (self.theta2 >= hi2 and a2 > 0.0) or (self.theta2 <= lo2 and a2 < 0.0):
                a2 = 0.0
            self.theta1 += hs * self.dtheta1 + 0.5 * hs * hs * a1
            self.theta2 += hs * self.dtheta2 + 0.5 * hs * hs * a2
            self.dtheta1 += hs * a1
            self.dtheta2 += hs * a2
            self.a1, self.a2 = a1, a2
            self.stop_at_limits()

    def midpoint_accelerations(self, t: float, hs: float, drive: Drive) -> tuple[float, float]:
        """The drive's θ̈ at the state half a substep of ``hs`` ahead of (t, state)."""
        j = self.offset
        th1, th2, dth1, dth2 = self.theta1, self.theta2, self.dtheta1, self.dtheta2
        b1 = drive.acceleration(j, t, th1, dth1)
        b2 = drive.acceleration(j + 1, t, th2, dth2)
        half = 0.5 * hs
        return (drive.acceleration(j, t + half, th1 + half * dth1, dth1 + half * b1),
                drive.acceleration(j + 1, t + half, th2 + half * dth2, dth2 + half * b2))

    def stop_at_limits(self) -> None:
        lo1, hi1, lo2, hi2 = self.plane.position_limits
        if self.theta1 >= hi1:
            self.theta1 = hi1
            self.dtheta1 = min(self.dtheta1, 0.0)
        elif self.theta1 <= lo1:
            self.theta1 = lo1
            self.dtheta1 = max(self.dtheta1, 0.0)
        if self.theta2 >= hi2:
            self.theta2 = hi2
            self.dtheta2 = min(self.dtheta2, 0.0)
        elif self.theta2 <= lo2:
            self.theta2 = lo2
            self.dtheta2 = max(self.dtheta2, 0.0)

    def push_hip(self, impulse: float) -> bool:
        """A bolted foot's robot has no free body to push: False."""
        return False

    def push(self, delta_dtheta1: float, delta_dtheta2: float) -> bool:
        """Velocity impulse [rad/s] (an external push); False (ignored) if not finite."""
        if not (math.isfinite(delta_dtheta1) and math.isfinite(delta_dtheta2)):
            return False
        self.dtheta1 += delta_dtheta1
        self.dtheta2 += delta_dtheta2
        self.stop_at_limits()
        return True

    # -- outputs -------------------------------------------------------------------------

    def wrench(self) -> tuple[float, float, float]:
        """(f_x, f_z, τ_y) of the ground on the plane's masses now (:func:`ground_wrench`)."""
        return ground_wrench(self.robot, self.theta1, self.theta2, self.dtheta1,
                             self.dtheta2, self.a1, self.a2)

    def zmp(self, wrench: tuple[float, float, float] | None = None) -> float:
        """True ZMP p [m] of the plane with the acceleration in force: −τ_y / f_z of the
        ground wrench (nonlinear), or eq. (7)'s linear ZMP."""
        if self._nonlinear:
            _, fz, ty = self.wrench() if wrench is None else wrench
            return -ty / fz
        c1, c2, d1, d2 = self._linear
        return c1 * self.theta1 + c2 * self.theta2 + d1 * self.a1 + d2 * self.a2

    def moment_y(self, wrench: tuple[float, float, float]) -> float:
        """The sensor's moment about the plane's axis: the ground's (the bolted foot)."""
        return wrench[2]

    def at_edge(self, p: float) -> bool:
        low, high = self.plane.support_interval
        return not low < p < high

    def foot(self, fz: float) -> FootState:
        return _STANDING if fz > 0.0 else _LIFTED

    @property
    def state(self) -> tuple[float, float, float, float]:
        return self.theta1, self.theta2, self.dtheta1, self.dtheta2


class PointMassPhysics(Physics):
    """Every plane's point masses, stepped together (module docstring); with
    ``point_mass.tipping`` each plane's foot tips about its edges."""

    def __init__(self, config: PlantConfig) -> None:
        self.config = config
        if config.tipping:
            from zmp_balance.plants.tipping import TippingPlane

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
