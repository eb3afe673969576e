"""Inverted pendulum ZMP models of the paper: one-mass (eq. 4-5) and two-mass (eq. 7).

Conventions (REP 103, sagittal plane): x forward, z up, angles positive pitching forward.
θ1 is the lower link's angle from the vertical at the ankle; θ2 is the upper link's angle
relative to the lower link (at the waist). Point masses sit at the link tips:

    m1 at (l1 sin θ1, l1 cos θ1),
    m2 at (l1 sin θ1 + l2 sin(θ1 + θ2), l1 cos θ1 + l2 cos(θ1 + θ2)).

Inputs are the angular accelerations u = [θ̈1, θ̈2] (the paper assumes a feedback-linearised
torque loop). The ZMP of point masses on a flat floor is

    p = Σ m_i (x_i (z̈_i + g) − z_i ẍ_i) / Σ m_i (z̈_i + g).

Linearised at the upright rest, z̈_i ≈ 0 and z_i ≈ its height, which gives p = C1 θ + D u with

    C1 = [((m1 + m2) l1 + m2 l2) / (m1 + m2),  m2 l2 / (m1 + m2)],
    D  = [−(m1 l1² + m2 (l1 + l2)²) / ((m1 + m2) g),  −m2 (l1 + l2) l2 / ((m1 + m2) g)],

which are the paper's printed C1 and D (Sec. 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zmp_balance.errors import ParameterError, non_negative, positive

__all__ = [
    "LATERAL",
    "LATERAL_ZMP_SIGN",
    "PLANE_AXES",
    "ROBOT_FIELDS",
    "SAGITTAL",
    "RobotParameters",
    "LinearSystem",
    "check_finite_model",
    "decades_from",
    "hip_push_velocity",
    "linear_zmp",
    "nonlinear_zmp",
    "one_mass_model",
    "one_mass_transfer_function",
    "two_mass_model",
    "two_mass_output_matrices",
    "two_mass_transfer_function",
]


SAGITTAL = "sagittal"
LATERAL = "lateral"
LATERAL_ZMP_SIGN = -1.0
"""The lateral plane is the two-mass model of the sagittal plane in the roll angles, whose
ZMP coordinate is p = LATERAL_ZMP_SIGN * y (docs/planes.md): a roll θ about +x takes a point
at height z to y = −z sin θ (REP 103), where a pitch θ about +y takes it to x = +z sin θ."""
PLANE_AXES: dict[str, tuple[int, float]] = {SAGITTAL: (0, 1.0), LATERAL: (1, LATERAL_ZMP_SIGN)}
"""Each plane's ZMP coordinate on the floor: (axis, sign) with p = sign * (x, y)[axis]."""


@dataclass(frozen=True)
class RobotParameters:
    """Two-mass inverted pendulum (paper Fig. 6): point masses at the link tips.

    m1, m2: lower- and upper-body masses [kg]; l1: ankle to m1 [m]; l2: m1 to m2 [m]
    (l2 = 0 collapses the model to the one-mass pendulum); g: gravity [m/s^2].
    The defaults are the paper's (Sec. 4.3).
    """

    m1: float = 30.0
    m2: float = 40.0
    l1: float = 1.0
    l2: float = 0.5
    g: float = 9.81

    def __post_init__(self) -> None:
        for name, unit in (("m1", " (a mass in kg)"), ("m2", " (a mass in kg)"),
                           ("l1", " (a length in m)"), ("g", " (gravity in m/s^2)")):
            object.__setattr__(self, name, positive(f"robot.{name}", getattr(self, name), unit))
        object.__setattr__(self, "l2", non_negative("robot.l2", self.l2, " (a length in m)"))
        # Valid numbers can still overflow eq. (7) (l1 = 1e154: m1 l1² = inf).
        check_finite_model(self)

    @property
    def total_mass(self) -> float:
        return self.m1 + self.m2



