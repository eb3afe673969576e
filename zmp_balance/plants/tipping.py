"""A point-mass plane whose foot tips (ROS-free): tests see a fall without MuJoCo.

:class:`TippingPlane` is a plane of the point-mass physics
(:class:`~zmp_balance.plants.planar.PointMassPlane`, θ̈ from the drive at the physics rate)
with a foot that is not bolted down. The model, in the plane's coordinate p (x forward for the
sagittal plane; p = −y for the lateral one, whose foot tips about its inner or outer edge: both
planes decoupled, as the point-mass physics is):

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
* Push at the hip (:meth:`TippingPlane.push_hip`): the joint-rate jump of a horizontal
  impulse at m1 (``model.hip_push_velocity``), as the MuJoCo engine's ``push/hip``.
* Drives: θ̈ is the drive's law (plants/drives.py); a servo's is evaluated at the midpoint of
  each of the drive's substeps, the foot's rotation integrated over the same substeps.
* Fallen: |φ| > ``fall_tilt``. The state freezes (time still advances) and every later
  sample says ``foot.fallen``.

The joint angles reported are the joints' (relative to the foot), as encoders would read them;
``foot.tilt`` is φ. Joint position limits are applied as in the bolted engine.
"""

from __future__ import annotations

import math

from zmp_balance.control.model import hip_push_velocity, nonlinear_zmp
from zmp_balance.plants.base import FootState
from zmp_balance.plants.drives import Drive
from zmp_balance.plants.options import PlantPlane
from zmp_balance.plants.planar import PointMassPlane

__all__ = ["DEFAULT_FALL_TILT", "TippingPlane", "edge_moment"]

DEFAULT_FALL_TILT = 0.2
"""|φ| [rad] past which the robot counts as fallen (about 11°: far past any recoverable tip of a
foot 0.25 m long under a CoM 1.29 m high)."""


def edge_moment(plane: PlantPlane, pivot_x: float, phi: float, dphi: float, ddphi: float,
                theta1: float, theta2: float, dtheta1: float, dtheta2: float, a1: float,
                a2: float) -> float:
    """Σ m_i ((x_i − x_P)(z̈_i + g) − z_i ẍ_i) [N·m] about the edge P = (pivot_x, 0) with the
    foot rotated by φ about it; zero when the foot is free about P (see the module)."""
    robot = plane.robot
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


