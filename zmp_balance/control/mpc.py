"""Support-aware balance: a linear MPC that keeps the ZMP it causes inside the foot (ROS-free).

The LQ servo (eq. 10-12, :mod:`zmp_balance.control.design`) does not know that the ZMP
p = C1 θ + D u (eq. 7) cannot leave the support interval: a real foot tips when it tries.
:class:`SupportMpc` has the calling form of
:meth:`zmp_balance.control.law.ServoController.step` and commands

    u_k = −K x_k + c_k,       x = [θ1, θ2, θ̇1, θ̇2, z, v]  (the discrete design's state),

where K is the sampled LQ gain and c the smallest correction (in the LQ cost's own metric) that
keeps the predicted ZMP inside ``support_interval`` less ``zmp_margin`` and the commands within
``acceleration_limits`` over ``horizon`` seconds.

Why the cost is the LQ cost. With the sampled stage cost ℓ(x, u) = xᵀQd x + 2 xᵀSd u + uᵀRd u
and P the DARE solution, completing the square gives, for any u,

    ℓ(x, u) + V(Ad x + Bd u) − V(x) = (u + K x)ᵀ H₁ (u + K x),   V(x) = xᵀ P x,
    H₁ = Rd + Bdᵀ P Bd,

so the N-step MPC cost Σ ℓ(x_k, u_k) + V(x_N) of the regulator equals V(x_0) + Σ c_kᵀ H₁ c_k.
Minimising Σ c_kᵀ H₁ c_k is the MPC with the LQ stage cost and the DARE solution as terminal
cost; with no constraint active its minimiser is c = 0, i.e. exactly the LQ law u = −K x
(test/control/test_mpc.py checks both against a directly summed cost). c is blocked (held over
``blocks`` of growing length) to keep the QP small; c = 0 after the last block, so the tail is
the LQ law and the constraints are checked on it too, out to ``horizon``.

Prediction. x_{k+1} = Φ x_k + Bd c_k + e_z dt r with Φ = Ad − Bd K and r the (clamped) reference
held (ż = r − p, eq. 10). The constraints are read at check points k (dense early, sparse
late): the ZMP right after the command, p_k = (C − D K) x_k + D c_k, and just before the next
one, C x_{k+1} + D u_k (between the two it is affine in t up to C1 u h²/2, < 0.1 mm), and u_k.
The state only moves the bounds, so the QP matrices are built once and the solver's workspace
(DAQP: active set kept between periods, i.e. warm-started) is reused.

Feasibility. Every constraint but the first command's limits is soft: one slack s_p ≥ 0 [m]
for the ZMP rows and one s_u ≥ 0 [rad/s²] for the later commands, with an exact (linear) plus
quadratic penalty, so a push beyond what the robot can recover still gets the best effort and
the QP is never infeasible. The first command's limits are hard (always satisfiable, c_0 is
free).

Planes. Each balanced plane (:class:`MpcPlane`: the sagittal plane's p = x, the lateral
plane's p = −y) is this two-mass servo with its own design, limits and prediction; the planes
are decoupled, so the cost is the sum of the planes' LQ costs. With the foot's rectangle (each
plane's ``support_interval``) the QP separates exactly into one QP per plane, each the
one-plane QP above. A convex support polygon in the floor frame (a_e X <= b_e, shrunk by
``zmp_margin`` along each unit normal) couples the two planes' corrections: one joint QP whose
polygon rows read the floor point (X, Y) = (sign_x p_x, sign_y p_y) of both planes' predicted
ZMPs at every check point (:class:`_PolygonQp`; docs/support_constraints.md, *Two planes*).

Fallback. A solver error, a non-optimal exit, a non-finite solution or a period's QP time
beyond ``time_budget`` gives the LQ law for that period (clipped to the limits) to the planes
of that QP, counted in each plane's :class:`MpcCounters`. The command is always finite and
within ``acceleration_limits``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from zmp_balance.control.design import LqDesign
from zmp_balance.control.law import ControlOutput, ServoController
from zmp_balance.control.model import RobotParameters, nonlinear_zmp, two_mass_output_matrices
from zmp_balance.control.options import ControllerConfig

__all__ = [
    "DEFAULT_BLOCKS",
    "DEFAULT_HORIZON",
    "DEFAULT_SLACK_WEIGHT",
    "DEFAULT_ZMP_MARGIN",
    "FailingSolver",
    "InjectedFailureError",
    "MpcCounters",
    "MpcPlane",
    "MpcPrediction",
    "PlaneMpc",
    "QpSolver",
    "SupportMpc",
    "build_prediction",
    "check_points",
    "convex_hull",
    "daqp_solver",
    "inradius",
    "polygon_half_planes",
    "support_mpc",
    "support_mpc_for",
]

DEFAULT_HORIZON = 1.2
"""Seconds over which the ZMP and command constraints are checked (about 3.5 / ω of the
default robot, ω = sqrt(g / z_com): a capture is decided within it)."""

DEFAULT_BLOCKS = (0.002, 0.004, 0.008, 0.016, 0.03, 0.05, 0.08, 0.12, 0.2, 0.3)
"""Durations [s] over which the correction c is held; c = 0 (the LQ law) after their sum
(the ``mpc.blocks`` default of the parameter schema)."""

DEFAULT_ZMP_MARGIN = 0.005
"""Distance [m] the predicted ZMP is kept inside the support (the ``mpc.zmp_margin`` default;
at most ``reference_margin`` − 0.002 m, docs/support_constraints.md)."""

DEFAULT_SLACK_WEIGHT = 1e4
"""Exact penalty [cost per m] of a soft-constraint violation (the ``mpc.slack_weight``
default): well above the multipliers a feasible correction needs (about 1e2 per m for the
default robot)."""


@dataclass
class MpcCounters:
    """Diagnostics a node publishes: ``periods`` stepped, ``active`` periods whose LQ prediction
    violated a constraint (the QP ran), ``solved`` QPs accepted, ``fallbacks`` periods that
    fell back to the LQ law (= ``failures`` + ``overruns``), ``slack_used`` periods whose
    solution relaxes a soft constraint (the push is beyond what the prediction can keep
    inside), ``last_fallback`` the status of the latest fallback, ``solve_times`` [s] of every
    QP (bounded: the last ``keep`` entries)."""

    periods: int = 0
    active: int = 0
    solved: int = 0
    fallbacks: int = 0
    failures: int = 0
    overruns: int = 0
    slack_used: int = 0
    last_status: str = "lq"
    last_fallback: str = ""
    solve_times: list[float] = field(default_factory=list)
    keep: int = 100_000
    max_solve_us: float = math.nan
    """Longest solve [µs] the diagnostics have reported so far (their running maximum)."""

    def record_time(self, seconds: float) -> None:
        if len(self.solve_times) >= self.keep:
            del self.solve_times[: self.keep // 2]
        self.solve_times.append(seconds)

    def percentiles(self) -> tuple[float, float, float]:
        """(p50, p99, max) of the solve times [s]; nan when no QP ran."""
        if not self.solve_times:
            return math.nan, math.nan, math.nan
        t = np.asarray(self.solve_times)
        return float(np.percentile(t, 50)), float(np.percentile(t, 99)), float(t.max())


@dataclass(frozen=True)
class MpcPrediction:
    """Constraint rows y = F x + e r + G c with bounds lo <= y <= hi (before slacks).

    ``zmp``: the ZMP rows; ``soft_p``/``soft_u``: rows on the first slack (ZMP and joint
    angles) / on the second (later commands); the rest, the first command's two rows, are hard.
    ``H`` (nc×nc) the cost Σ c_kᵀ H₁ c_k over the blocks.
    ``steps``: the check points k; ``block_steps``: steps per block.
    """

    F: np.ndarray
    e: np.ndarray
    G: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    zmp: np.ndarray
    soft_p: np.ndarray
    soft_u: np.ndarray
    H: np.ndarray
    steps: tuple[int, ...]
    block_steps: tuple[int, ...]


def check_points(n_steps: int) -> tuple[int, ...]:
    """Check points 0..n_steps: every step for the first 8, then about 8 % apart."""
    points = list(range(min(8, n_steps + 1)))
    k = 8.0
    while k <= n_steps:
        points.append(round(k))
        k *= 1.08
    if points[-1] != n_steps:
        points.append(n_steps)
    return tuple(sorted(set(points)))


def build_prediction(design: LqDesign, support: tuple[float, float],
                     limits: tuple[float, float], margin: float,
                     horizon: float = DEFAULT_HORIZON,
                     blocks: Sequence[float] = DEFAULT_BLOCKS,
                     joint_bounds: Sequence[float] | None = None) -> MpcPrediction:
    """The condensed prediction of the closed loop u = −K x + c on the discrete design.

    ``joint_bounds`` [θ1_min, θ1_max, θ2_min, θ2_max] [rad] adds soft rows on the predicted
    joint angles (counted with the ZMP rows' slack, in rad for m).
    """
    if design.dt is None or design.Ad is None:
        raise ValueError("SupportMpc needs a discrete design (two_mass_servo_design(rate_hz=...))")
    if design.K.shape != (2, 6):
        raise ValueError("SupportMpc needs the two-mass servo (K 2x6)")
    dt = design.dt
    low, high = float(support[0]) + margin, float(support[1]) - margin
    if not low < high:
        raise ValueError(f"zmp_margin = {margin!r} leaves no interval inside {support}")
    lim = np.array([float(limits[0]), float(limits[1])])
    if not np.all(lim > 0.0):
        raise ValueError(f"acceleration limits must be > 0, got {list(limits)}")
    block_steps = tuple(max(1, round(b / dt)) for b in blocks)
    if not block_steps:
        raise ValueError("blocks must not be empty")
    n_steps = max(round(horizon / dt), sum(block_steps))
    ad, bd, k = design.Ad, design.Bd, design.K
    sys = design.servo.system
    c_row, d_row = sys.C[0], sys.D[0]
    n, m = ad.shape[0], bd.shape[1]
    nb = len(block_steps)
    nc = m * nb
    phi = ad - bd @ k
    e_r = np.zeros(n)
    e_r[design.servo.z_index] = dt  # ż = r − p: r held over the period adds dt r to z
    block_of = np.full(n_steps + 1, -1)
    start = 0
    for b, length in enumerate(block_steps):
        block_of[start:start + length] = b
        start += length
    points = set(check_points(n_steps))
    # Sensitivities of x_k to x_0, r and c (propagated step by step).
    sx, sr, sc = np.eye(n), np.zeros(n), np.zeros((n, nc))
    rows_f, rows_e, rows_g, lo, hi, kind = [], [], [], [], [], []
    for step in range(n_steps + 1):
        b = block_of[step]
        sel = np.zeros((m, nc))
        if b >= 0:
            sel[:, m * b:m * b + m] = np.eye(m)
        # u_k = −K x_k + c_k
        uf, ue, ug = -k @ sx, -k @ sr, -k @ sc + sel
        nx, nr, ncx = phi @ sx, phi @ sr + e_r, phi @ sc + bd @ sel
        if step in points:
            for f_, e_, g_ in ((c_row @ sx + d_row @ uf, c_row @ sr + d_row @ ue,
                                c_row @ sc + d_row @ ug),
                               (c_row @ nx + d_row @ uf, c_row @ nr + d_row @ ue,
                                c_row @ ncx + d_row @ ug)):
                rows_f.append(f_), rows_e.append(e_), rows_g.append(g_)
                lo.append(low), hi.append(high), kind.append("p")
            for j in range(m):
                rows_f.append(uf[j]), rows_e.append(ue[j]), rows_g.append(ug[j])
                lo.append(-lim[j]), hi.append(lim[j]), kind.append("u0" if step == 0 else "u")
            if joint_bounds is not None and step > 0:
                for j in range(m):
                    rows_f.append(sx[j]), rows_e.append(sr[j]), rows_g.append(sc[j])
                    lo.append(float(joint_bounds[2 * j]))
                    hi.append(float(joint_bounds[2 * j + 1]))
                    kind.append("q")
        sx, sr, sc = nx, nr, ncx
    h1 = design.Rd + bd.T @ design.P @ bd
    h1 = 0.5 * (h1 + h1.T)
    hc = np.zeros((nc, nc))
    for b, length in enumerate(block_steps):
        hc[m * b:m * b + m, m * b:m * b + m] = length * h1
    kinds = np.array(kind)
    return MpcPrediction(F=np.array(rows_f), e=np.array(rows_e), G=np.array(rows_g),
                         lo=np.array(lo), hi=np.array(hi), zmp=kinds == "p",
                         soft_p=(kinds == "p") | (kinds == "q"),
                         soft_u=kinds == "u", H=hc, steps=tuple(sorted(points)),
                         block_steps=block_steps)


class QpSolver:
    """min ½ wᵀ H w + fᵀ w  s.t.  blower <= A w <= bupper, with H and A fixed after setup.

    ``f`` None: no linear term. ``solve`` returns (w, ok); the default implementation is DAQP
    (dual active set, dense), which keeps its working set between calls: the warm start of
    the period before.
    """

    def setup(self, h: np.ndarray, f: np.ndarray | None, a: np.ndarray) -> None:
        raise NotImplementedError

    def prepare(self, blower: np.ndarray, bupper: np.ndarray) -> None:
        """Build the workspace for bounds like these without solving (at construction, off
        the control path), so that the first solve costs what the later ones do; default:
        nothing."""

    def solve(self, blower: np.ndarray, bupper: np.ndarray) -> tuple[np.ndarray, bool]:
        raise NotImplementedError


class _Daqp(QpSolver):
    def __init__(self, iter_limit: int = 1000) -> None:
        import daqp  # a dependency only of this mode

        self._daqp = daqp
        self._iter_limit = iter_limit
        self._model = None

    def setup(self, h: np.ndarray, f: np.ndarray | None, a: np.ndarray) -> None:
        # Without f DAQP's bound update skips M R⁻ᵀf (rows × variables) on every update.
        self._h, self._a = (np.ascontiguousarray(x, dtype=float) for x in (h, a))
        self._f = None if f is None else np.ascontiguousarray(f, dtype=float)
        self._model = None

    def prepare(self, blower: np.ndarray, bupper: np.ndarray) -> None:
        if self._model is None:
            self._build(blower, bupper)

    def _build(self, blower: np.ndarray, bupper: np.ndarray) -> None:
        model = self._daqp.Model()
        model.setup(self._h, self._f, self._a, np.ascontiguousarray(bupper),
                    np.ascontiguousarray(blower))
        model.settings = {"iter_limit": self._iter_limit}
        self._model = model

    def solve(self, blower: np.ndarray, bupper: np.ndarray) -> tuple[np.ndarray, bool]:
        if self._model is None:
            self._build(blower, bupper)
        else:
            self._model.update(bupper=np.ascontiguousarray(bupper),
                               blower=np.ascontiguousarray(blower))
        w, _, exitflag, _ = self._model.solve()
        return np.asarray(w, dtype=float), exitflag == 1


class InjectedFailureError(RuntimeError):
    """Raised by :class:`FailingSolver` (a test hook)."""


class FailingSolver(QpSolver):
    """Test hook: ``inner``, except that every ``every``-th solve raises
    :class:`InjectedFailureError` (the MPC then falls back to the LQ law for that period)."""

    def __init__(self, inner: QpSolver, every: int) -> None:
        if every < 1:
            raise ValueError(f"every = {every!r}: must be >= 1")
        self.inner = inner
        self.every = int(every)
        self.calls = 0

    def setup(self, h: np.ndarray, f: np.ndarray | None, a: np.ndarray) -> None:
        self.inner.setup(h, f, a)

    def prepare(self, blower: np.ndarray, bupper: np.ndarray) -> None:
        self.inner.prepare(blower, bupper)

    def solve(self, blower: np.ndarray, bupper: np.ndarray) -> tuple[np.ndarray, bool]:
        self.calls += 1
        if self.calls % self.every == 0:
            raise InjectedFailureError(f"injected failure of solve {self.calls}")
        return self.inner.solve(blower, bupper)


def daqp_solver() -> QpSolver:
    """The default QP solver (DAQP, see benchmarks/mpc.py for the comparison)."""
    return _Daqp()


# -- planes, the support polygon and the QPs ----------------------------------------------------

FLOOR_AXES = ("x", "y")
_INF = 1e30  # DAQP's infinite bound


@dataclass(frozen=True)
class MpcPlane:
    """One plane of a :class:`SupportMpc`: the two-mass servo of its joint pair.

    ``design``: the plane's discrete LqDesign (every plane of one MPC at the same dt).
    ``acceleration_limits`` [θ̈1, θ̈2] [rad/s²]. ``support_interval`` [p_min, p_max] [m] in the
    plane's ZMP coordinate p (the lateral plane's stored mirrored, p = −y); with a support
    polygon it is not a constraint and may be None. ``joint_bounds`` [θ1_min, θ1_max, θ2_min,
    θ2_max] [rad] of the prediction, or None. ``robot``: the plane's two-mass model for the
    nonlinear ZMP offset, or None (the linear ZMP of eq. 7 alone). ``axis``, ``sign``: the
    plane's map to the floor, floor coordinate ``axis`` = ``sign`` · p (sagittal: x, +1;
    lateral: y, ``model.LATERAL_ZMP_SIGN`` = −1).
    """

    design: LqDesign
    acceleration_limits: tuple[float, float]
    support_interval: tuple[float, float] | None = None
    joint_bounds: tuple[float, float, float, float] | None = None
    robot: RobotParameters | None = None
    axis: str = "x"
    sign: float = 1.0

    def __post_init__(self) -> None:
        if self.axis not in FLOOR_AXES:
            raise ValueError(f"plane axis = {self.axis!r}: must be 'x' or 'y'")
        if self.sign not in (1.0, -1.0):
            raise ValueError(f"plane sign = {self.sign!r}: must be +1 or -1 (p = sign * "
                             f"{self.axis})")


def polygon_half_planes(vertices: Sequence[Sequence[float]], margin: float = 0.0
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(a, b) with unit outward normals a (E×2) and offsets b (E) such that the convex polygon
    ``vertices`` [(x, y), ...] [m] (counterclockwise, floor frame) shrunk by ``margin`` [m] is
    {X : a X <= b}. One edge per pair of consecutive vertices; ValueError (one line) for fewer
    than 3 vertices, a non-finite one, a clockwise, non-convex or degenerate polygon, or a
    margin that leaves nothing inside."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ValueError(f"support polygon must be >= 3 vertices (x, y), got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("support polygon vertices must be finite")
    d = np.roll(v, -1, axis=0) - v
    length = np.hypot(d[:, 0], d[:, 1])
    if np.any(length <= 1e-9):
        raise ValueError("support polygon has repeated vertices")
    nxt = np.roll(d, -1, axis=0)
    turn = d[:, 0] * nxt[:, 1] - d[:, 1] * nxt[:, 0]
    # Every turn to the left, and once around (a star's turns are all left, twice around).
    winding = np.sum(np.arctan2(turn, np.einsum("ij,ij->i", d, nxt))) / (2.0 * math.pi)
    if not (np.all(turn > 1e-12 * length * np.roll(length, -1)) and abs(winding - 1.0) < 1e-6):
        raise ValueError("support polygon must be convex with its vertices counterclockwise "
                         "(every turn to the left, once around)")
    a = np.column_stack([d[:, 1], -d[:, 0]]) / length[:, None]  # right of each edge: outward
    b = np.einsum("ij,ij->i", a, v)
    if not inradius(a, b) > margin:
        raise ValueError(f"zmp_margin = {margin!r} leaves nothing inside the support polygon")
    return a, b - float(margin)


def inradius(a: np.ndarray, b: np.ndarray) -> float:
    """Radius [m] of the largest circle inside {X : a X <= b} (unit normals a): the LP
    max r s.t. a_e X + r <= b_e, whose optimum is a vertex where three rows are tight, so every
    triple of edges is tried (no LP solver needed; a polygon has few edges)."""
    from itertools import combinations

    triples = np.array(list(combinations(range(len(b)), 3)))
    m = np.concatenate([a[triples], np.ones((len(triples), 3, 1))], axis=2)
    ok = np.abs(np.linalg.det(m)) > 1e-12
    if not np.any(ok):
        return 0.0
    sol = np.linalg.solve(m[ok], b[triples[ok]][:, :, None])[:, :, 0]  # (x, y, r)
    feasible = np.all(sol[:, :2] @ a.T + sol[:, 2:] <= b + 1e-12, axis=1)
    return float(sol[feasible, 2].max()) if np.any(feasible) else 0.0


def convex_hull(points: Sequence[Sequence[float]]) -> list[tuple[float, float]]:
    """Counterclockwise convex hull [(x, y), ...] of floor points (e.g. the corners of both
    soles in double support), collinear points dropped: a support polygon for
    :class:`SupportMpc`."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return pts

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return lower[:-1] + upper[:-1]


