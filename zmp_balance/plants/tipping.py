"""A point-mass plant whose foot tips (ROS-free): tests see a fall without MuJoCo.

:class:`TippingPlant` is the point-mass engine
(:class:`~zmp_balance.plants.point_mass.PlantSimulator`, θ̈ = u at the physics rate) with a
foot that is not bolted down. The model:

* Flat phase (tilt φ = 0): the ZMP is the two point masses' nonlinear ZMP
  (``model.nonlinear_zmp``) with the ankle at the origin. When it reaches an end of
  ``support_interval`` (toe x_t or heel x_h) the foot starts to rotate about that edge.
* Tipping phase: the massless foot becomes a third, unactuated joint φ about the edge point
  P = (x_P, 0), positive pitching forward (REP 103, about +y), so the heel lifts for φ > 0
  (about the toe) and the toe lifts for φ < 0 (about the heel). The ankle moves on the circle
  A = P + R(φ) (−x_P, 0); the links' absolute angles are φ + θ1 and φ + θ1 + θ2; the joints
  still follow θ̈ = u (feedback-linearised joints). An edge contact carries no moment, so the
  moment of the point masses' gravity and inertial forces about P vanishes:

      Σ m_i ((x_i − x_P)(z̈_i + g) − z_i ẍ_i) = 0,

  which is linear in φ̈ and gives it; the ZMP is clamped at the edge while the foot rotates.
* Landing: when φ comes back through 0 the foot lands flat, inelastically (φ = φ̇ = 0; the
  joints are stiff, so the rotation about the edge is lost, the joint rates are kept).
* Push at the hip (:meth:`TippingPlant.push_hip`): the joint-rate jump of a horizontal
  impulse at m1 (``model.hip_push_velocity``), as the MuJoCo engine's ``push/hip``.
* Fallen: |φ| > ``fall_tilt``. The state freezes (time still advances) and every later
  sample says ``foot.fallen``.

The joint angles reported are the joints' (relative to the foot), as encoders would read them;
``foot.tilt`` is φ. Joint position limits are applied as in the bolted engine.
"""

from __future__ import annotations

import math

from zmp_balance.control.model import hip_push_velocity, nonlinear_zmp
from zmp_balance.plants.base import FootState, PlantSample
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.point_mass import PlantSimulator

__all__ = ["DEFAULT_FALL_TILT", "TippingPlant", "edge_moment"]

DEFAULT_FALL_TILT = 0.2
"""|φ| [rad] past which the robot counts as fallen (about 11°: far past any recoverable tip of a
foot 0.25 m long under a CoM 1.29 m high)."""


def edge_moment(config: PlantConfig, pivot_x: float, phi: float, dphi: float, ddphi: float,
                theta1: float, theta2: float, dtheta1: float, dtheta2: float, a1: float,
                a2: float) -> float:
    """Σ m_i ((x_i − x_P)(z̈_i + g) − z_i ẍ_i) [N·m] about the edge P = (pivot_x, 0) with the
    foot rotated by φ about it; zero when the foot is free about P (see the module)."""
    robot = config.robot
    m1, m2, l1, l2, g = robot.m1, robot.m2, robot.l1, robot.l2, robot.g
    dx = -pivot_x  # ankle minus pivot with the foot flat
    sf, cf = math.sin(phi), math.cos(phi)
    ax, az = pivot_x + dx * cf, -dx * sf
    ddax = ddphi * (-dx * sf) + dphi * dphi * (-dx * cf)
    ddaz = ddphi * (-dx * cf) + dphi * dphi * (dx * sf)
    al1, dal1, ddal1 = phi + theta1, dphi + dtheta1, ddphi + a1
    al2, dal2, ddal2 = al1 + theta2, dal1 + dtheta2, ddal1 + a2
    s1, c1, s2, c2 = math.sin(al1), math.cos(al1), math.sin(al2), math.cos(al2)
    x1, z1 = ax + l1 * s1, az + l1 * c1
    ddx1 = ddax + l1 * (c1 * ddal1 - s1 * dal1 * dal1)
    ddz1 = ddaz - l1 * (s1 * ddal1 + c1 * dal1 * dal1)
    x2, z2 = x1 + l2 * s2, z1 + l2 * c2
    ddx2 = ddx1 + l2 * (c2 * ddal2 - s2 * dal2 * dal2)
    ddz2 = ddz1 - l2 * (s2 * ddal2 + c2 * dal2 * dal2)
    return (m1 * ((x1 - pivot_x) * (ddz1 + g) - z1 * ddx1)
            + m2 * ((x2 - pivot_x) * (ddz2 + g) - z2 * ddx2))


