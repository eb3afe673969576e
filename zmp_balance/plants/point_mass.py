"""The point-mass engine (ROS-free): the two-mass kinematics θ̈ = u of eq. (7).

:class:`PlantSimulator` integrates θ̈ = a in fixed physics steps h = 1/physics_rate_hz, exactly
for a held over a step (θ += h θ̇ + h²/2 a, θ̇ += h a). The acceleration a in force is the
latest command or the command timeout's damping (:class:`~zmp_balance.plants.base.PlantEngine`),
and zero for a joint at a ``joint_position_limits`` end while a pushes it further (the joint
stops at the limit, its velocity into the limit is zeroed).

The ZMP is the nonlinear one (``zmp_model: nonlinear``, ``model.nonlinear_zmp``) or eq. (7)'s
linear one, with the acceleration in force. ``at_support_edge`` is true while the true ZMP is
on or past an end of ``support_interval``: a real foot would start to tip there; the model
keeps integrating (the foot is bolted to the floor). Sensor noise (seeded Gaussian) is added
to the published sample only, never to the state.

The foot force/torque sensor (``PlantSample.force``/``torque``, :func:`ground_wrench`) reads
the ground reaction on the robot, in a frame at the ankle on the floor (height 0, axes those
of the floor: x forward, z up). The foot is massless and bolted down, so by Newton and Euler
for the two point masses i (positions r_i = (x_i, 0, z_i) from the ankle, accelerations a_i):

    f = Σ m_i (a_i + g e_z),        τ = Σ r_i × m_i (a_i + g e_z),

that is f_x = Σ m_i ẍ_i, f_y = 0, f_z = Σ m_i (z̈_i + g), τ_x = τ_z = 0 and
τ_y = Σ m_i (z_i ẍ_i − x_i (z̈_i + g)); the ZMP is −τ_y / f_z (Kajita eq. 3.26 at d = 0),
the nonlinear ZMP. It is the true wrench: sensor noise goes on ``zmp`` only, and with
``zmp_model: linear`` the published ``zmp`` is eq. (7)'s while the wrench stays the physical
one. The foot state is constant: no tilt, no slip, in contact while f_z > 0, never fallen.
"""

from __future__ import annotations

import math
import random

from zmp_balance.control.model import RobotParameters, two_mass_output_matrices
from zmp_balance.plants.base import MAX_CATCH_UP, FootState, PlantEngine, PlantSample
from zmp_balance.plants.options import PlantConfig

__all__ = ["MAX_CATCH_UP", "PlantSample", "PlantSimulator", "ground_wrench"]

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


class PlantSimulator(PlantEngine):
    """θ̈ = u at ``physics_rate_hz`` with limits, command timeout, pushes and sensor noise."""

    def __init__(self, config: PlantConfig, start_time: float = 0.0) -> None:
        super().__init__(config, start_time)
        self.theta1, self.theta2, self.dtheta1, self.dtheta2 = config.initial_state
        self.a1 = self.a2 = 0.0
        self._rng = random.Random(config.noise_seed)
        self._nonlinear = config.zmp_model == "nonlinear"
        c, d = two_mass_output_matrices(config.robot)  # eq. (7): p = C1 θ + D u, once
        self._linear = (float(c[0, 0]), float(c[0, 1]), float(d[0, 0]), float(d[0, 1]))

    def push(self, delta_dtheta1: float, delta_dtheta2: float) -> bool:
        """Velocity impulse [rad/s] (an external push); False (ignored) if not finite."""
        if not (math.isfinite(delta_dtheta1) and math.isfinite(delta_dtheta2)):
            return False
        self.dtheta1 += delta_dtheta1
        self.dtheta2 += delta_dtheta2
        self._stop_at_limits()
        self.pushes += 1
        return True

    # -- time ----------------------------------------------------------------------------

    def step(self) -> None:
        """One physics step of length h with the acceleration in force held."""
        h = self.h
        cfg = self.config
        a1, a2 = self.acceleration(self.dtheta1, self.dtheta2)
        lo1, hi1, lo2, hi2 = cfg.joint_position_limits
        if (self.theta1 >= hi1 and a1 > 0.0) or (self.theta1 <= lo1 and a1 < 0.0):
            a1 = 0.0
        if (self.theta2 >= hi2 and a2 > 0.0) or (self.theta2 <= lo2 and a2 < 0.0):
            a2 = 0.0
        self.theta1 += h * self.dtheta1 + 0.5 * h * h * a1
        self.theta2 += h * self.dtheta2 + 0.5 * h * h * a2
        self.dtheta1 += h * a1
        self.dtheta2 += h * a2
        self.a1, self.a2 = a1, a2
        self._stop_at_limits()
        self.time += h
        self.steps += 1

    def _stop_at_limits(self) -> None:
        lo1, hi1, lo2, hi2 = self.config.joint_position_limits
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

    # -- outputs -------------------------------------------------------------------------

    def wrench(self) -> tuple[float, float, float]:
        """(f_x, f_z, τ_y) of the ground on the robot now (:func:`ground_wrench`)."""
        return ground_wrench(self.config.robot, self.theta1, self.theta2, self.dtheta1,
                             self.dtheta2, self.a1, self.a2)

    def zmp(self, wrench: tuple[float, float, float] | None = None) -> float:
        """True ZMP [m] of the current state with the acceleration in force: −τ_y / f_z of
        the ground wrench (nonlinear), or eq. (7)'s linear ZMP."""
        if self._nonlinear:
            _, fz, ty = self.wrench() if wrench is None else wrench
            return -ty / fz
        c1, c2, d1, d2 = self._linear
        return c1 * self.theta1 + c2 * self.theta2 + d1 * self.a1 + d2 * self.a2

    def at_support_edge(self, zmp: float | None = None) -> bool:
        return super().at_support_edge(self.zmp() if zmp is None else zmp)

    def sample(self) -> PlantSample:
        """What the sensors report now (seeded noise on angles, rates and ZMP)."""
        cfg = self.config
        wrench = self.wrench()
        fx, fz, ty = wrench
        p = self.zmp(wrench)
        gauss = self._rng.gauss
        sp, sv, sz = cfg.joint_position_std, cfg.joint_velocity_std, cfg.zmp_std
        return PlantSample(
            theta1=self.theta1 + (gauss(0.0, sp) if sp else 0.0),
            theta2=self.theta2 + (gauss(0.0, sp) if sp else 0.0),
            dtheta1=self.dtheta1 + (gauss(0.0, sv) if sv else 0.0),
            dtheta2=self.dtheta2 + (gauss(0.0, sv) if sv else 0.0),
            zmp=p + (gauss(0.0, sz) if sz else 0.0),
            zmp_true=p,
            at_support_edge=self.at_support_edge(p),
            commanded=not self.timed_out(),
            force=(fx, 0.0, fz),
            torque=(0.0, ty, 0.0),
            foot=_STANDING if fz > 0.0 else _LIFTED,
        )
