"""The waterbed effect of the one-mass model (Theorem 1, eq. 6) and the sensitivity of a loop.

Derivation of eq. (6) (garbled in the paper). Let the closed loop be stable, S = 1/(1 + L) with
S(∞) = 1, and let q > 0 be a real right-half-plane zero of the plant, here q = √(g/l) (eq. 5).
Then T = 1 − S vanishes at q, so S(q) = 1. Write S = S_ap S_mp, S_ap the all-pass factor of the
right-half-plane zeros of S (the unstable poles of L), and apply Poisson's integral to
log S_mp, analytic in the right half plane:

    ∫₀^∞ log|S(jω)| · 2q/(q² + ω²) dω = π log|S_ap(q)⁻¹| ≥ 0.

The weight integrates to π over [0, ∞); over [0, ω_max] it integrates to
θ = 2 arctan(ω_max/q). With |S| ≤ M1 on [0, ω_max] and |S| ≤ M2 = ‖S‖∞ elsewhere,

    θ log M1 + (π − θ) log M2 ≥ 0,
    ‖S‖∞ ≥ (1/M1)^(θ/(π − θ)) = (1/M1)^(arctan(ω_max √(l/g)) / (π/2 − arctan(ω_max √(l/g)))).

The paper's check: ω_max = 10 rad/s, M1 = −1 dB, l = 1 m gives 4.18 dB (> 4 dB).

For a designed servo (:mod:`zmp_balance.control.design`) the loop is broken at the ZMP error
e = p_ref − p, the input of the integrator z: T is the closed-loop transfer p_ref → p, and
S = 1 − T is the transfer p_ref → e, the paper's E = S R (Sec. 2). Everything else (the state
feedback on θ, θ̇ and v) stays inside L, so L(s) = −P_inner(s) K_z / s.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from zmp_balance.control.design import LqDesign
from zmp_balance.control.model import LinearSystem

__all__ = [
    "SensitivityPeak",
    "band_below_one",
    "band_edge",
    "loop_transfer_system",
    "poisson_integral",
    "reference_to_zmp",
    "sensitivity",
    "sensitivity_peak",
    "sensitivity_rhp_zeros",
    "waterbed_exponent",
    "waterbed_lower_bound_db",
    "waterbed_lower_bound_db_for_zero",
]


def _db(x: float | np.ndarray) -> float | np.ndarray:
    return 20.0 * np.log10(x)


def _check_positive(name: str, value: float, unit: str) -> float:
    number = float(value)
    if not math.isfinite(number) or number <= 0.0:
        raise ValueError(f"{name} = {value!r}: must be a finite value > 0 {unit}")
    return number


def waterbed_exponent(omega_max: float, zero: float) -> float:
    """θ/(π − θ) with θ = 2 arctan(ω_max/q): ‖S‖∞ [dB] ≥ exponent × (−band peak [dB])."""
    omega_max = _check_positive("omega_max", omega_max, "rad/s")
    zero = _check_positive("zero", zero, "rad/s (a real right-half-plane zero)")
    # π − θ = 2 arctan(q/ω_max) exactly; computed so, it never rounds to 0 (1/0 for
    # ω_max/q > 1e16, e.g. --length 1e300, with π/2 − arctan(ω_max/q)).
    rest = math.atan(zero / omega_max)
    exponent = math.atan(omega_max / zero) / rest if rest > 0.0 else math.inf
    if not math.isfinite(exponent):
        raise ValueError(f"omega_max / zero = {omega_max:g} / {zero:g}: the exponent of the "
                         f"bound is not finite in double precision")
    return exponent


def waterbed_lower_bound_db_for_zero(omega_max: float, s_band_db: float, zero: float) -> float:
    """Lower bound of ‖S‖∞ [dB] for a plant with a real RHP zero ``zero`` [rad/s].

    ``s_band_db``: the peak of |S| over [0, omega_max] in dB; it must be < 0 dB. At 0 dB or
    above the Poisson argument gives nothing beyond the trivial ‖S‖∞ ≥ band peak, so a
    non-negative value is rejected (ValueError) as the likely sign slip it is.
    """
    band = float(s_band_db)
    if not math.isfinite(band) or band >= 0.0:
        raise ValueError(f"s_band_db = {s_band_db!r}: must be a finite level < 0 dB (the peak "
                         f"of |S| on [0, omega_max]); at >= 0 dB the bound is trivial")
    return waterbed_exponent(omega_max, zero) * (-band)


def waterbed_lower_bound_db(omega_max: float, s_band_db: float, length: float,
                            g: float = 9.81) -> float:
    """Eq. (6), re-derived: lower bound of ‖S‖∞ [dB] for the one-mass model of ``length`` [m].

    omega_max [rad/s] > 0: end of the band [0, ω_max] where |S| ≤ 10^(s_band_db/20);
    s_band_db < 0 dB; g [m/s²] > 0. The zero is q = √(g/l).
    """
    length = _check_positive("length", length, "m")
    g = _check_positive("g", g, "m/s^2")
    return waterbed_lower_bound_db_for_zero(omega_max, s_band_db, math.sqrt(g / length))


# --------------------------------------------------------------------------------------------
# A designed loop


def reference_to_zmp(design: LqDesign) -> LinearSystem:
    """T: closed loop p_ref → p of a continuous servo design (u = −K x, ż = p_ref − p)."""
    if design.dt is not None:
        raise ValueError("sensitivity is defined here for a continuous design (rate_hz=None)")
    sys = design.servo.system
    n = sys.n_states
    e = np.zeros((n, 1))
    e[design.servo.z_index, 0] = 1.0
    return LinearSystem(A=sys.A - sys.B @ design.K, B=e, C=sys.C - sys.D @ design.K,
                        D=np.zeros((1, 1)))


def loop_transfer_system(design: LqDesign) -> LinearSystem:
    """L: the open loop e → p with the loop broken at the ZMP error e (the integrator input)."""
    t = reference_to_zmp(design)
    # Remove the p feedback into ż: the z row of A − B K carries −(C − D K).
    return LinearSystem(A=t.A + t.B @ t.C, B=t.B, C=t.C, D=t.D)


def sensitivity(design: LqDesign, omegas: np.ndarray | float) -> np.ndarray:
    """S(jω) = 1 − T(jω) at ``omegas`` [rad/s]: the transfer p_ref → e = p_ref − p."""
    t = reference_to_zmp(design)
    w = np.atleast_1d(np.asarray(omegas, dtype=float))
    return 1.0 - _siso_response(t, 1j * w)


def _siso_response(system: LinearSystem, points: np.ndarray) -> np.ndarray:
    """C (sI − A)⁻¹ B + D of a SISO system at many points, in one batched solve."""
    n = system.n_states
    pencil = points[:, None, None] * np.eye(n) - system.A
    rhs = np.broadcast_to(system.B.astype(complex), (points.size, n, 1))
    return (system.C @ np.linalg.solve(pencil, rhs))[:, 0, 0] + system.D[0, 0]


def sensitivity_rhp_zeros(design: LqDesign) -> np.ndarray:
    """Zeros of S in the closed right half plane: the poles of L there (S = 1/(1 + L))."""
    poles = np.linalg.eigvals(loop_transfer_system(design).A)
    return poles[poles.real > 1e-9]


def poisson_integral(design: LqDesign, zero: float) -> tuple[float, float]:
    """(∫₀^∞ log|S(jω)| 2q/(q²+ω²) dω, π log|S_ap(q)⁻¹|) for a real zero q > 0.

    Computed with ω = q tan(φ/2), which maps the weighted integral to ∫₀^π log|S| dφ
    (Gauss–Legendre on a grid dense near φ = 0, where log|S| has its integrable singularity).
    The two agree when T(q) = 0 (the plant has the RHP zero q).
    """
    q = _check_positive("zero", zero, "rad/s")
    edges = np.concatenate([[0.0], np.geomspace(1e-9, math.pi, 400)])
    nodes, weights = np.polynomial.legendre.leggauss(16)
    total = 0.0
    for lo, hi in itertools.pairwise(edges):
        # Gauss nodes never reach φ = π (ω = ∞), where log|S| → 0 anyway.
        phi = 0.5 * (hi - lo) * nodes + 0.5 * (hi + lo)
        values = np.log(np.abs(sensitivity(design, q * np.tan(0.5 * phi))))
        total += 0.5 * (hi - lo) * float(np.dot(weights, values))
    zeros = sensitivity_rhp_zeros(design)
    s_ap = np.prod([(q - z) / (q + np.conj(z)) for z in zeros]) if zeros.size else 1.0
    return total, float(-math.pi * math.log(abs(s_ap))) + 0.0


@dataclass(frozen=True)
class SensitivityPeak:
    """‖S‖∞ of a loop: ``peak`` (absolute), ``peak_db``, at ``omega`` [rad/s]."""

    peak: float
    peak_db: float
    omega: float


def _grid(lo: float = 1e-3, hi: float = 1e3, n: int = 3000) -> np.ndarray:
    return np.geomspace(lo, hi, n)


def sensitivity_peak(design: LqDesign, omegas: np.ndarray | None = None) -> SensitivityPeak:
    """‖S‖∞ on a log grid (default 1e-3..1e3 rad/s), refined around the grid maximum."""
    import scipy.optimize

    w = _grid() if omegas is None else np.asarray(omegas, dtype=float)
    mags = np.abs(sensitivity(design, w))
    k = int(np.argmax(mags))
    lo, hi = w[max(k - 1, 0)], w[min(k + 1, w.size - 1)]
    best_w, best = float(w[k]), float(mags[k])
    if hi > lo:
        res = scipy.optimize.minimize_scalar(
            lambda x: -float(np.abs(sensitivity(design, x))[0]), bounds=(lo, hi),
            method="bounded", options={"xatol": 1e-9 * hi})
        if -res.fun > best:
            best_w, best = float(res.x), float(-res.fun)
    return SensitivityPeak(best, float(_db(best)), best_w)


def band_below_one(design: LqDesign, omegas: np.ndarray | None = None) -> np.ndarray:
    """The frequencies of ``omegas`` (default log grid 1e-3..1e3 rad/s) where |S(jω)| < 1."""
    w = _grid() if omegas is None else np.asarray(omegas, dtype=float)
    return w[np.abs(sensitivity(design, w)) < 1.0]


def band_edge(design: LqDesign) -> float:
    """First frequency [rad/s] where |S| rises to 1: the low band [0, ω_b) has |S| < 1."""
    import scipy.optimize

    w = _grid()
    above = np.nonzero(np.abs(sensitivity(design, w)) >= 1.0)[0]
    if above.size == 0:
        return math.inf
    k = int(above[0])
    if k == 0:
        return 0.0
    return float(scipy.optimize.brentq(
        lambda x: float(np.abs(sensitivity(design, x))[0]) - 1.0, w[k - 1], w[k], xtol=1e-12))