class _IntervalQp:
    """The one-plane QP of a plane's own support interval (the rectangle, plane by plane).

    Variables w = [c (nc), s_p, s_u]; rows: s_p >= 0, s_u >= 0, the hard rows (two-sided),
    the soft rows' upper halves (y − s <= hi), their lower halves (y + s >= lo)."""

    def __init__(self, pred: MpcPrediction, slack_weight: float, solver: QpSolver) -> None:
        nc = pred.G.shape[1]
        # Slack columns: s_p [m] on the ZMP rows, s_u [rad/s²] on the later command rows.
        # Rows are split in upper (y − s <= hi) and lower (y + s >= lo) halves.
        soft = pred.soft_p | pred.soft_u
        sp_col = pred.soft_p.astype(float)
        su_col = pred.soft_u.astype(float)
        a_up = np.hstack([pred.G, -sp_col[:, None], -su_col[:, None]])
        a_lo = np.hstack([pred.G, sp_col[:, None], su_col[:, None]])
        hard = ~soft
        # One two-sided row for each hard row, one one-sided row per side for each soft row.
        slack_rows = np.zeros((2, nc + 2))
        slack_rows[0, nc] = slack_rows[1, nc + 1] = 1.0  # s_p >= 0, s_u >= 0
        self.a = np.vstack([slack_rows, a_up[hard], a_up[soft], a_lo[soft]])
        self.rows = (np.flatnonzero(hard), np.flatnonzero(soft))
        # Exact penalties [cost per m, per rad/s²] well above the multipliers a feasible
        # correction needs (about 1e2 per m for the default robot), plus a quadratic term that
        # keeps the QP strictly convex; kept moderate for the solver's conditioning.
        w_p, w_u = slack_weight, slack_weight * 1e-2
        h = np.zeros((nc + 2, nc + 2))
        h[:nc, :nc] = pred.H
        h[nc, nc] = w_p * 10.0
        h[nc + 1, nc + 1] = w_u * 1e-1
        f = np.zeros(nc + 2)
        f[nc], f[nc + 1] = w_p, w_u
        self.h, self.f, self.nc = h, f, nc
        self.solver = solver
        solver.setup(h, f, self.a)

    def bounds(self, pred: MpcPrediction, y0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        hard, soft = self.rows
        lo_h, hi_h = pred.lo[hard] - y0[hard], pred.hi[hard] - y0[hard]
        ns = soft.size
        inf = _INF
        blower = np.concatenate([(0.0, 0.0), lo_h, np.full(ns, -inf), pred.lo[soft] - y0[soft]])
        bupper = np.concatenate([(inf, inf), hi_h, pred.hi[soft] - y0[soft], np.full(ns, inf)])
        return blower, bupper


class _PolygonQp:
    """The joint QP of two planes (x and y) under a support polygon.

    Variables w = [c_0 (nc_0), c_1 (nc_1), s_poly, s_q0, s_u0, s_q1, s_u1]: both planes'
    blocked corrections, one slack [m] for the polygon rows, per plane one [rad] for its joint
    rows and one [rad/s²] for its later command rows. Rows: the slacks >= 0; each plane's
    first command's limits (hard, two-sided); each plane's other command and joint rows
    (soft, upper and lower halves); then, for each polygon edge e and each ZMP check row j
    (right after and just before each check point's command),

        a_e,x X_j + a_e,y Y_j − s_poly <= b_e − zmp_margin,
        X_j = sign_x p_x,j(c_x),  Y_j = sign_y p_y,j(c_y),

    the planes' predicted ZMPs mapped to the floor (one-sided). The cost is the sum of the
    planes' LQ costs (block diagonal: the planes are decoupled) plus the slacks' penalties.
    """

    def __init__(self, planes: Sequence[PlaneMpc], a_edges: np.ndarray, b_edges: np.ndarray,
                 slack_weight: float, solver: QpSolver) -> None:
        self.order = tuple(next(i for i, p in enumerate(planes) if p.spec.axis == axis)
                           for axis in FLOOR_AXES)
        preds = [p.prediction for p in planes]
        nz = {int(p.zmp.sum()) for p in preds}
        if len(nz) != 1:
            raise ValueError("the planes' predictions have different check points")
        ncs = [p.G.shape[1] for p in preds]
        self.c_cols = [sum(ncs[:i]) for i in range(len(planes))]
        nc = sum(ncs)
        n_slack = 1 + 2 * len(planes)
        nw = nc + n_slack
        self.s_poly = nc
        self.s_cols = [(nc + 1 + 2 * i, nc + 2 + 2 * i) for i in range(len(planes))]
        self.nc = nc
        # Per plane: its hard rows, soft joint rows (on s_q) and soft command rows (on s_u).
        self.plane_rows = []
        up_blocks, lo_blocks, hard_blocks = [], [], []
        for i, pred in enumerate(preds):
            cols = slice(self.c_cols[i], self.c_cols[i] + ncs[i])
            hard = np.flatnonzero(~(pred.soft_p | pred.soft_u))
            soft = np.flatnonzero((pred.soft_p & ~pred.zmp) | pred.soft_u)
            sq, su = self.s_cols[i]
            g_hard = np.zeros((hard.size, nw))
            g_hard[:, cols] = pred.G[hard]
            g_up = np.zeros((soft.size, nw))
            g_up[:, cols] = pred.G[soft]
            g_lo = g_up.copy()
            on_q = pred.soft_p[soft]
            g_up[on_q, sq], g_lo[on_q, sq] = -1.0, 1.0
            g_up[~on_q, su], g_lo[~on_q, su] = -1.0, 1.0
            hard_blocks.append(g_hard), up_blocks.append(g_up), lo_blocks.append(g_lo)
            self.plane_rows.append((hard, soft))
        # Polygon rows, edge-major: coefficient of each plane's ZMP row in each edge.
        ix, iy = self.order
        self.zmp_rows = [np.flatnonzero(pred.zmp) for pred in preds]
        self.coef_x = a_edges[:, 0] * planes[ix].spec.sign
        self.coef_y = a_edges[:, 1] * planes[iy].spec.sign
        gx = preds[ix].G[self.zmp_rows[ix]]
        gy = preds[iy].G[self.zmp_rows[iy]]
        n_e, n_z = len(b_edges), gx.shape[0]
        g_poly = np.zeros((n_e, n_z, nw))
        cx = slice(self.c_cols[ix], self.c_cols[ix] + ncs[ix])
        cy = slice(self.c_cols[iy], self.c_cols[iy] + ncs[iy])
        g_poly[:, :, cx] = self.coef_x[:, None, None] * gx[None]
        g_poly[:, :, cy] = self.coef_y[:, None, None] * gy[None]
        g_poly[:, :, self.s_poly] = -1.0
        self.b_edges = np.asarray(b_edges, dtype=float)
        slack_rows = np.zeros((n_slack, nw))
        slack_rows[:, nc:] = np.eye(n_slack)
        self.a = np.vstack([slack_rows, *hard_blocks, *up_blocks, *lo_blocks,
                            g_poly.reshape(n_e * n_z, nw)])
        self.n_slack, self.n_poly = n_slack, n_e * n_z
        w_p, w_u = slack_weight, slack_weight * 1e-2  # as the one-plane QP's
        h = np.zeros((nw, nw))
        f = np.zeros(nw)
        for i, pred in enumerate(preds):
            cols = slice(self.c_cols[i], self.c_cols[i] + ncs[i])
            h[cols, cols] = pred.H
        for col in (self.s_poly, *(sq for sq, _ in self.s_cols)):
            h[col, col], f[col] = w_p * 10.0, w_p
        for _, su in self.s_cols:
            h[su, su], f[su] = w_u * 1e-1, w_u
        self.h, self.f = h, f  # the QP in w: min ½ wᵀ h w + fᵀ w
        # The solver gets it without f: with s' = s + δ, δ = f / diag(h) on the slacks (the
        # square completed, ½ h s² + f s = ½ h s'² − const), a row A w is A w' − A δ, so the
        # bounds move by A δ. Exact, and DAQP's per-period bound update then costs O(rows)
        # instead of O(rows × variables) (70 → 11 µs at 1813 rows).
        self.delta = np.zeros(nw)
        self.delta[nc:] = f[nc:] / np.diag(h)[nc:]
        self.shift = self.a @ self.delta
        self.b_rows = np.repeat(self.b_edges, n_z)  # the polygon rows' bounds, edge-major
        self._gathers(preds)
        self.solver = solver
        solver.setup(h, None, self.a)

    def unshift(self, w_shifted: np.ndarray) -> np.ndarray:
        """w from the solver's w' = w + δ."""
        return w_shifted - self.delta

    def polygon_values(self, y0s: Sequence[np.ndarray]) -> np.ndarray:
        """a_e · (X_j, Y_j) of every polygon row with c = 0 (edge-major)."""
        ix, iy = self.order
        zx = y0s[ix][self.zmp_rows[ix]]
        zy = y0s[iy][self.zmp_rows[iy]]
        return (self.coef_x[:, None] * zx[None, :] + self.coef_y[:, None] * zy[None, :]).ravel()

    def lq_ok(self, preds: Sequence[MpcPrediction], y0s: Sequence[np.ndarray],
              tol: float = 1e-9) -> bool:
        """True when c = 0 keeps every row: each plane's own (its ZMP rows are unbounded
        with a polygon) and the polygon's."""
        for pred, y0 in zip(preds, y0s, strict=True):
            if not (np.all(y0 >= pred.lo - tol) and np.all(y0 <= pred.hi + tol)):
                return False
        return bool(np.all(self.polygon_values(y0s) <= self.b_rows + tol))

    def bounds(self, preds: Sequence[MpcPrediction], y0s: Sequence[np.ndarray]
               ) -> tuple[np.ndarray, np.ndarray]:
        """(blower, bupper) of the solver's rows (in w') for the planes' c = 0 rows y0s."""
        values = np.concatenate([*(pred.lo - y0 for pred, y0 in zip(preds, y0s, strict=True)),
                                 *(pred.hi - y0 for pred, y0 in zip(preds, y0s, strict=True)),
                                 self.b_rows - self.polygon_values(y0s), self._constants])
        # In the solver's w' (see __init__); ±1e30 stays ±1e30 (the shifts are ≪ its ulp).
        return values[self._gather_lo] + self.shift, values[self._gather_hi] + self.shift

    def _gathers(self, preds: Sequence[MpcPrediction]) -> None:
        """Where each QP row's lower and upper bound comes from in ``bounds``' values: the
        planes' lo − y0, then their hi − y0, then the polygon rows, then 0, +inf, −inf."""
        sizes = [pred.lo.size for pred in preds]
        lo_at = np.cumsum([0, *sizes[:-1]])
        hi_at = lo_at + sum(sizes)
        poly_at = 2 * sum(sizes)
        zero, inf, ninf = poly_at + self.n_poly + np.arange(3)
        self._constants = np.array([0.0, _INF, -_INF])
        hard = [(lo_at[i] + h, hi_at[i] + h) for i, (h, _) in enumerate(self.plane_rows)]
        soft = [(lo_at[i] + s, hi_at[i] + s) for i, (_, s) in enumerate(self.plane_rows)]
        n_up = sum(s.size for _, s in self.plane_rows)
        poly = poly_at + np.arange(self.n_poly)
        self._gather_lo = np.concatenate([np.full(self.n_slack, zero), *(lo for lo, _ in hard),
                                          np.full(n_up, ninf), *(lo for lo, _ in soft),
                                          np.full(self.n_poly, ninf)])
        self._gather_hi = np.concatenate([np.full(self.n_slack, inf), *(hi for _, hi in hard),
                                          *(hi for _, hi in soft), np.full(n_up, inf), poly])


class PlaneMpc:
    """One plane of a :class:`SupportMpc`: what a plane's Supervisor uses on its law.

    ``servo``: the plane's :class:`ServoController` (integrators z, v, anti-windup, limits);
    ``prediction``: its :class:`MpcPrediction`; ``counters``: its :class:`MpcCounters` (its
    periods, the QPs its command needed, its fallbacks; with a polygon both planes count the
    joint QP, and record its solve time, each); ``last_correction``: c_0 [rad/s²] of
    its latest command (zeros when the LQ law), ``last_corrections``: the whole blocked
    correction of the latest accepted QP (blocks × 2; zeros when the LQ law), ``last_slack``:
    (ZMP-and-joint slack [m, rad], later-command slack [rad/s²]) of that QP;
    ``nonlinear_offset`` [m]: the nonlinear minus the linear ZMP held on its ZMP rows.
    """

    def __init__(self, spec: MpcPlane, zmp_margin: float, horizon: float,
                 blocks: Sequence[float], anti_windup: bool, polygon: bool = False) -> None:
        limits = (float(spec.acceleration_limits[0]), float(spec.acceleration_limits[1]))
        if not all(math.isfinite(x) and x > 0.0 for x in limits):
            raise ValueError(f"acceleration_limits must be finite and > 0, got {list(limits)}")
        self.spec = spec
        self.design = spec.design
        self._robot = spec.robot
        if spec.robot is not None:  # eq. 7's C1, D, once (linear_zmp builds them every call)
            self._c1, self._d = two_mass_output_matrices(spec.robot)
        self.servo = ServoController(spec.design.K, limits, anti_windup)
        # With a polygon the plane's own ZMP rows are unbounded: the polygon rows bound them.
        support = spec.support_interval if not polygon and spec.support_interval is not None \
            else (-math.inf, math.inf)
        self.prediction = build_prediction(spec.design, support, limits, zmp_margin, horizon,
                                           blocks, spec.joint_bounds)
        self._zmp_rows = np.flatnonzero(self.prediction.zmp)
        self.nonlinear_offset = 0.0
        self.counters = MpcCounters()
        self._limits = limits
        self.qp: _IntervalQp | None = None  # the rectangle's own QP (None with a polygon)
        self.last_correction = np.zeros(2)
        self.last_corrections = np.zeros((len(self.prediction.block_steps), 2))
        self.last_slack = (0.0, 0.0)

    # -- what the supervisor uses ----------------------------------------------------------

    @property
    def robot(self) -> RobotParameters | None:
        return self._robot

    @property
    def z(self) -> float:
        return self.servo.z

    @property
    def v(self) -> float:
        return self.servo.v

    @property
    def gain(self) -> np.ndarray:
        return self.servo.gain

    @property
    def limits(self) -> tuple[float, float]:
        return self._limits

    def reset(self, z: float = 0.0, v: float = 0.0) -> None:
        self.servo.reset(z, v)

    def set_limits(self, limits: Sequence[float]) -> None:
        """New acceleration limits (checked first): only the command rows' bounds change."""
        self.servo.set_limits(limits)  # raises ValueError on bad limits, leaving all in place
        new = self.servo.limits
        pred = self.prediction
        scale = np.ones_like(pred.lo)
        u_rows = ~(pred.zmp | pred.soft_p)
        # Command rows alternate u1, u2 at every check point.
        per_joint = np.tile(np.array(new) / np.array(self._limits), pred.steps.__len__())
        scale[u_rows] = per_joint
        self.prediction = replace(pred, lo=pred.lo * scale, hi=pred.hi * scale)
        self._limits = (float(new[0]), float(new[1]))

    def match_command(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float,
                      u1: float, u2: float) -> bool:
        return self.servo.match_command(theta1, theta2, dtheta1, dtheta2, u1, u2)

    def law(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float, z: float,
            v: float) -> tuple[float, float]:
        return self.servo.law(theta1, theta2, dtheta1, dtheta2, z, v)

    # -- the prediction --------------------------------------------------------------------

    def outputs(self, x: np.ndarray, r: float) -> np.ndarray:
        """Predicted constraint rows with c = 0, the ZMP rows shifted by the nonlinear offset."""
        y0 = self.prediction.F @ x + self.prediction.e * r
        if self.nonlinear_offset:
            y0[self._zmp_rows] += self.nonlinear_offset
        return y0

    def lq_prediction_ok(self, x: np.ndarray, r: float, tol: float = 1e-9) -> bool:
        """True when the LQ law (c = 0) keeps every predicted row of the plane's own interval."""
        return self._rows_ok(self.outputs(x, r), tol)

    def _rows_ok(self, y0: np.ndarray, tol: float = 1e-9) -> bool:
        pred = self.prediction
        return bool(np.all(y0 >= pred.lo - tol) and np.all(y0 <= pred.hi + tol))

    def _begin(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float
               ) -> np.ndarray:
        """The period's state x and nonlinear offset; the last correction cleared."""
        x = np.array([theta1, theta2, dtheta1, dtheta2, self.servo.z, self.servo.v])
        robot = self._robot
        if robot is not None:
            # The linear ZMP (eq. 7) misses the links' centripetal terms, which after a push are
            # centimetres: hold the nonlinear model's offset at this state over the horizon.
            u1, u2 = self.servo.law(theta1, theta2, dtheta1, dtheta2, x[4], x[5])
            c1, d = self._c1, self._d  # model.linear_zmp's expression, term for term
            linear = float(c1[0, 0] * theta1 + c1[0, 1] * theta2 + d[0, 0] * u1
                           + d[0, 1] * u2)
            offset = (nonlinear_zmp(robot, theta1, theta2, dtheta1, dtheta2, u1, u2)
                      - linear)
            self.nonlinear_offset = offset if math.isfinite(offset) else 0.0
        self.last_correction = np.zeros(2)
        self.last_slack = (0.0, 0.0)
        return x

    def _fallback(self, status: str) -> None:
        counters = self.counters
        counters.last_status = counters.last_fallback = status
        counters.fallbacks += 1
        if status == "overrun":
            counters.overruns += 1
        else:
            counters.failures += 1

    def _command(self, servo_out: ControlOutput, state: Sequence[float], c: np.ndarray,
                 slack_used: bool) -> ControlOutput:
        """u = −K x + c_0 clipped to the limits (the QP's solution accepted)."""
        counters = self.counters
        counters.solved += 1
        if slack_used:
            counters.slack_used += 1
        theta1, theta2, dtheta1, dtheta2 = state
        u1, u2 = self.servo.law(theta1, theta2, dtheta1, dtheta2, self.servo.z, self.servo.v)
        u1, u2 = u1 + float(c[0]), u2 + float(c[1])
        lim1, lim2 = self._limits
        if not (math.isfinite(u1) and math.isfinite(u2)):  # cannot happen with finite c; guard
            self._fallback("non-finite")
            return servo_out
        saturated = not (abs(u1) <= lim1 and abs(u2) <= lim2)
        self.last_correction = np.array([float(c[0]), float(c[1])])
        u1 = lim1 if u1 > lim1 else (-lim1 if u1 < -lim1 else u1)
        u2 = lim2 if u2 > lim2 else (-lim2 if u2 < -lim2 else u2)
        return ControlOutput(u1, u2, saturated, servo_out.integrating)


def _check_inputs(states: Sequence[Sequence[float]], zmps: Sequence[float],
                  references: Sequence[float], dt: float, n: int) -> None:
    if not (len(states) == len(zmps) == len(references) == n):
        raise ValueError(f"{n} plane(s): need {n} states, ZMPs and references, got "
                         f"{len(states)}, {len(zmps)}, {len(references)}")
    values = [*(x for s in states for x in s), *zmps, *references, dt]
    if any(len(s) != 4 for s in states) or not all(math.isfinite(x) for x in values) \
            or dt < 0.0:
        raise ValueError("controller input must be finite with dt >= 0")


def support_mpc(planes: Sequence[MpcPlane], polygon: Sequence[Sequence[float]] | None = None,
                *, zmp_margin: float, horizon: float = DEFAULT_HORIZON,
                blocks: Sequence[float] = DEFAULT_BLOCKS,
                slack_weight: float = DEFAULT_SLACK_WEIGHT,
                time_budget: float | None = 0.25, inject_failure_every: int = 0,
                solver: QpSolver | Sequence[QpSolver] | None = None,
                clock: Callable[[], float] = time.perf_counter) -> SupportMpc:
    """A :class:`SupportMpc` from plain arguments (the ``mpc.*`` parameters' meanings).

    ``time_budget``: fraction of the control period (the planes' design dt) a period's QP
    solves may take (wall time by ``clock``), None: no budget. ``inject_failure_every`` > 0
    wraps each QP's solver in :class:`FailingSolver` (a test hook). ``solver``: see
    :class:`SupportMpc` (default DAQP per QP). Takes about 64 ms per plane at 500 Hz: call it
    off the control path.
    """
    if time_budget is not None:
        if not (math.isfinite(time_budget) and 0.0 < time_budget <= 1.0):
            raise ValueError(f"time_budget = {time_budget!r}: must be a fraction of the control "
                             f"period in (0, 1]")
        dt = planes[0].design.dt if planes else None
        if dt is None:
            raise ValueError("SupportMpc needs a discrete design (two_mass_servo_design("
                             "rate_hz=...))")
        time_budget = time_budget * dt
    if inject_failure_every > 0:
        if solver is None:
            count = 1 if polygon is not None else len(planes)
            solver = [daqp_solver() for _ in range(count)]
        inner = [solver] if isinstance(solver, QpSolver) else list(solver)
        wrapped = [FailingSolver(s, inject_failure_every) for s in inner]
        solver = wrapped[0] if isinstance(solver, QpSolver) else wrapped
    return SupportMpc(planes, polygon, zmp_margin=zmp_margin, horizon=horizon, blocks=blocks,
                      solver=solver, time_budget=time_budget, slack_weight=slack_weight,
                      clock=clock)


def support_mpc_for(config: ControllerConfig, design: LqDesign,
                    solver: QpSolver | None = None) -> SupportMpc:
    """The one-plane :class:`SupportMpc` of a controller's parameters (``balance_mode: mpc``):
    the design's gain, ``support_interval``, ``acceleration_limits``, ``robot.*`` (the
    nonlinear offset) and ``mpc.*``; ``mpc.time_budget`` × the period is the wall-time budget
    of a solve; ``mpc.inject_failure_every`` > 0 wraps the solver in :class:`FailingSolver` (a
    test hook). Takes 30 / 64 / 110 ms at 200 / 500 / 1000 Hz: call it off the control path."""
    options = config.mpc
    plane = config.sagittal
    solver = solver if solver is not None else daqp_solver()
    if options.inject_failure_every > 0:
        solver = FailingSolver(solver, options.inject_failure_every)
    return SupportMpc.one_plane(design, plane.support_interval, plane.acceleration_limits,
                                zmp_margin=options.zmp_margin, horizon=options.horizon,
                                blocks=options.blocks, solver=solver,
                                time_budget=options.time_budget / config.control_rate_hz,
                                slack_weight=options.slack_weight, robot=plane.robot,
                                joint_bounds=plane.mpc_joint_bounds)


class SupportMpc:
    """u = −K x + c per plane: the LQ servos corrected to keep the ZMP inside the support.

    ``planes``: one :class:`MpcPlane` per balanced plane (command order). ``polygon``: None,
    each plane keeps its ZMP inside its own ``support_interval`` less ``zmp_margin`` (the foot's
    rectangle: the planes separate, one QP per plane, each the one-plane QP); or the convex
    support polygon [(x, y), ...] [m] in the floor frame, counterclockwise (e.g. the hull of
    both soles in double support), which needs exactly two planes, axes x and y: one joint QP
    over both planes' corrections keeps the floor point (sign_x p_x, sign_y p_y) of the
    predicted ZMPs inside the polygon shrunk by ``zmp_margin`` along each edge's normal
    (docs/support_constraints.md, *Two planes*).

    ``step_planes`` once per control period. Each plane's integrators z, v and their
    anti-windup are its :class:`ServoController`'s (``planes[i].servo``), so with no constraint
    active every command is the LQ servo's, bit for bit (the QP is not even run: the LQ
    prediction is checked first). ``planes[i]`` (:class:`PlaneMpc`) gives a plane's Supervisor
    what it uses on its law: ``z``, ``v``, ``reset``, ``match_command``, ``set_limits``,
    ``law``, ``gain``, ``limits``, ``counters``.

    With one plane the MPC is also the law of one Supervisor, in the calling form of
    :meth:`ServoController.step` (``step``, ``z``, ``v``, ``reset``, ... ``counters``, the
    plane's); these raise (AttributeError / ValueError) on an MPC of several planes.

    ``solver``: one :class:`QpSolver` per QP (a sequence: one per plane with the rectangle,
    one with the polygon; a single solver where there is one QP); default DAQP.
    ``time_budget`` [s]: a period's QP solves (wall time by ``clock``) beyond it fall back to
    LQ: a plane whose solve ends past the budget, counted from the period's first solve, and
    every later plane of the period (not solved) take the LQ law (None: no budget; a node uses
    a fraction of the period). ``slack_weight``: exact-penalty weight [cost per m] of the soft
    ZMP and joint rows (1 % of it per rad/s² for the later command rows).
    """

    def __init__(self, planes: Sequence[MpcPlane],
                 polygon: Sequence[Sequence[float]] | None = None, *,
                 zmp_margin: float = DEFAULT_ZMP_MARGIN, horizon: float = DEFAULT_HORIZON,
                 blocks: Sequence[float] = DEFAULT_BLOCKS,
                 solver: QpSolver | Sequence[QpSolver] | None = None,
                 time_budget: float | None = None, slack_weight: float = DEFAULT_SLACK_WEIGHT,
                 anti_windup: bool = True,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        planes = tuple(planes)
        if not planes:
            raise ValueError("SupportMpc needs at least one plane")
        if not (math.isfinite(zmp_margin) and zmp_margin >= 0.0):
            raise ValueError(f"zmp_margin = {zmp_margin!r}: must be a finite length >= 0 in m")
        if time_budget is not None and not (math.isfinite(time_budget) and time_budget > 0.0):
            raise ValueError(f"time_budget = {time_budget!r}: must be > 0 s or None")
        if len({p.design.dt for p in planes}) != 1:
            raise ValueError("every plane's design must be at the same rate (one control "
                             "period)")
        if polygon is not None:
            axes = sorted(p.axis for p in planes)
            if axes != ["x", "y"]:
                raise ValueError(f"a support polygon needs two planes, axes x and y (it bounds "
                                 f"the ZMP in x and y together), got axes {axes}")
            a_edges, b_edges = polygon_half_planes(polygon, zmp_margin)
        else:
            for p in planes:
                if p.support_interval is None:
                    raise ValueError("without a support polygon every plane needs its "
                                     "support_interval")
        count = 1 if polygon is not None else len(planes)
        if solver is None:
            solvers = [daqp_solver() for _ in range(count)]
        elif isinstance(solver, QpSolver):
            if count != 1:
                raise ValueError(f"{count} QPs (one per plane): give one solver per plane")
            solvers = [solver]
        else:
            solvers = list(solver)
            if len(solvers) != count:
                raise ValueError(f"{count} QP(s) but {len(solvers)} solver(s)")
        self.plane_mpcs = tuple(PlaneMpc(p, zmp_margin, horizon, blocks, anti_windup,
                                         polygon is not None) for p in planes)
        self.polygon = None if polygon is None else [tuple(map(float, v)) for v in polygon]
        self.polygon_qp: _PolygonQp | None = None
        # Each solver's workspace is built here, with the bounds of the robot at rest: the
        # first solve of a push would otherwise pay for it (3 ms for the joint QP at 500 Hz).
        if polygon is None:
            for plane, s in zip(self.plane_mpcs, solvers, strict=True):
                plane.qp = _IntervalQp(plane.prediction, slack_weight, s)
                s.prepare(*plane.qp.bounds(plane.prediction, np.zeros(plane.prediction.lo.size)))
        else:
            qp = self.polygon_qp = _PolygonQp(self.plane_mpcs, a_edges, b_edges, slack_weight,
                                              solvers[0])
            preds = [p.prediction for p in self.plane_mpcs]
            qp.solver.prepare(*qp.bounds(preds, [np.zeros(p.lo.size) for p in preds]))
        self.zmp_margin = float(zmp_margin)
        self.time_budget = time_budget
        self._clock = clock

    @classmethod
    def one_plane(cls, design: LqDesign, support_interval: tuple[float, float],
                  acceleration_limits: tuple[float, float], zmp_margin: float = DEFAULT_ZMP_MARGIN,
                  horizon: float = DEFAULT_HORIZON, blocks: Sequence[float] = DEFAULT_BLOCKS,
                  solver: QpSolver | None = None, time_budget: float | None = None,
                  slack_weight: float = DEFAULT_SLACK_WEIGHT, anti_windup: bool = True,
                  robot: RobotParameters | None = None,
                  joint_bounds: Sequence[float] | None = None,
                  clock: Callable[[], float] = time.perf_counter) -> SupportMpc:
        """A one-plane MPC (the sagittal plane: axis x, sign +1), the arguments of the
        single-plane MPC before planes existed."""
        plane = MpcPlane(design, acceleration_limits, support_interval,
                         None if joint_bounds is None else tuple(joint_bounds), robot)
        return cls([plane], zmp_margin=zmp_margin, horizon=horizon, blocks=blocks,
                   solver=solver, time_budget=time_budget, slack_weight=slack_weight,
                   anti_windup=anti_windup, clock=clock)

    @property
    def planes(self) -> tuple[PlaneMpc, ...]:
        return self.plane_mpcs

    # -- the period ---------------------------------------------------------------------------

    def step_planes(self, states: Sequence[Sequence[float]], zmps: Sequence[float],
                    references: Sequence[float], dt: float, freeze: bool = False
                    ) -> list[ControlOutput]:
        """One control period of every plane: integrate z, v over ``dt`` [s] with each plane's
        ServoController (as ``ServoController.step``), then the constrained commands.

        ``states``: per plane (θ1, θ2, θ̇1, θ̇2) [rad, rad/s]; ``zmps``, ``references``: per
        plane the measured ZMP p and the (clamped) reference p_ref [m] in the plane's
        coordinate (the lateral plane's p = −y). Returns each plane's command, always finite
        and within its limits. Raises ValueError on a non-finite input or a negative dt (before
        any integrator moves).
        """
        planes = self.plane_mpcs
        _check_inputs(states, zmps, references, dt, len(planes))
        outs = [plane.servo.step(*state, p, r, dt, freeze)
                for plane, state, p, r in zip(planes, states, zmps, references, strict=True)]
        for plane in planes:
            plane.counters.periods += 1
        if self.polygon_qp is None:
            spent = [0.0]  # QP time of this period so far [s], against the budget
            return [self._constrained_interval(plane, out, state, r, spent)
                    for plane, out, state, r in zip(planes, outs, states, references,
                                                    strict=True)]
        try:
            return self._constrained_polygon(outs, states, references)
        except Exception as error:  # e.g. a ZeroDivisionError of the nonlinear ZMP: LQ law
            for plane in planes:
                plane._fallback(f"error: {type(error).__name__}")
            return outs

    def _solve(self, qp: _IntervalQp | _PolygonQp, blower: np.ndarray, bupper: np.ndarray,
               counters: Sequence[MpcCounters], spent: list[float]
               ) -> tuple[np.ndarray | None, str]:
        """w from ``qp``'s solver, or (None, reason); the solve time recorded in ``counters``
        and added to ``spent``."""
        budget = self.time_budget
        if budget is not None and spent[0] > budget:
            return None, "overrun"  # the period's budget is gone: not even tried
        start = self._clock()
        try:
            w, ok = qp.solver.solve(blower, bupper)
        except Exception as error:
            elapsed = self._clock() - start
            spent[0] += elapsed
            for c in counters:
                c.record_time(elapsed)
            return None, f"error: {type(error).__name__}"
        elapsed = self._clock() - start
        for c in counters:
            c.record_time(elapsed)
        total = spent[0] + elapsed
        spent[0] = total
        if not ok:
            return None, "not optimal"
        if w.shape != (qp.h.shape[0],) or not np.all(np.isfinite(w)):
            return None, "non-finite"
        if budget is not None and total > budget:
            return None, "overrun"
        return w, "ok"

    def _constrained_interval(self, plane: PlaneMpc, servo_out: ControlOutput,
                              state: Sequence[float], p_ref: float, spent: list[float]
                              ) -> ControlOutput:
        try:
            x = plane._begin(*state)
            y0 = plane.outputs(x, p_ref)  # once: the check and the QP's bounds
            if plane._rows_ok(y0):
                plane.counters.last_status = "lq"
                plane.last_corrections = np.zeros_like(plane.last_corrections)
                return servo_out
            plane.counters.active += 1
            w, status = self._interval_solution(plane, y0, spent)
            plane.counters.last_status = status
            if w is None:
                plane._fallback(status)
                return servo_out
            nc = plane.qp.nc
            plane.last_slack = (float(w[nc]), float(w[nc + 1]))
            plane.last_corrections = np.array(w[:nc]).reshape(-1, 2)
            used = plane.last_slack[0] > 1e-6 or plane.last_slack[1] > 1e-3
            return plane._command(servo_out, state, w[:2], used)
        except Exception as error:  # e.g. a ZeroDivisionError of the nonlinear ZMP: LQ law
            plane._fallback(f"error: {type(error).__name__}")
            return servo_out

    def _interval_solution(self, plane: PlaneMpc, y0: np.ndarray, spent: list[float]
                           ) -> tuple[np.ndarray | None, str]:
        blower, bupper = plane.qp.bounds(plane.prediction, y0)
        return self._solve(plane.qp, blower, bupper, [plane.counters], spent)

    def _constrained_polygon(self, outs: list[ControlOutput],
                             states: Sequence[Sequence[float]],
                             references: Sequence[float]) -> list[ControlOutput]:
        planes = self.plane_mpcs
        qp = self.polygon_qp
        assert qp is not None
        xs = [plane._begin(*state) for plane, state in zip(planes, states, strict=True)]
        y0s = [plane.outputs(x, r) for plane, x, r in zip(planes, xs, references, strict=True)]
        preds = [plane.prediction for plane in planes]
        if qp.lq_ok(preds, y0s):
            for plane in planes:
                plane.counters.last_status = "lq"
                plane.last_corrections = np.zeros_like(plane.last_corrections)
            return outs
        for plane in planes:
            plane.counters.active += 1
        blower, bupper = qp.bounds(preds, y0s)
        w, status = self._solve(qp, blower, bupper, [p.counters for p in planes], [0.0])
        if w is None:
            for plane in planes:
                plane._fallback(status)
            return outs
        w = qp.unshift(w)
        s_poly = float(w[qp.s_poly])
        commands = []
        for i, (plane, out, state) in enumerate(zip(planes, outs, states, strict=True)):
            plane.counters.last_status = status
            sq, su = qp.s_cols[i]
            plane.last_slack = (max(s_poly, float(w[sq])), float(w[su]))
            col = qp.c_cols[i]
            nc = plane.prediction.G.shape[1]
            plane.last_corrections = np.array(w[col:col + nc]).reshape(-1, 2)
            used = plane.last_slack[0] > 1e-6 or plane.last_slack[1] > 1e-3
            commands.append(plane._command(out, state, w[col:col + 2], used))
        return commands

    # -- one plane: the calling form of ServoController.step ---------------------------------

    def _only(self) -> PlaneMpc:
        if len(self.plane_mpcs) != 1:
            raise AttributeError(f"a SupportMpc of {len(self.plane_mpcs)} planes has no "
                                 f"one-plane API: use step_planes and planes[i]")
        return self.plane_mpcs[0]

    def step(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float, p: float,
             p_ref: float, dt: float, freeze: bool = False) -> ControlOutput:
        """One plane: integrate over ``dt`` (as ServoController.step), then the constrained
        command. Raises ValueError on a non-finite input or a negative dt (as ServoController),
        and on an MPC of several planes (use :meth:`step_planes`)."""
        if len(self.plane_mpcs) != 1:
            raise ValueError(f"step is the one-plane form; this SupportMpc has "
                             f"{len(self.plane_mpcs)} planes: use step_planes")
        plane = self.plane_mpcs[0]
        servo_out = plane.servo.step(theta1, theta2, dtheta1, dtheta2, p, p_ref, dt, freeze)
        plane.counters.periods += 1
        return self._constrained_interval(plane, servo_out, (theta1, theta2, dtheta1, dtheta2),
                                          p_ref, [0.0])

    @property
    def counters(self) -> MpcCounters:
        return self._only().counters

    @counters.setter
    def counters(self, counters: MpcCounters) -> None:
        self._only().counters = counters

    @property
    def servo(self) -> ServoController:
        return self._only().servo

    @property
    def design(self) -> LqDesign:
        return self._only().design

    @property
    def robot(self) -> RobotParameters | None:
        return self._only().robot

    @property
    def prediction(self) -> MpcPrediction:
        return self._only().prediction

    @property
    def solver(self) -> QpSolver:
        qp = self.polygon_qp if self.polygon_qp is not None else self._only().qp
        assert qp is not None
        return qp.solver

    @property
    def nonlinear_offset(self) -> float:
        return self._only().nonlinear_offset

    @property
    def last_correction(self) -> np.ndarray:
        return self._only().last_correction

    @property
    def last_slack(self) -> tuple[float, float]:
        return self._only().last_slack

    @property
    def z(self) -> float:
        return self._only().z

    @property
    def v(self) -> float:
        return self._only().v

    @property
    def gain(self) -> np.ndarray:
        return self._only().gain

    @property
    def limits(self) -> tuple[float, float]:
        return self._only().limits

    def reset(self, z: float = 0.0, v: float = 0.0) -> None:
        self._only().reset(z, v)

    def set_limits(self, limits: Sequence[float]) -> None:
        self._only().set_limits(limits)

    def match_command(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float,
                      u1: float, u2: float) -> bool:
        return self._only().match_command(theta1, theta2, dtheta1, dtheta2, u1, u2)

    def law(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float, z: float,
            v: float) -> tuple[float, float]:
        return self._only().law(theta1, theta2, dtheta1, dtheta2, z, v)

    def bounds(self, x: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """One plane: (blower, bupper) of the QP rows for state x and reference r."""
        plane = self._only()
        return plane.qp.bounds(plane.prediction, plane.outputs(x, r))

    def lq_prediction_ok(self, x: np.ndarray, r: float, tol: float = 1e-9) -> bool:
        """One plane: True when the LQ law (c = 0) keeps every predicted constraint."""
        return self._only().lq_prediction_ok(x, r, tol)

    def correction(self, x: np.ndarray, r: float) -> tuple[np.ndarray | None, str]:
        """One plane: c_0 from the QP, or (None, reason) on a failure."""
        plane = self._only()
        w, status = self._interval_solution(plane, plane.outputs(x, r), [0.0])
        if w is None:
            return None, status
        nc = plane.qp.nc
        plane.last_slack = (float(w[nc]), float(w[nc + 1]))
        return w[:2], status