class TippingPlane(PointMassPlane):
    """The point-mass plane with a foot that rotates about its edges (module docstring)."""

    def __init__(self, plane: PlantPlane, offset: int,
                 fall_tilt: float = DEFAULT_FALL_TILT) -> None:
        super().__init__(plane, "nonlinear", offset)
        if not (math.isfinite(fall_tilt) and 0.0 < fall_tilt < math.pi / 2):
            raise ValueError(f"fall_tilt = {fall_tilt!r}: must be in (0, pi/2) rad")
        self.fall_tilt = float(fall_tilt)
        self.phi = self.dphi = self.ddphi = 0.0
        self.pivot: float | None = None  # p of the edge the foot rotates about, None when flat
        self.fallen = False
        self.tips = 0  # how many times the foot started to rotate
        self.max_tilt = 0.0  # largest |φ| so far [rad]

    # -- physics --------------------------------------------------------------------------

    def flat_zmp(self, a1: float, a2: float) -> float:
        """Nonlinear ZMP with the foot flat (where the sole would need to push)."""
        return nonlinear_zmp(self.robot, self.theta1, self.theta2, self.dtheta1,
                             self.dtheta2, a1, a2)

    def tilt_acceleration(self, pivot_x: float, a1: float, a2: float) -> float:
        """φ̈ from the zero moment about the edge (linear in φ̈: two evaluations)."""
        args = (self.theta1, self.theta2, self.dtheta1, self.dtheta2, a1, a2)
        m0 = edge_moment(self.plane, pivot_x, self.phi, self.dphi, 0.0, *args)
        m1 = edge_moment(self.plane, pivot_x, self.phi, self.dphi, 1.0, *args)
        return -m0 / (m1 - m0)

    def _joint_accelerations(self, t: float, hs: float, drive: Drive) -> tuple[float, float]:
        if drive.midpoint:
            a1, a2 = self.midpoint_accelerations(t, hs, drive)
        else:
            j = self.offset
            a1 = drive.acceleration(j, t, self.theta1, self.dtheta1)
            a2 = drive.acceleration(j + 1, t, self.theta2, self.dtheta2)
        lo1, hi1, lo2, hi2 = self.plane.position_limits
        if (self.theta1 >= hi1 and a1 > 0.0) or (self.theta1 <= lo1 and a1 < 0.0):
            a1 = 0.0
        if (self.theta2 >= hi2 and a2 > 0.0) or (self.theta2 <= lo2 and a2 < 0.0):
            a2 = 0.0
        return a1, a2

    def step(self, t: float, h: float, drive: Drive) -> None:
        """One physics step of length h: joints by the drive, the foot by the edge moment.
        (The acceleration drive is asked at the end of the step, t + h, as this engine always
        has; a servo at the start of each substep and its midpoint, as the bolted plane.)"""
        if self.fallen:
            return
        n = drive.substeps(h) if drive.midpoint else 1
        hs = h / n
        for i in range(n):
            self._substep(t + i * hs if drive.midpoint else t + h, hs, drive)
            if self.fallen:
                return

    def _substep(self, t: float, h: float, drive: Drive) -> None:
        a1, a2 = self._joint_accelerations(t, h, drive)
        support = self.plane.support_interval
        if self.pivot is None:
            low, high = support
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
            forward = self.pivot == support[1]  # about the toe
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
            toe = self.pivot == support[1]
            if (toe and self.phi <= 0.0) or (not toe and self.phi >= 0.0):
                self.phi = self.dphi = 0.0  # lands flat, inelastically
                self.pivot = None
        self.max_tilt = max(self.max_tilt, abs(self.phi))
        if abs(self.phi) > self.fall_tilt:
            self.fallen = True
        self.stop_at_limits()

    def push(self, delta_dtheta1: float, delta_dtheta2: float) -> bool:
        """Velocity impulse on the joints [rad/s]; False (ignored) if not finite or fallen."""
        return not self.fallen and super().push(delta_dtheta1, delta_dtheta2)

    def push_hip(self, impulse: float) -> bool:
        """A horizontal impulse [N·s] along the plane's p at the hip (m1) with the joints free
        during the impact: the joint rates change by ``model.hip_push_velocity`` at the
        present joint angles (the foot held during the impact). False (ignored) if not finite
        or fallen."""
        if not math.isfinite(impulse):
            return False
        d1, d2 = hip_push_velocity(self.robot, impulse, self.theta1, self.theta2)
        return self.push(d1, d2)

    # -- outputs --------------------------------------------------------------------------

    def zmp(self, wrench: tuple[float, float, float] | None = None) -> float:
        """The ZMP p [m]: the edge while the foot rotates, else the flat foot's."""
        if self.pivot is not None:
            return self.pivot
        return self.flat_zmp(self.a1, self.a2)

    def moment_y(self, wrench: tuple[float, float, float]) -> float:
        """The floor pushes at the edge while the foot rotates: its moment gives that CoP."""
        if self.pivot is not None:
            return -self.pivot * wrench[1]
        return wrench[2]

    def at_edge(self, p: float) -> bool:
        return super().at_edge(p) or self.pivot is not None

    @property
    def fall_reason(self) -> str:  # type: ignore[override]
        """Why the robot fell ("" while it has not)."""
        if not self.fallen:
            return ""
        edges = ("toe", "heel") if self.plane.axis == 0 else ("inner or outer edge",) * 2
        edge = edges[0] if self.pivot == self.plane.support_interval[1] else edges[1]
        return f"the foot tipped about its {edge} past {self.fall_tilt:g} rad"

    def foot_pose(self) -> tuple[float, float, float, float, float, float, float]:
        """The sole frame (under the ankle, on the sole) in the floor frame: position x, y, z
        [m] and orientation quaternion w, x, y, z, rotated by φ about +y around the edge."""
        pivot = self.pivot if self.pivot is not None else 0.0
        phi = self.phi
        x = pivot * (1.0 - math.cos(phi))
        z = pivot * math.sin(phi)
        return (x, 0.0, z, math.cos(0.5 * phi), 0.0, math.sin(0.5 * phi), 0.0)

    def foot(self, fz: float) -> FootState:
        return FootState(tilt=self.phi, slip=0.0, in_contact=True, fallen=self.fallen)