@dataclass(frozen=True)
class LinearSystem:
    """ẋ = A x + B u, y = C x + D u, with consistent shapes (checked)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self) -> None:
        mats = {k: np.atleast_2d(np.asarray(getattr(self, k), dtype=float)) for k in "ABCD"}
        n, m, p = mats["A"].shape[0], mats["B"].shape[1], mats["C"].shape[0]
        expected = {"A": (n, n), "B": (n, m), "C": (p, n), "D": (p, m)}
        for key, matrix in mats.items():
            if matrix.shape != expected[key]:
                raise ValueError(f"{key} has shape {matrix.shape}, expected {expected[key]}")
            if not np.all(np.isfinite(matrix)):
                raise ValueError(f"{key} has non-finite entries")
            matrix.setflags(write=False)
            object.__setattr__(self, key, matrix)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def frequency_response(self, s: complex | np.ndarray) -> np.ndarray:
        """G(s) = C (sI − A)⁻¹ B + D, shape (len(s), p, m)."""
        points = np.atleast_1d(np.asarray(s, dtype=complex))
        eye = np.eye(self.n_states)
        return np.array([self.C @ np.linalg.solve(z * eye - self.A, self.B) + self.D
                         for z in points])


def _check_length(name: str, length: float) -> float:
    value = float(length)
    if not math.isfinite(value) or value <= 0.0:
        raise ParameterError(name, length, "must be a finite length > 0 in m")
    return value


def one_mass_model(length: float = 1.0, g: float = 9.81) -> LinearSystem:
    """One-mass inverted pendulum, eq. (4): x = [θ, θ̇], u = θ̈, p = l θ − (l²/g) θ̈."""
    l = _check_length("length", length)
    g = _check_length("g", g)
    return LinearSystem(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]],
                        C=[[l, 0.0]], D=[[-l * l / g]])


def one_mass_transfer_function(length: float = 1.0, g: float = 9.81
                               ) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (5): P(s) = (g l − l² s²) / (g s²), as (numerator, denominator) in descending s."""
    l = _check_length("length", length)
    g = _check_length("g", g)
    return np.array([-l * l, 0.0, g * l]), np.array([g, 0.0, 0.0])


ROBOT_FIELDS = ("m1", "m2", "l1", "l2", "g")


def _output_coefficients(m1: float, m2: float, l1: float, l2: float, g: float) -> np.ndarray:
    """[c1, c2, d1, d2] of eq. (7) in float64; an overflow gives inf or NaN, never an error."""
    with np.errstate(all="ignore"):  # Python's ** raises OverflowError; float64 gives inf
        m1, m2, l1, l2, g = (np.float64(x) for x in (m1, m2, l1, l2, g))
        m = m1 + m2
        return np.array([(m * l1 + m2 * l2) / m, m2 * l2 / m,
                         -(m1 * l1 * l1 + m2 * (l1 + l2) * (l1 + l2)) / (m * g),
                         -m2 * (l1 + l2) * l2 / (m * g)])


def check_finite_model(robot: RobotParameters) -> None:
    """ParameterError unless C1 and D of eq. (7) are finite in double precision.

    Every field may be a valid positive number while a product overflows (robot.l1 = 1e154
    gives m1 l1² = inf) or a quotient does (robot.g = 5e-324). The error names the field to
    blame: of those whose default alone makes the model finite, the one furthest from its
    default (in decades); if no single field does, the one furthest from its default.
    """
    values = {name: float(getattr(robot, name)) for name in ROBOT_FIELDS}
    if np.all(np.isfinite(_output_coefficients(**values))):
        return
    default = RobotParameters.__dataclass_fields__
    defaults = {name: float(default[name].default) for name in ROBOT_FIELDS}
    fixes = [name for name in ROBOT_FIELDS
             if np.all(np.isfinite(_output_coefficients(**{**values, name: defaults[name]})))]
    name = max(fixes or ROBOT_FIELDS, key=lambda n: decades_from(values[n], defaults[n]))
    raise ParameterError(f"robot.{name}", values[name],
                         f"out of scale: the two-mass model of eq. (7) overflows in double "
                         f"precision (C1 or D not finite); the default is {defaults[name]:g}")


def decades_from(value: float, default: float) -> float:
    """|log10(value / default)|: how many decades a positive value lies from its default."""
    if value <= 0.0 or default <= 0.0:
        return 0.0
    return abs(math.log10(value) - math.log10(default))


def two_mass_output_matrices(robot: RobotParameters) -> tuple[np.ndarray, np.ndarray]:
    """C1 (1×2) and D (1×2) of eq. (7), from the linearised ZMP of the two point masses.

    Finite for any RobotParameters (its construction runs :func:`check_finite_model`).
    """
    c = _output_coefficients(robot.m1, robot.m2, robot.l1, robot.l2, robot.g)
    return c[:2].reshape(1, 2), c[2:].reshape(1, 2)


