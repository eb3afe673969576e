"""One plane of the point-mass physics (ROS-free): the two-mass kinematics of eq. (7).

:class:`PointMassPlane` is two point masses on two joints, the foot bolted down, its joints
moved by the drive's θ̈ (plants/drives.py); :mod:`zmp_balance.plants.tipping` is the plane
whose foot tips; :mod:`zmp_balance.plants.point_mass` steps every plane of the robot (its
docstring states the model: integration, limits, ZMP, the force/torque sensor).
"""

from __future__ import annotations

import math

from zmp_balance.control.model import RobotParameters, two_mass_output_matrices
from zmp_balance.plants.base import FootState
from zmp_balance.plants.drives import Drive
from zmp_balance.plants.options import PlantPlane

__all__ = ["PointMassPlane", "ground_wrench"]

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


