"""Head-to-head: the same LQ servo on the one-mass model (eq. 4) and on the two-mass one (eq. 7).

The paper argues that the one-mass loop must undershoot and the two-mass loop need not; this
module measures it on the same ZMP step, over a sweep of tunings.

Time-domain bound for a real RHP zero (Middleton, "Trade-offs in linear control system design",
Automatica 1991; Goodwin, Graebe and Salgado, "Control System Design", ch. 8). Let the closed
loop be internally stable and T the transfer p_ref → p. A real plant zero q > 0 is a zero of T
for every LTI controller (cancelling it would need an unstable controller pole); for the one-mass
plant q = √(g/l). For a step of size r at t = 0 the Laplace transform of p converges at s = q,
so

    ∫₀^∞ e^{−qt} p(t) dt = T(q) r / q = 0     (equivalently ∫₀^∞ e^{−qt} e(t) dt = r / q).

Let U be the undershoot (p(t) ≥ −U for all t, sign taken along the step) and t_s the δ-settling
time (p(t) ≥ (1 − δ) r for t ≥ t_s). Splitting the integral at t_s,

    0 ≥ −U (1 − e^{−q t_s}) / q + (1 − δ) r e^{−q t_s} / q,

hence U ≥ (1 − δ) r / (e^{q t_s} − 1): however the loop is tuned, and growing exponentially as
the settling gets faster. We use δ = 0.02 and the simulated 2 % settling time.

The two-mass plant has no finite zeros (:mod:`zmp_balance.analysis.zeros`), so no such bound
forces its undershoot; but a particular gain can still put a zero of T in the right half
plane. With the
paper's weights it does: at t = 0⁺ the state is still 0 and u = −K_z z with z ≈ r t, so the ZMP
starts as p ≈ D u = −(D K_z) r t. K_z = [−41.1, 123.7] (ankle forward, waist back) gives
D K_z = +1.78 > 0: the first input pushes the ZMP backward through the feedthrough D u, until the
inputs reverse (≈ 0.8 s) — the paper's "alteration in direction of the input" (Fig. 7(d),
≈ 0.014 m). In transfer-function terms T has relative degree 1 with first Markov parameter
−D K_z < 0 while T(0) = 1, hence an odd number of real RHP zeros: one at +3.25 rad/s. It is the
controller's zero, not the plant's: it moves with the weights. Penalising the direct term,
R̃ → R̃ + ρ Dᵀ D, steers the first input toward the null space of D (where p ≈ C1 θ moves
forward at once), drives −D K_z toward 0, pushes the zero to the right and the undershoot toward
zero at a comparable rise time; the price is upper-body motion (θ2).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from zmp_balance.analysis.simulation import Reference, simulate_linear
from zmp_balance.analysis.zeros import transmission_zeros
from zmp_balance.control.design import (
    LqDesign,
    LqWeights,
    one_mass_servo_design,
    two_mass_servo_design,
)
from zmp_balance.control.model import RobotParameters, two_mass_output_matrices

__all__ = [
    "ComparisonRow",
    "DiscretizationRow",
    "closed_loop_rhp_zeros",
    "discretization_report",
    "direct_term_weights",
    "head_to_head",
    "initial_zmp_slope",
    "input_reversal_time",
    "physics_rate_for",
    "undershoot_lower_bound",
]


def undershoot_lower_bound(zero: float, settling_time: float, step: float = 0.1,
                           delta: float = 0.02) -> float:
    """(1 − δ) |step| / (e^{q t_s} − 1) [m]: least undershoot of a stable loop whose T has the
    real zero ``zero`` = q > 0 [rad/s], settling to within δ·|step| by ``settling_time`` [s]."""
    q, ts = float(zero), float(settling_time)
    if not (math.isfinite(q) and q > 0.0):
        raise ValueError(f"zero = {zero!r}: must be a real right-half-plane zero > 0 rad/s")
    if not (math.isfinite(ts) and ts >= 0.0):
        raise ValueError(f"settling_time = {settling_time!r}: must be >= 0 s")
    if not 0.0 <= delta < 1.0:
        raise ValueError(f"delta = {delta!r}: must be in [0, 1)")
    if ts == 0.0:
        return math.inf
    return (1.0 - delta) * abs(step) / math.expm1(q * ts)


def _reference_to_zmp(design: LqDesign):
    from zmp_balance.analysis.waterbed import reference_to_zmp

    return reference_to_zmp(design)


def closed_loop_rhp_zeros(design: LqDesign) -> tuple[float, ...]:
    """Real zeros > 0 of T (p_ref → p) of a continuous design, ascending [rad/s]."""
    zeros = np.atleast_1d(transmission_zeros(_reference_to_zmp(design))).astype(complex)
    real = zeros[(np.abs(zeros.imag) < 1e-9 * (1 + np.abs(zeros))) & (zeros.real > 1e-9)]
    return tuple(sorted(float(z.real) for z in real))


def initial_zmp_slope(design: LqDesign) -> float:
    """dp/dt at t = 0⁺ per metre of step: −D K_z (the first Markov parameter of T)."""
    sys = design.servo.system
    return float(-(sys.D @ design.K[:, design.servo.z_index])[0])


def input_reversal_time(t: np.ndarray, u: np.ndarray, column: int = 0) -> float:
    """First time [s] the input ``column`` changes sign after leaving 0 (nan if never)."""
    values = u[:, column]
    scale = float(np.max(np.abs(values))) if values.size else 0.0
    moving = np.nonzero(np.abs(values) > 1e-6 * scale)[0]
    if scale == 0.0 or moving.size == 0:
        return math.nan
    first = moving[0]
    sign = math.copysign(1.0, values[first])
    flipped = np.nonzero(values[first:] * sign < 0.0)[0]
    return float(t[first + flipped[0]]) if flipped.size else math.nan


def direct_term_weights(robot: RobotParameters, base: LqWeights, rho: float) -> LqWeights:
    """``base`` with R̃ + ρ Dᵀ D: penalises the part of u that moves the ZMP through D u."""
    if not (math.isfinite(rho) and rho >= 0.0):
        raise ValueError(f"rho = {rho!r}: must be finite and >= 0")
    _, d = two_mass_output_matrices(robot)
    return LqWeights(W=base.W, Q_tilde=base.Q_tilde, R_tilde=base.R_tilde + rho * d.T @ d)


@dataclass(frozen=True)
class ComparisonRow:
    """One tuning on the step. Lengths m, times s, angles rad.

    ``settling_time``: None if the loop has not settled by the end of the run.
    ``bound_one_mass``: the least undershoot ANY one-mass loop settling as fast as this one
    must show ((1 − δ) r / (e^{q t_s} − 1), q = √(g/l1)); it binds the one-mass rows only, and
    is 0 for a loop that has not settled (t_s → ∞ bounds nothing).
    ``rhp_zeros``: real RHP zeros of this loop's T (pinned at √(g/l) for one mass; the
    controller's own for two masses). ``initial_slope``: −D K_z [1/s], dp/dt at 0⁺ per metre.
    """

    model: str
    tuning: str
    undershoot: float
    rise_time: float
    settling_time: float | None
    theta2_peak: float
    u_peak: float
    bound_one_mass: float
    rhp_zeros: tuple[float, ...]
    initial_slope: float

    @property
    def bound_ratio(self) -> float:
        """undershoot / bound_one_mass (>= 1 for every one-mass row)."""
        if self.bound_one_mass == 0.0:
            return math.inf
        return self.undershoot / self.bound_one_mass

    def as_dict(self) -> dict[str, object]:
        out = asdict(self)
        out["rhp_zeros"] = list(self.rhp_zeros)
        out["bound_ratio"] = self.bound_ratio
        return out


def _row(model: str, tuning: str, design: LqDesign, q: float, step: float, duration: float,
         dt: float) -> ComparisonRow:
    result = simulate_linear(design, Reference("step", step), duration=duration, dt=dt)
    m = result.metrics
    assert m is not None
    return ComparisonRow(
        model=model, tuning=tuning, undershoot=m.undershoot, rise_time=m.rise_time,
        settling_time=m.settling_time, theta2_peak=m.theta2_peak, u_peak=max(m.u_peak),
        bound_one_mass=(0.0 if m.settling_time is None
                        else undershoot_lower_bound(q, m.settling_time, step)),
        rhp_zeros=closed_loop_rhp_zeros(design), initial_slope=initial_zmp_slope(design))


ONE_MASS_W = (10.0, 100.0, 1000.0, 10000.0)
ONE_MASS_QZ = (500.0, 5000.0, 50000.0)
TWO_MASS_TUNINGS: tuple[tuple[str, float, float, float], ...] = (
    # (label, W, Q~_z, rho): Q~ otherwise the paper's diag[1, 1, 0.01, 0.01, ., 1].
    ("paper", 1000.0, 5000.0, 0.0),
    ("paper, rho=1e4", 1000.0, 5000.0, 1e4),
    ("paper, rho=1e5", 1000.0, 5000.0, 1e5),
    ("paper, rho=1e6", 1000.0, 5000.0, 1e6),
    ("qz=5e4", 1000.0, 5e4, 0.0),
    ("qz=5e4, rho=1e4", 1000.0, 5e4, 1e4),
    ("qz=5e4, rho=1e5", 1000.0, 5e4, 1e5),
    ("qz=5e4, rho=1e6", 1000.0, 5e4, 1e6),
)


def head_to_head(robot: RobotParameters | None = None, step: float = 0.1,
                 duration: float = 20.0, dt: float = 1e-3,
                 one_mass_w: Iterable[float] = ONE_MASS_W,
                 one_mass_qz: Iterable[float] = ONE_MASS_QZ,
                 two_mass_tunings: Sequence[tuple[str, float, float, float]] = TWO_MASS_TUNINGS,
                 ) -> list[ComparisonRow]:
    """The table: one-mass servo (length l1) over W × Q̃_z, then two-mass tunings.

    One-mass weights: Q̃ = diag[1, 0.01, Q̃_z] on [θ, θ̇, z], R̃ = 1 (the paper's values for the
    shared states). Two-mass: the paper's Q̃, R̃ with the listed W, Q̃_z and direct-term
    penalty ρ (see :func:`direct_term_weights`).
    """
    robot = robot or RobotParameters()
    q = math.sqrt(robot.g / robot.l1)
    rows = []
    one_mass_qz = tuple(one_mass_qz)
    for w in one_mass_w:
        for qz in one_mass_qz:
            design = one_mass_servo_design(robot.l1, robot.g, W=w, q_tilde=(1.0, 0.01, qz))
            rows.append(_row("one-mass", f"W={w:g}, qz={qz:g}", design, q, step, duration, dt))
    for label, w, qz, rho in two_mass_tunings:
        base = LqWeights(W=w, Q_tilde=[1.0, 1.0, 0.01, 0.01, qz, 1.0], R_tilde=[1.0, 0.01])
        design = two_mass_servo_design(robot, direct_term_weights(robot, base, rho))
        rows.append(_row("two-mass", label, design, q, step, duration, dt))
    return rows


# --------------------------------------------------------------------------------------------
# Sampled design against the continuous one (issue item 6)


def physics_rate_for(rate_hz: float, minimum_hz: float = 1000.0) -> float:
    """The smallest integer multiple of ``rate_hz`` that is >= ``minimum_hz``: the plant step
    of :func:`~zmp_balance.analysis.simulation.simulate_sampled` must divide the control period."""
    rate = float(rate_hz)
    if not (math.isfinite(rate) and rate > 0.0):
        raise ValueError(f"rate_hz = {rate_hz!r}: must be a finite rate > 0 in Hz")
    return rate * max(1, math.ceil(minimum_hz / rate - 1e-9))


@dataclass(frozen=True)
class DiscretizationRow:
    """The sampled design at ``rate_hz`` against the continuous one.

    ``gain_change``: ‖K_d − K_c‖_F / ‖K_c‖_F. ``linear``: step metrics of the sampled controller
    on the linear plant (the sampling effect alone); ``nonlinear``: on the nonlinear ZMP.
    ``d_rise``, ``d_settling``, ``d_undershoot``: ``linear`` minus the continuous loop's
    (``d_settling`` None when either has not settled by the end of the run).
    """

    rate_hz: float
    gain_change: float
    linear: dict[str, object]
    nonlinear: dict[str, object]
    d_rise: float
    d_settling: float | None
    d_undershoot: float


def discretization_report(robot: RobotParameters | None = None, weights: LqWeights | None = None,
                          rates: Iterable[float] = (100.0, 200.0, 500.0, 1000.0),
                          step: float = 0.1, duration: float = 10.0,
                          limits: tuple[float, float] = (math.inf, math.inf)
                          ) -> tuple[dict[str, object], list[DiscretizationRow]]:
    """(continuous linear-loop metrics, one row per rate) for the two-mass servo."""
    from zmp_balance.analysis.simulation import simulate_sampled

    robot = robot or RobotParameters()
    weights = weights or LqWeights()
    reference = Reference("step", step)
    continuous = two_mass_servo_design(robot, weights)
    base = simulate_linear(continuous, reference, duration=duration).metrics
    assert base is not None
    k_norm = float(np.linalg.norm(continuous.K))
    rows = []
    for rate in rates:
        design = two_mass_servo_design(robot, weights, rate_hz=rate)
        physics = physics_rate_for(rate)
        runs = {model: simulate_sampled(design, robot, reference, duration=duration, rate_hz=rate,
                                        physics_rate_hz=physics, zmp_model=model,
                                        limits=limits).metrics
                for model in ("linear", "nonlinear")}
        lin = runs["linear"]
        assert lin is not None and runs["nonlinear"] is not None
        rows.append(DiscretizationRow(
            rate_hz=float(rate),
            gain_change=float(np.linalg.norm(design.K - continuous.K)) / k_norm,
            linear=lin.as_dict(), nonlinear=runs["nonlinear"].as_dict(),
            d_rise=lin.rise_time - base.rise_time,
            d_settling=(None if lin.settling_time is None or base.settling_time is None
                        else lin.settling_time - base.settling_time),
            d_undershoot=lin.undershoot - base.undershoot))
    return base.as_dict(), rows
