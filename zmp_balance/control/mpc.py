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

Fallback. A solver error, a non-optimal exit, a non-finite solution or a solve longer than
``time_budget`` gives the LQ law for that period (clipped to the limits), counted in
:class:`MpcCounters`. The command is always finite and within ``acceleration_limits``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from zmp_balance.control.design import LqDesign
from zmp_balance.control.law import ControlOutput, ServoController
from zmp_balance.control.model import RobotParameters, linear_zmp, nonlinear_zmp
from zmp_balance.control.options import ControllerConfig

__all__ = [
    "DEFAULT_BLOCKS",
    "DEFAULT_HORIZON",
    "FailingSolver",
    "InjectedFailureError",
    "MpcCounters",
    "MpcPrediction",
    "QpSolver",
    "SupportMpc",
    "build_prediction",
    "check_points",
    "daqp_solver",
    "support_mpc_for",
]

DEFAULT_HORIZON = 1.2
"""Seconds over which the ZMP and command constraints are checked (about 3.5 / ω of the
default robot, ω = sqrt(g / z_com): a capture is decided within it)."""

DEFAULT_BLOCKS = (0.002, 0.004, 0.008, 0.016, 0.03, 0.05, 0.08, 0.12, 0.2, 0.3)
"""Durations [s] over which the correction c is held; c = 0 (the LQ law) after their sum
(the ``mpc.blocks`` default of the parameter schema)."""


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

    ``solve`` returns (w, ok); the default implementation is DAQP (dual active set, dense),
    which keeps its working set between calls: the warm start of the period before.
    """

    def setup(self, h: np.ndarray, f: np.ndarray, a: np.ndarray) -> None:
        raise NotImplementedError

    def solve(self, blower: np.ndarray, bupper: np.ndarray) -> tuple[np.ndarray, bool]:
        raise NotImplementedError


class _Daqp(QpSolver):
    def __init__(self, iter_limit: int = 1000) -> None:
        import daqp  # a dependency only of this mode

        self._daqp = daqp
        self._iter_limit = iter_limit
        self._model = None

    def setup(self, h: np.ndarray, f: np.ndarray, a: np.ndarray) -> None:
        self._h, self._f, self._a = (np.ascontiguousarray(x, dtype=float) for x in (h, f, a))
        self._model = None

    def solve(self, blower: np.ndarray, bupper: np.ndarray) -> tuple[np.ndarray, bool]:
        if self._model is None:
            model = self._daqp.Model()
            model.setup(self._h, self._f, self._a, np.ascontiguousarray(bupper),
                        np.ascontiguousarray(blower))
            model.settings = {"iter_limit": self._iter_limit}
            self._model = model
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

    def setup(self, h: np.ndarray, f: np.ndarray, a: np.ndarray) -> None:
        self.inner.setup(h, f, a)

    def solve(self, blower: np.ndarray, bupper: np.ndarray) -> tuple[np.ndarray, bool]:
        self.calls += 1
        if self.calls % self.every == 0:
            raise InjectedFailureError(f"injected failure of solve {self.calls}")
        return self.inner.solve(blower, bupper)


def daqp_solver() -> QpSolver:
    """The default QP solver (DAQP, see benchmarks/mpc.py for the comparison)."""
    return _Daqp()


def support_mpc_for(config: ControllerConfig, design: LqDesign,
                    solver: QpSolver | None = None) -> SupportMpc:
    """The :class:`SupportMpc` of a controller's parameters (``balance_mode: mpc``): the
    design's gain, ``support_interval``, ``acceleration_limits``, ``robot.*`` (the nonlinear
    offset) and ``mpc.*``; ``mpc.time_budget`` × the period is the wall-time budget of a solve;
    ``mpc.inject_failure_every`` > 0 wraps the solver in :class:`FailingSolver` (a test hook).
    Takes 30 / 64 / 110 ms at 200 / 500 / 1000 Hz: call it off the control path."""
    options = config.mpc
    plane = config.sagittal
    solver = solver if solver is not None else daqp_solver()
    if options.inject_failure_every > 0:
        solver = FailingSolver(solver, options.inject_failure_every)
    return SupportMpc(design, plane.support_interval, plane.acceleration_limits,
                      zmp_margin=options.zmp_margin, horizon=options.horizon,
                      blocks=options.blocks, solver=solver,
                      time_budget=options.time_budget / config.control_rate_hz,
                      slack_weight=options.slack_weight, robot=plane.robot,
                      joint_bounds=plane.mpc_joint_bounds)


class SupportMpc:
    """u = −K x + c: the LQ servo corrected to keep the ZMP inside the foot (module docstring).

    Same calling form as :meth:`ServoController.step`. The integrators z, v and their
    anti-windup are the :class:`ServoController`'s (``servo``), so with no constraint active the
    command is the LQ servo's, bit for bit (the QP is not even run: the LQ prediction is checked
    first). ``solver``: a :class:`QpSolver` (default DAQP). ``time_budget`` [s]: a longer solve
    falls back to LQ for that period (None: never; a node uses a fraction of the period).
    ``slack_weight``: exact-penalty weight [cost per m] of the soft ZMP rows (1 % of it per
    rad/s² for the later command rows).
    """

    def __init__(self, design: LqDesign, support_interval: tuple[float, float],
                 acceleration_limits: tuple[float, float], zmp_margin: float = 0.01,
                 horizon: float = DEFAULT_HORIZON, blocks: Sequence[float] = DEFAULT_BLOCKS,
                 solver: QpSolver | None = None, time_budget: float | None = None,
                 slack_weight: float = 1e4, anti_windup: bool = True,
                 robot: RobotParameters | None = None,
                 joint_bounds: Sequence[float] | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        limits = (float(acceleration_limits[0]), float(acceleration_limits[1]))
        if not all(math.isfinite(x) and x > 0.0 for x in limits):
            raise ValueError(f"acceleration_limits must be finite and > 0, got {list(limits)}")
        if not (math.isfinite(zmp_margin) and zmp_margin >= 0.0):
            raise ValueError(f"zmp_margin = {zmp_margin!r}: must be a finite length >= 0 in m")
        if time_budget is not None and not (math.isfinite(time_budget) and time_budget > 0.0):
            raise ValueError(f"time_budget = {time_budget!r}: must be > 0 s or None")
        self.design = design
        self.servo = ServoController(design.K, limits, anti_windup)
        self.prediction = build_prediction(design, support_interval, limits, zmp_margin,
                                           horizon, blocks, joint_bounds)
        self.robot = robot
        self._zmp_rows = np.flatnonzero(self.prediction.zmp)
        self.nonlinear_offset = 0.0
        self.time_budget = time_budget
        self.counters = MpcCounters()
        self._clock = clock
        self._limits = limits
        pred = self.prediction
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
        self._a = np.vstack([slack_rows, a_up[hard], a_up[soft], a_lo[soft]])
        self._rows = (np.flatnonzero(hard), np.flatnonzero(soft))
        # Exact penalties [cost per m, per rad/s²] well above the multipliers a feasible
        # correction needs (about 1e2 per m for the default robot), plus a quadratic term that
        # keeps the QP strictly convex; kept moderate for the solver's conditioning.
        self._w_p = slack_weight
        self._w_u = slack_weight * 1e-2
        h = np.zeros((nc + 2, nc + 2))
        h[:nc, :nc] = pred.H
        h[nc, nc] = self._w_p * 10.0
        h[nc + 1, nc + 1] = self._w_u * 1e-1
        f = np.zeros(nc + 2)
        f[nc], f[nc + 1] = self._w_p, self._w_u
        self._h, self._f = h, f
        self._nc = nc
        self._solver = solver if solver is not None else daqp_solver()
        self._solver.setup(h, f, self._a)
        self._inf = 1e30
        self.last_correction = np.zeros(2)
        self.last_slack = (0.0, 0.0)

    # -- pass-throughs so a node can use it where it uses a ServoController ---------------------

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

    # -- the period ---------------------------------------------------------------------------

    def _outputs(self, x: np.ndarray, r: float) -> np.ndarray:
        """Predicted constraint rows with c = 0, the ZMP rows shifted by the nonlinear offset."""
        y0 = self.prediction.F @ x + self.prediction.e * r
        if self.nonlinear_offset:
            y0[self._zmp_rows] += self.nonlinear_offset
        return y0

    def bounds(self, x: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """(blower, bupper) of the QP rows for state x and reference r."""
        pred = self.prediction
        y0 = self._outputs(x, r)
        hard, soft = self._rows
        lo_h, hi_h = pred.lo[hard] - y0[hard], pred.hi[hard] - y0[hard]
        ns = soft.size
        inf = self._inf
        blower = np.concatenate([(0.0, 0.0), lo_h, np.full(ns, -inf), pred.lo[soft] - y0[soft]])
        bupper = np.concatenate([(inf, inf), hi_h, pred.hi[soft] - y0[soft], np.full(ns, inf)])
        return blower, bupper

    def lq_prediction_ok(self, x: np.ndarray, r: float, tol: float = 1e-9) -> bool:
        """True when the LQ law (c = 0) keeps every predicted constraint."""
        pred = self.prediction
        y0 = self._outputs(x, r)
        return bool(np.all(y0 >= pred.lo - tol) and np.all(y0 <= pred.hi + tol))

    def correction(self, x: np.ndarray, r: float) -> tuple[np.ndarray | None, str]:
        """c_0 from the QP, or (None, reason) on a failure."""
        blower, bupper = self.bounds(x, r)
        nc = self._nc
        start = self._clock()
        try:
            w, ok = self._solver.solve(blower, bupper)
        except Exception as error:
            self.counters.record_time(self._clock() - start)
            return None, f"error: {type(error).__name__}"
        elapsed = self._clock() - start
        self.counters.record_time(elapsed)
        if not ok:
            return None, "not optimal"
        if w.shape != (nc + 2,) or not np.all(np.isfinite(w)):
            return None, "non-finite"
        if self.time_budget is not None and elapsed > self.time_budget:
            return None, "overrun"
        self.last_slack = (float(w[nc]), float(w[nc + 1]))
        return w[:2], "ok"

    def step(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float, p: float,
             p_ref: float, dt: float, freeze: bool = False) -> ControlOutput:
        """Integrate over ``dt`` (as ServoController.step), then the constrained command.

        Raises ValueError on a non-finite input or a negative dt (as ServoController).
        """
        servo_out = self.servo.step(theta1, theta2, dtheta1, dtheta2, p, p_ref, dt, freeze)
        counters = self.counters
        counters.periods += 1
        try:
            return self._constrained(servo_out, theta1, theta2, dtheta1, dtheta2, p_ref)
        except Exception as error:  # e.g. a ZeroDivisionError of the nonlinear ZMP: LQ law
            counters.fallbacks += 1
            counters.failures += 1
            counters.last_status = counters.last_fallback = f"error: {type(error).__name__}"
            return servo_out

    def _constrained(self, servo_out: ControlOutput, theta1: float, theta2: float,
                     dtheta1: float, dtheta2: float, p_ref: float) -> ControlOutput:
        counters = self.counters
        x = np.array([theta1, theta2, dtheta1, dtheta2, self.servo.z, self.servo.v])
        if self.robot is not None:
            # The linear ZMP (eq. 7) misses the links' centripetal terms, which after a push are
            # centimetres: hold the nonlinear model's offset at this state over the horizon.
            u1, u2 = self.servo.law(theta1, theta2, dtheta1, dtheta2, x[4], x[5])
            offset = (nonlinear_zmp(self.robot, theta1, theta2, dtheta1, dtheta2, u1, u2)
                      - linear_zmp(self.robot, theta1, theta2, u1, u2))
            self.nonlinear_offset = offset if math.isfinite(offset) else 0.0
        self.last_correction = np.zeros(2)
        self.last_slack = (0.0, 0.0)
        if self.lq_prediction_ok(x, p_ref):
            counters.last_status = "lq"
            return servo_out
        counters.active += 1
        c, status = self.correction(x, p_ref)
        counters.last_status = status
        if c is None:
            counters.last_fallback = status
            counters.fallbacks += 1
            if status == "overrun":
                counters.overruns += 1
            else:
                counters.failures += 1
            return servo_out
        counters.solved += 1
        if self.last_slack[0] > 1e-6 or self.last_slack[1] > 1e-3:
            counters.slack_used += 1
        u1, u2 = self.servo.law(theta1, theta2, dtheta1, dtheta2, self.servo.z, self.servo.v)
        u1, u2 = u1 + float(c[0]), u2 + float(c[1])
        lim1, lim2 = self._limits
        if not (math.isfinite(u1) and math.isfinite(u2)):  # cannot happen with finite c; guard
            counters.fallbacks += 1
            counters.failures += 1
            counters.last_status = counters.last_fallback = "non-finite"
            return servo_out
        saturated = not (abs(u1) <= lim1 and abs(u2) <= lim2)
        self.last_correction = np.array([float(c[0]), float(c[1])])
        u1 = lim1 if u1 > lim1 else (-lim1 if u1 < -lim1 else u1)
        u2 = lim2 if u2 > lim2 else (-lim2 if u2 < -lim2 else u2)
        return ControlOutput(u1, u2, saturated, servo_out.integrating)
