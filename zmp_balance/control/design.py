"""Servo augmentation (eq. 10) and LQ design with output weighting (eq. 11-12).

The augmented state is x = [q, z, v] with z = ∫(p_ref − p) dt and v = ∫θ2 dt (eq. 10). The
cost J = ∫ p W p + xᵀ Q̃ x + uᵀ R̃ u dt, with p = C x + D u, expands to

    J = ∫ xᵀ Q x + 2 xᵀ S u + uᵀ R u dt,
    Q = Cᵀ W C + Q̃,   R = Dᵀ W D + R̃,   S = Cᵀ W D,

and has an optimum when R > 0 and Q − S R⁻¹ Sᵀ ≥ 0 (eq. 12). The optimal law is u = −K x with
K = R⁻¹ (Bᵀ P + Sᵀ), P solving the Riccati equation with cross term

    Aᵀ P + P A − (P B + S) R⁻¹ (Bᵀ P + Sᵀ) + Q = 0.

:func:`discrete_lq_servo` designs for a sampled controller: zero-order hold on the augmented
plant and the same continuous cost integrated exactly over one period (Van Loan), so the cross
term is kept and the design converges to the continuous one as the period shrinks.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from zmp_balance.control.model import (
    ROBOT_FIELDS,
    LinearSystem,
    RobotParameters,
    decades_from,
    one_mass_model,
    two_mass_model,
)
from zmp_balance.errors import ParameterError, non_negative

__all__ = [
    "DEFAULT_CONTROL_RATE_HZ",
    "INPUT_NAMES",
    "LqWeights",
    "DesignOverflowError",
    "STATE_NAMES",
    "LqDesign",
    "LqDesignError",
    "ServoPlant",
    "augment_servo",
    "discrete_lq_servo",
    "lq_servo",
    "parse_weight_matrix",
    "one_mass_servo_design",
    "output_weighted_cost",
    "riccati_residual",
    "two_mass_servo_design",
]

DEFAULT_CONTROL_RATE_HZ = 500.0
"""The control rate [Hz] the defaults are designed and measured at (the ``control_rate_hz``
default); an out-of-scale design is blamed on another rate only if this one fixes it."""

STATE_NAMES = ("theta1", "theta2", "dtheta1", "dtheta2", "z", "v")
INPUT_NAMES = ("ddtheta1", "ddtheta2")


def parse_weight_matrix(name: str, value: Any, size: int, *, positive_definite: bool = False
                        ) -> np.ndarray:
    """A weight from a flat list: ``size`` diagonal entries or ``size*size`` row-major entries.

    The result is symmetric and positive semidefinite (definite if asked), else ParameterError.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a list of numbers") from None
    if array.ndim == 2:
        if array.shape != (size, size):
            raise ParameterError(name, value, f"must be {size}x{size}, got {array.shape[0]}x"
                                              f"{array.shape[1]}")
        matrix = array
    elif array.ndim == 1 and array.size == size:
        matrix = np.diag(array)
    elif array.ndim == 1 and array.size == size * size:
        matrix = array.reshape(size, size)
    else:
        raise ParameterError(name, value, f"must have {size} (diagonal) or {size * size} "
                                          f"(row-major {size}x{size}) elements, got {array.size}")
    if not np.all(np.isfinite(matrix)):
        raise ParameterError(name, value, "every element must be finite")
    scale = max(1.0, float(np.max(np.abs(matrix))))
    if not np.allclose(matrix, matrix.T, rtol=0.0, atol=1e-12 * scale):
        raise ParameterError(name, value, "must be symmetric")
    min_eig = float(np.min(np.linalg.eigvalsh(matrix)))
    if positive_definite and min_eig <= 0.0:
        raise ParameterError(name, value, f"must be positive definite (smallest eigenvalue "
                                          f"{min_eig:.3g})")
    if min_eig < -1e-12 * scale:
        raise ParameterError(name, value, f"must be positive semidefinite (smallest eigenvalue "
                                          f"{min_eig:.3g})")
    matrix.setflags(write=False)
    return matrix