class TippingPlant(PlantSimulator):
    """The point-mass engine with a foot that rotates about its toe or heel (module docstring)."""

    def __init__(self, config: PlantConfig, start_time: float = 0.0,
                 fall_tilt: float = DEFAULT_FALL_TILT) -> None:
        super().__init__(config, start_time)
        if not (math.isfinite(fall_tilt) and 0.0 < fall_tilt < math.pi / 2):
            raise ValueError(f"fall_tilt = {fall_tilt!r}: must be in (0, pi/2) rad")
        self.fall_tilt = float(fall_tilt)
        self.phi = self.dphi = self.ddphi = 0.0
        self.pivot: float | None = None  # x of the edge the foot rotates about, None when flat
        self.fallen = False
        self.tips = 0  # how many times the foot started to rotate
        self.max_tilt = 0.0  # largest |φ| so far [rad]

    # -- physics --------------------------------------------------------------------------

    def flat_zmp(self, a1: float, a2: float) -> float:
        """Nonlinear ZMP with the foot flat (where the sole would need to push)."""
        return nonlinear_zmp(self.config.robot, self.theta1, self.theta2, self.dtheta1,
                             self.dtheta2, a1, a2)

    def tilt_acceleration(self, pivot_x: float, a1: float, a2: float) -> float:
        """φ̈ from the zero moment about the edge (linear in φ̈: two evaluations)."""
        args = (self.theta1, self.theta2, self.dtheta1, self.dtheta2, a1, a2)
        m0 = edge_moment(self.config, pivot_x, self.phi, self.dphi, 0.0, *args)
        m1 = edge_moment(self.config, pivot_x, self.phi, self.dphi, 1.0, *args)
        return -m0 / (m1 - m0)

    def _joint_accelerations(self) -> tuple[float, float]:
        a1, a2 = self.acceleration(self.dtheta1, self.dtheta2)
        lo1, hi1, lo2, hi2 = self.config.joint_position_limits
        if (self.theta1 >= hi1 and a1 > 0.0) or (self.theta1 <= lo1 and a1 < 0.0):
            a1 = 0.0
        if (self.theta2 >= hi2 and a2 > 0.0) or (self.theta2 <= lo2 and a2 < 0.0):
            a2 = 0.0
        return a1, a2

    def step(self) -> None:
        """One physics step of length h: joints θ̈ = u, the foot by the edge moment."""
        h = self.h
        self.time += h
        self.steps += 1
        if self.fallen:
            return
        a1, a2 = self._joint_accelerations()
        if self.pivot is None:
            low, high = self.config.support_interval
            p = self.flat_zmp(a1, a2)
            if p >= high:
                self.pivot = high
            elif p <= low:
                self.pivot = low
            if self.pivot is not None:
                self.tips += 1
        ddphi = 0.0
        if self.pivot is not None:
            ddphi = self.tilt_acceleration(self.pivot, a1, a2)
            forward = self.pivot == self.config.support_interval[1]  # about the toe
            if self.phi == 0.0 and ((forward and ddphi < 0.0) or (not forward and ddphi > 0.0)):
                ddphi = 0.0  # the floor pushes back: the foot stays flat
                self.pivot = None
        self.theta1 += h * self.dtheta1 + 0.5 * h * h * a1
        self.theta2 += h * self.dtheta2 + 0.5 * h * h * a2
        self.dtheta1 += h * a1
        self.dtheta2 += h * a2
        self.a1, self.a2, self.ddphi = a1, a2, ddphi
        if self.pivot is not None:
            self.phi += h * self.dphi + 0.5 * h * h * ddphi
            self.dphi += h * ddphi
            toe = self.pivot == self.config.support_interval[1]
            if (toe and self.phi <= 0.0) or (not toe and self.phi >= 0.0):
                self.phi = self.dphi = 0.0  # lands flat, inelastically
                self.pivot = None
        self.max_tilt = max(self.max_tilt, abs(self.phi))
        if abs(self.phi) > self.fall_tilt:
            self.fallen = True
        self._stop_at_limits()

    def push(self, delta_dtheta1: float, delta_dtheta2: float) -> bool:
        """Velocity impulse on the joints [rad/s]; False (ignored) if not finite or fallen."""
        return not self.fallen and super().push(delta_dtheta1, delta_dtheta2)

    def push_hip(self, impulse: float) -> bool:
        """A horizontal impulse [N·s] (+x forward) at the hip (m1) with the joints free during
        the impact: the joint rates change by ``model.hip_push_velocity`` at the present joint
        angles (the foot held during the impact). False (ignored) if not finite or fallen."""
        if not math.isfinite(impulse):
            return False
        d1, d2 = hip_push_velocity(self.config.robot, impulse, self.theta1, self.theta2)
        return self.push(d1, d2)

    # -- outputs --------------------------------------------------------------------------

    def zmp(self, wrench: tuple[float, float, float] | None = None) -> float:
        """The ZMP [m]: the edge while the foot rotates, else the flat foot's (``wrench``, the
        point-mass engine's hint, is not needed here)."""
        if self.pivot is not None:
            return self.pivot
        return self.flat_zmp(self.a1, self.a2)

    @property
    def fall_reason(self) -> str:
        """Why the robot fell ("" while it has not)."""
        if not self.fallen:
            return ""
        edge = "toe" if self.pivot == self.config.support_interval[1] else "heel"
        return f"the foot tipped about its {edge} past {self.fall_tilt:g} rad"

    def foot_pose(self) -> tuple[float, float, float, float, float, float, float]:
        """The sole frame (under the ankle, on the sole) in the floor frame: position x, y, z
        [m] and orientation quaternion w, x, y, z, rotated by φ about +y around the edge."""
        pivot = self.pivot if self.pivot is not None else 0.0
        phi = self.phi
        x = pivot * (1.0 - math.cos(phi))
        z = pivot * math.sin(phi)
        return (x, 0.0, z, math.cos(0.5 * phi), 0.0, math.sin(0.5 * phi), 0.0)

    def foot(self) -> FootState:
        return FootState(tilt=self.phi, slip=0.0, in_contact=True, fallen=self.fallen)

    def sample(self) -> PlantSample:
        base = super().sample()
        torque = base.torque
        if self.pivot is not None:  # the floor pushes at the edge: its moment gives that CoP
            torque = (0.0, -self.pivot * base.force[2], 0.0)
        return PlantSample(
            theta1=base.theta1, theta2=base.theta2, dtheta1=base.dtheta1, dtheta2=base.dtheta2,
            zmp=base.zmp, zmp_true=base.zmp_true,
            at_support_edge=base.at_support_edge or self.pivot is not None,
            commanded=base.commanded, force=base.force, torque=torque, foot=self.foot())