def two_mass_model(robot: RobotParameters | None = None) -> LinearSystem:
    """Two-mass model, eq. (7): q = [θ1, θ2, θ̇1, θ̇2], u = [θ̈1, θ̈2], p = [C1 0] q + D u."""
    robot = robot or RobotParameters()
    c1, d = two_mass_output_matrices(robot)
    zero, eye = np.zeros((2, 2)), np.eye(2)
    return LinearSystem(A=np.block([[zero, eye], [zero, zero]]), B=np.vstack([zero, eye]),
                        C=np.hstack([c1, np.zeros((1, 2))]), D=d)


def two_mass_transfer_function(robot: RobotParameters | None = None
                               ) -> tuple[tuple[float, float], tuple[float, float]]:
    """Eq. (8): P(s) = [(d1 s² + c1)/s², (d2 s² + c2)/s²]; returns ((c1, c2), (d1, d2))."""
    c1, d = two_mass_output_matrices(robot or RobotParameters())
    return (float(c1[0, 0]), float(c1[0, 1])), (float(d[0, 0]), float(d[0, 1]))


def nonlinear_zmp(robot: RobotParameters, theta1: float, theta2: float, dtheta1: float,
                  dtheta2: float, ddtheta1: float, ddtheta2: float) -> float:
    """Exact sagittal ZMP [m] of the two point masses, vertical accelerations included.

    Plain floats and ``math`` so the plant simulator can call it at 1 kHz cheaply.
    """
    m1, m2, l1, l2, g = robot.m1, robot.m2, robot.l1, robot.l2, robot.g
    s1, c1 = math.sin(theta1), math.cos(theta1)
    phi = theta1 + theta2
    dphi = dtheta1 + dtheta2
    ddphi = ddtheta1 + ddtheta2
    sp, cp = math.sin(phi), math.cos(phi)
    x1, z1 = l1 * s1, l1 * c1
    ddx1 = l1 * (c1 * ddtheta1 - s1 * dtheta1 * dtheta1)
    ddz1 = -l1 * (s1 * ddtheta1 + c1 * dtheta1 * dtheta1)
    x2, z2 = x1 + l2 * sp, z1 + l2 * cp
    ddx2 = ddx1 + l2 * (cp * ddphi - sp * dphi * dphi)
    ddz2 = ddz1 - l2 * (sp * ddphi + cp * dphi * dphi)
    numerator = m1 * (x1 * (ddz1 + g) - z1 * ddx1) + m2 * (x2 * (ddz2 + g) - z2 * ddx2)
    denominator = m1 * (ddz1 + g) + m2 * (ddz2 + g)
    return numerator / denominator


def linear_zmp(robot: RobotParameters, theta1: float, theta2: float, ddtheta1: float,
               ddtheta2: float) -> float:
    """Linearised ZMP p = C1 θ + D u of eq. (7)."""
    c1, d = two_mass_output_matrices(robot)
    return float(c1[0, 0] * theta1 + c1[0, 1] * theta2 + d[0, 0] * ddtheta1
                 + d[0, 1] * ddtheta2)


def hip_push_velocity(robot: RobotParameters, impulse: float, theta1: float = 0.0,
                      theta2: float = 0.0) -> tuple[float, float]:
    """[Δθ̇1, Δθ̇2] [rad/s] of a horizontal impulse [N·s] (+x) at the hip (m1), the foot held
    and the joints free during the impact (finite joint torques do no impulsive work):
    Δq̇ = M(q)⁻¹ Jₕᵀ J with the point masses' mass matrix M and Jₕ = ∂x₁/∂q = [l1 cos θ1, 0].

    Upright, M = [[m1 l1² + m2 L², m2 l2 L], [m2 l2 L, m2 l2²]] (L = l1 + l2): Δθ̇1 =
    J / (m1 l1), Δθ̇2 = −(L / l2) Δθ̇1, so m2 does not move and the CoM gets J / (m1 + m2).
    """
    m1, m2, l1, l2 = robot.m1, robot.m2, robot.l1, robot.l2
    c2 = math.cos(theta2)
    m11 = m1 * l1 * l1 + m2 * (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * c2)
    m12 = m2 * (l2 * l2 + l1 * l2 * c2)
    m22 = m2 * l2 * l2
    f1 = l1 * math.cos(theta1) * impulse
    det = m11 * m22 - m12 * m12
    if det <= 0.0:  # l2 = 0: one link, θ2 carries no mass
        return f1 / m11, 0.0
    return m22 * f1 / det, -m12 * f1 / det