@dataclass(frozen=True)
class LqWeights:
    """Weights of the output-weighted LQ cost, eq. (11).

    J = ∫ p W p + xᵀ Q̃ x + uᵀ R̃ u dt, with x = [θ1, θ2, θ̇1, θ̇2, z, v] and u = [θ̈1, θ̈2].
    ``Q_tilde`` and ``R_tilde`` accept diagonals or full matrices. The defaults are the paper's:
    W = 1000, Q̃ = diag[1, 1, 0.01, 0.01, 5000, 1], R̃ = diag[1, 0.01].
    """

    W: float = 1000.0
    Q_tilde: Any = field(default_factory=lambda: [1.0, 1.0, 0.01, 0.01, 5000.0, 1.0])
    R_tilde: Any = field(default_factory=lambda: [1.0, 0.01])

    def __post_init__(self) -> None:
        object.__setattr__(self, "W", non_negative("weights.W", self.W))
        q = np.asarray(self.Q_tilde, dtype=float)
        r = np.asarray(self.R_tilde, dtype=float)
        n = q.shape[0] if q.ndim == 2 else _side(q.size)
        m = r.shape[0] if r.ndim == 2 else _side(r.size)
        object.__setattr__(self, "Q_tilde", parse_weight_matrix("weights.Q_tilde", q, n))
        object.__setattr__(self, "R_tilde", parse_weight_matrix("weights.R_tilde", r, m))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LqWeights):
            return NotImplemented
        return (self.W == other.W and np.array_equal(self.Q_tilde, other.Q_tilde)
                and np.array_equal(self.R_tilde, other.R_tilde))

    __hash__ = None  # type: ignore[assignment]


def _side(size: int) -> int:
    """Side of a weight given as a flat list: a diagonal unless the size is a perfect square > 1
    that only a full matrix explains (4 for 2x2, 36 for 6x6, 9 for 3x3)."""
    root = math.isqrt(size)
    return root if root * root == size and size in (4, 9, 36) else size


class LqDesignError(ValueError):
    """The weights admit no LQ solution; the message names the violated condition."""


class DesignOverflowError(LqDesignError):
    """An intermediate of the design (cost, sampled cost, Riccati solution, gain) is not finite
    in double precision: some parameter is out of scale. :func:`two_mass_servo_design` turns it
    into a ParameterError naming that parameter."""


def _require_finite(what: str, *arrays: np.ndarray) -> None:
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise DesignOverflowError(f"{what} is not finite in double precision")


@dataclass(frozen=True)
class ServoPlant:
    """Augmented plant of eq. (10) and the ZMP output p = C x + D u used by the cost.

    ``system.C``/``system.D`` give p (not the paper's y = z, which only names the tracked
    integral); ``z_index`` and ``v_index`` locate the integrators (``v_index`` is None for
    the one-mass servo, which has no upper body).
    """

    system: LinearSystem
    z_index: int
    v_index: int | None


def augment_servo(plant: LinearSystem, angle_index: int | None = 1) -> ServoPlant:
    """Eq. (10): append z = ∫(p_ref − p) dt and, if ``angle_index`` is given, v = ∫q[i] dt.

    ż = −C q − D u (+ p_ref, the exogenous input, left out of A and B), v̇ = 1₂ q.
    """
    if plant.n_outputs != 1:
        raise ValueError(f"plant must have one output (the ZMP p), has {plant.n_outputs}")
    n, m = plant.n_states, plant.n_inputs
    rows = [np.hstack([plant.A, np.zeros((n, 1))]), np.hstack([-plant.C, np.zeros((1, 1))])]
    b_rows = [plant.B, -plant.D]
    if angle_index is not None:
        if not 0 <= angle_index < n:
            raise ValueError(f"angle_index {angle_index} outside the plant state (0..{n - 1})")
        selector = np.zeros((1, n + 1))
        selector[0, angle_index] = 1.0
        rows = [np.hstack([r, np.zeros((r.shape[0], 1))]) for r in rows]
        rows.append(np.hstack([selector, np.zeros((1, 1))]))
        b_rows.append(np.zeros((1, m)))
    a = np.vstack(rows)
    extra = a.shape[0] - n
    c = np.hstack([plant.C, np.zeros((1, extra))])
    system = LinearSystem(A=a, B=np.vstack(b_rows), C=c, D=plant.D)
    return ServoPlant(system, z_index=n, v_index=None if angle_index is None else n + 1)


def output_weighted_cost(servo: ServoPlant, weights: LqWeights
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q, R, S of eq. (11) from W, Q̃, R̃; checks sizes, R > 0 and Q − S R⁻¹ Sᵀ ≥ 0 (eq. 12)."""
    sys = servo.system
    n, m = sys.n_states, sys.n_inputs
    if weights.Q_tilde.shape != (n, n):
        raise LqDesignError(f"Q_tilde must be {n}x{n} for this servo, got "
                            f"{weights.Q_tilde.shape[0]}x{weights.Q_tilde.shape[1]}")
    if weights.R_tilde.shape != (m, m):
        raise LqDesignError(f"R_tilde must be {m}x{m} for this servo, got "
                            f"{weights.R_tilde.shape[0]}x{weights.R_tilde.shape[1]}")
    w = weights.W
    with np.errstate(all="ignore"):  # overflow is checked just below
        q = w * sys.C.T @ sys.C + weights.Q_tilde
        r = w * sys.D.T @ sys.D + weights.R_tilde
        s = w * sys.C.T @ sys.D
        r = 0.5 * (r + r.T)
    _require_finite("the cost Q, R, S of eq. (11)", q, r, s)
    min_r = float(np.min(np.linalg.eigvalsh(r)))
    if min_r <= 1e-12 * max(1.0, float(np.max(np.abs(r)))):
        raise LqDesignError(f"R = D^T W D + R_tilde must be positive definite; smallest "
                            f"eigenvalue {min_r:.3g}")
    return 0.5 * (q + q.T), r, s


def existence_min_eigenvalue(q: np.ndarray, r: np.ndarray, s: np.ndarray) -> float:
    """Smallest eigenvalue of Q − S R⁻¹ Sᵀ; eq. (12) asks for it to be >= 0."""
    with np.errstate(all="ignore"):
        schur = q - s @ np.linalg.solve(r, s.T)
    _require_finite("Q - S R^-1 S^T of eq. (12)", schur)
    return float(np.min(np.linalg.eigvalsh(0.5 * (schur + schur.T))))


@dataclass(frozen=True)
class LqDesign:
    """Result of an LQ servo design: u = −K x.

    K: gain (m×n, rows u, columns x). P: Riccati solution. closed_loop_poles: eigenvalues of
    A − B K (s-plane) or, for a discrete design, of Ad − Bd K (z-plane); ``poles_s`` always gives
    s-plane values (log(z)/dt for a discrete design). existence_min_eig: eq. (12)'s margin.
    dt: control period [s], None for a continuous design.
    """

    K: np.ndarray
    P: np.ndarray
    closed_loop_poles: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    S: np.ndarray
    existence_min_eig: float
    servo: ServoPlant
    weights: LqWeights
    dt: float | None = None
    Ad: np.ndarray | None = None
    Bd: np.ndarray | None = None
    Qd: np.ndarray | None = None
    Rd: np.ndarray | None = None
    Sd: np.ndarray | None = None

    @property
    def poles_s(self) -> np.ndarray:
        if self.dt is None:
            return self.closed_loop_poles
        return np.log(self.closed_loop_poles.astype(complex)) / self.dt

    @property
    def is_stable(self) -> bool:
        if self.dt is None:
            return bool(np.all(self.closed_loop_poles.real < 0.0))
        return bool(np.all(np.abs(self.closed_loop_poles) < 1.0))


def _check_existence(q: np.ndarray, r: np.ndarray, s: np.ndarray) -> float:
    min_eig = existence_min_eigenvalue(q, r, s)
    if min_eig < -1e-9 * max(1.0, float(np.max(np.abs(q)))):
        raise LqDesignError(f"Q - S R^-1 S^T must be positive semidefinite (eq. 12); smallest "
                            f"eigenvalue {min_eig:.3g}")
    return min_eig


def _solve(solver, *args, **kwargs) -> np.ndarray:
    try:
        p = solver(*args, **kwargs)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise LqDesignError(f"Riccati equation has no stabilising solution ({error}); check "
                            f"that the weights make every mode observable") from None
    _require_finite("the Riccati solution P", p)
    return 0.5 * (p + p.T)


def _gain(r: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """K = r⁻¹ rhs, finite, else LqDesignError (not numpy's LinAlgError)."""
    try:
        with np.errstate(all="ignore"):
            k = np.linalg.solve(r, rhs)
    except np.linalg.LinAlgError as error:
        raise LqDesignError(f"gain K: {error}") from None
    _require_finite("the gain K", k)
    return k


def lq_servo(servo: ServoPlant, weights: LqWeights) -> LqDesign:
    """Continuous-time LQ servo, eq. (11)-(12)."""
    q, r, s = output_weighted_cost(servo, weights)
    min_eig = _check_existence(q, r, s)
    a, b = servo.system.A, servo.system.B
    p = _solve(scipy.linalg.solve_continuous_are, a, b, q, r, s=s)
    k = _gain(r, b.T @ p + s.T)
    poles = np.linalg.eigvals(a - b @ k)
    if not np.all(poles.real < 0.0):
        raise LqDesignError(f"closed loop is not stable (max real part {poles.real.max():.3g})")
    return LqDesign(K=k, P=p, closed_loop_poles=poles, Q=q, R=r, S=s,
                    existence_min_eig=min_eig, servo=servo, weights=weights)


def zoh_cost(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, s: np.ndarray,
             dt: float) -> tuple[np.ndarray, ...]:
    """Ad, Bd and the exact sampled cost Qd, Rd, Sd of ∫ over one ZOH period (Van Loan)."""
    n, m = b.shape
    f = np.zeros((n + m, n + m))
    f[:n, :n], f[:n, n:] = a, b
    z = np.block([[q, s], [s.T, r]])
    big = np.block([[-f.T, z], [np.zeros_like(f), f]]) * dt
    e = scipy.linalg.expm(big)
    phi = e[n + m:, n + m:]
    integral = phi.T @ e[: n + m, n + m:]
    integral = 0.5 * (integral + integral.T)
    return (phi[:n, :n], phi[:n, n:], integral[:n, :n], integral[n:, n:], integral[:n, n:])


def discrete_lq_servo(servo: ServoPlant, weights: LqWeights, rate_hz: float) -> LqDesign:
    """Sampled LQ servo for a controller at ``rate_hz`` (ZOH, cost integrated over a period)."""
    rate = float(rate_hz)
    if not np.isfinite(rate) or rate <= 0.0:
        raise ValueError(f"rate_hz = {rate_hz!r}: must be a finite rate > 0 in Hz")
    dt = 1.0 / rate
    q, r, s = output_weighted_cost(servo, weights)
    min_eig = _check_existence(q, r, s)
    with np.errstate(all="ignore"):
        ad, bd, qd, rd, sd = zoh_cost(servo.system.A, servo.system.B, q, r, s, dt)
    _require_finite("the sampled cost (ZOH over one period)", ad, bd, qd, rd, sd)
    p = _solve(scipy.linalg.solve_discrete_are, ad, bd, qd, rd, s=sd)
    with np.errstate(all="ignore"):
        k = _gain(rd + bd.T @ p @ bd, bd.T @ p @ ad + sd.T)
    poles = np.linalg.eigvals(ad - bd @ k)
    if not np.all(np.abs(poles) < 1.0):
        raise LqDesignError(
            f"sampled closed loop is not stable (max |z| {np.abs(poles).max():.4g})")
    return LqDesign(K=k, P=p, closed_loop_poles=poles, Q=q, R=r, S=s, existence_min_eig=min_eig,
                    servo=servo, weights=weights, dt=dt, Ad=ad, Bd=bd, Qd=qd, Rd=rd, Sd=sd)


def two_mass_servo_design(robot: RobotParameters | None = None,
                          weights: LqWeights | None = None,
                          rate_hz: float | None = None) -> LqDesign:
    """The paper's controller: two-mass model (eq. 7), servo (eq. 10), LQ (eq. 11-12).

    Continuous when ``rate_hz`` is None, else the sampled design at that rate.
    """
    robot = robot or RobotParameters()
    weights = weights or LqWeights()
    try:
        return _two_mass(robot, weights, rate_hz)
    except DesignOverflowError as error:
        raise _blame(robot, weights, rate_hz, error) from None


def _two_mass(robot: RobotParameters, weights: LqWeights, rate_hz: float | None) -> LqDesign:
    servo = augment_servo(two_mass_model(robot), angle_index=1)
    if rate_hz is None:
        return lq_servo(servo, weights)
    return discrete_lq_servo(servo, weights, rate_hz)


def _scale(value: Any) -> float:
    """Size of a parameter for :func:`_blame`: |x|, or the largest |entry| of a weight."""
    return float(np.max(np.abs(np.asarray(value, dtype=float)), initial=0.0))


def _blame(robot: RobotParameters, weights: LqWeights, rate_hz: float | None,
           error: DesignOverflowError) -> ParameterError:
    """The parameter that makes the design overflow, as a one-line ParameterError.

    Each of robot.*, weights.* and control_rate_hz is put back to its default alone; of those
    that then let the design finish without overflow (stable or not), the one furthest from
    its default in decades is named; if none alone does, the one furthest from its default.
    """
    default_w = LqWeights()
    candidates: list[tuple[str, Any, Any, Callable[[], LqDesign]]] = []
    for name in ROBOT_FIELDS:
        default = RobotParameters.__dataclass_fields__[name].default
        candidates.append((f"robot.{name}", getattr(robot, name), default,
                           lambda n=name, d=default: _two_mass(
                               dataclasses.replace(robot, **{n: d}), weights, rate_hz)))
    for name in ("W", "Q_tilde", "R_tilde"):
        default = getattr(default_w, name)
        candidates.append((f"weights.{name}", getattr(weights, name), default,
                           lambda n=name, d=default: _two_mass(
                               robot, dataclasses.replace(weights, **{n: d}), rate_hz)))
    if rate_hz is not None:
        default = DEFAULT_CONTROL_RATE_HZ
        candidates.append(("control_rate_hz", rate_hz, default,
                           lambda d=default: _two_mass(robot, weights, d)))
    fixes = []
    for candidate in candidates:
        try:
            candidate[3]()
        except (DesignOverflowError, ParameterError):
            continue
        except LqDesignError:
            pass  # finite now, if not stabilising: this parameter was the overflow
        fixes.append(candidate)
    name, value, default, _ = max(fixes or candidates,
                                  key=lambda c: decades_from(_scale(c[1]), _scale(c[2])))
    shown = f"{default:g}" if isinstance(default, float) else str(_show_default(default))
    return ParameterError(name, value, f"out of scale: {error} (LQ design, eq. 11-12); the "
                                       f"default is {shown}")


def _show_default(value: Any) -> list[float]:
    array = np.asarray(value, dtype=float)
    return [float(x) for x in (np.diag(array) if array.ndim == 2 else array)]


def one_mass_servo_design(length: float = 1.0, g: float = 9.81, W: float = 1000.0,
                          q_tilde: tuple[float, float, float] = (1.0, 0.01, 5000.0),
                          r_tilde: float = 1.0, rate_hz: float | None = None) -> LqDesign:
    """The same LQ servo built on the one-mass model (eq. 4): x = [θ, θ̇, z], no v."""
    servo = augment_servo(one_mass_model(length, g), angle_index=None)
    weights = LqWeights(W=W, Q_tilde=list(q_tilde), R_tilde=[r_tilde])
    if rate_hz is None:
        return lq_servo(servo, weights)
    return discrete_lq_servo(servo, weights, rate_hz)


def riccati_residual(design: LqDesign) -> float:
    """Largest |entry| of the Riccati residual, relative to ‖Q‖; ~1e-12 for a correct P."""
    p, q, r, s = design.P, design.Q, design.R, design.S
    if design.dt is None:
        a, b = design.servo.system.A, design.servo.system.B
        residual = a.T @ p + p @ a - (p @ b + s) @ np.linalg.solve(r, b.T @ p + s.T) + q
        scale = np.max(np.abs(q))
    else:
        a, b, q, r, s = design.Ad, design.Bd, design.Qd, design.Rd, design.Sd
        gain = b.T @ p @ a + s.T
        residual = a.T @ p @ a - p - gain.T @ np.linalg.solve(r + b.T @ p @ b, gain) + q
        scale = np.max(np.abs(q))
    return float(np.max(np.abs(residual)) / max(scale, 1e-300))
