"""Closed-loop simulation of the LQ servo and the step metrics of Fig. 7.

Two plants:

* :func:`simulate_linear`: the linear model with the continuous controller, integrated exactly
  (matrix exponential of the closed loop, reference held over each output sample). Works for
  any :class:`~zmp_balance.control.design.LqDesign` (two-mass or one-mass servo).
* :func:`simulate_sampled`: the two-mass kinematics θ̈ = u with the nonlinear (or linear) ZMP,
  the controller sampled at ``rate_hz`` through :class:`~zmp_balance.control.law.ServoController`
  (the same code the node runs), commands held between samples.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from zmp_balance.control.design import LqDesign
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import RobotParameters, linear_zmp, nonlinear_zmp
from zmp_balance.control.reference import ReferenceProfile

__all__ = [
    "MAX_SAMPLES",
    "Reference",
    "NOT_SETTLED",
    "SimulationResult",
    "StepMetrics",
    "format_settling",
    "simulate_linear",
    "simulate_sampled",
    "step_metrics",
]


MAX_SAMPLES = 2_000_000
"""Most samples one simulation stores (about 90 bytes each: 180 MB); beyond, ValueError names
the duration instead of numpy failing with a MemoryError deep inside."""


def _check_samples(samples: int, duration: float, step: str) -> int:
    if samples > MAX_SAMPLES:
        raise ValueError(f"duration = {duration!r} s: {samples:.3g} samples of {step}, above "
                         f"the bound of {MAX_SAMPLES:.3g} that fit in memory")
    return samples


Reference = ReferenceProfile
"""p_ref(t): the setpoint node's profiles, e.g. ``Reference("step", 0.1)`` (step of 0.1 m at
``step_time``), ``Reference("ramp", 0.02)``, ``Reference("sine", 0.05, period=20.0)``."""

DEFAULT_STEP = ReferenceProfile("step", amplitude=0.1, step_time=0.0)
"""The paper's reference: a 0.1 m step at t = 0."""


@dataclass(frozen=True)
class StepMetrics:
    """Step-response figures of the ZMP p [m, s, rad, rad/s²].

    rise_time: first time p reaches 90 % of the step (nan if never); settling_time: last time
    |p − p_ref| exceeds 2 % of the step (0 if never), None if the response is still outside
    the ±2 % band (or not a number) at the end of the run: it has not settled, and the run's
    length is no settling time; undershoot: largest excursion opposite to the step (>= 0).
    """

    zmp_final: float
    rise_time: float
    settling_time: float | None
    undershoot: float
    theta1_peak: float
    theta2_peak: float
    u_peak: tuple[float, ...]
    theta2_final: float

    def as_dict(self) -> dict[str, float | list[float] | None]:
        return {"zmp_final": self.zmp_final, "rise_time": self.rise_time,
                "settling_time": self.settling_time, "undershoot": self.undershoot,
                "theta1_peak": self.theta1_peak, "theta2_peak": self.theta2_peak,
                "u_peak": list(self.u_peak), "theta2_final": self.theta2_final}


@dataclass
class SimulationResult:
    """Time series on a common grid: t [s], x (N×n: θ..., θ̇..., z, v), u (N×m), p, p_ref."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    p: np.ndarray
    p_ref: np.ndarray
    n_joints: int
    metrics: StepMetrics | None = field(default=None)

    @property
    def theta(self) -> np.ndarray:
        return self.x[:, : self.n_joints]

    @property
    def dtheta(self) -> np.ndarray:
        return self.x[:, self.n_joints: 2 * self.n_joints]

    @property
    def z(self) -> np.ndarray:
        return self.x[:, 2 * self.n_joints]

    @property
    def v(self) -> np.ndarray:
        if self.x.shape[1] > 2 * self.n_joints + 1:
            return self.x[:, 2 * self.n_joints + 1]
        return np.zeros_like(self.t)


def step_metrics(t: np.ndarray, p: np.ndarray, theta: np.ndarray, u: np.ndarray, step: float,
                 initial: float = 0.0, t0: float = 0.0) -> StepMetrics:
    """Metrics of a step of size ``step`` from ``initial`` at ``t0`` (see StepMetrics)."""
    if step == 0.0 or not math.isfinite(step):
        raise ValueError(f"step = {step!r}: must be finite and non-zero")
    after = t >= t0
    ta, pa = t[after], p[after]
    direction = math.copysign(1.0, step)
    progress = (pa - initial) * direction
    reached = np.nonzero(progress >= 0.9 * abs(step))[0]
    rise = float(ta[reached[0]] - t0) if reached.size else math.nan
    # "not <=" so that a NaN sample counts as outside the band.
    outside = np.nonzero(~(np.abs(pa - (initial + step)) <= 0.02 * abs(step)))[0]
    settling: float | None
    if not outside.size:
        settling = 0.0
    elif outside[-1] == pa.size - 1:
        settling = None  # still outside when the run ends: no settling time to report
    else:
        settling = float(ta[outside[-1]] - t0)
    theta2 = theta[:, 1] if theta.shape[1] > 1 else np.zeros_like(t)
    return StepMetrics(
        zmp_final=float(p[-1]),
        rise_time=rise,
        settling_time=settling,
        undershoot=float(max(0.0, -progress.min())),
        theta1_peak=float(np.max(np.abs(theta[:, 0]))),
        theta2_peak=float(np.max(np.abs(theta2))),
        u_peak=tuple(float(x) for x in np.max(np.abs(u), axis=0)),
        theta2_final=float(theta2[-1]),
    )


NOT_SETTLED = "not settled"


def format_settling(settling_time: float | None, digits: int = 3) -> str:
    """A settling time [s] as text with ``digits`` decimals, ``not settled`` for None."""
    return NOT_SETTLED if settling_time is None else f"{settling_time:.{digits}f}"


def _metrics_for(reference: ReferenceProfile, t, p, theta, u) -> StepMetrics | None:
    if reference.kind != "step" or reference.amplitude == 0.0:
        return None
    return step_metrics(t, p, theta, u, reference.amplitude, reference.offset,
                        reference.step_time)


def simulate_linear(design: LqDesign, reference: ReferenceProfile | None = None,
                    duration: float = 5.0, dt: float = 1e-3) -> SimulationResult:
    """Linear plant, continuous controller u = −K x (for a discrete design, K is used as if it
    were continuous). Exact between samples for a reference held per sample."""
    reference = reference or DEFAULT_STEP
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"duration = {duration!r}: must be > 0 s")
    if not (math.isfinite(dt) and 0.0 < dt <= duration):
        raise ValueError(f"dt = {dt!r}: must be in (0, duration]")
    sys = design.servo.system
    n = sys.n_states
    a_cl = sys.A - sys.B @ design.K
    e = np.zeros((n, 1))
    e[design.servo.z_index, 0] = 1.0  # ż = p_ref − p
    big = np.zeros((n + 1, n + 1))
    big[:n, :n], big[:n, n:] = a_cl, e
    phi = scipy.linalg.expm(big * dt)
    ad, bd = phi[:n, :n], phi[:n, n]
    steps = _check_samples(round(duration / dt), duration, f"dt = {dt:g} s")
    t = np.arange(steps + 1) * dt
    r = np.array([reference(ti) for ti in t])
    x = np.zeros((steps + 1, n))
    for k in range(steps):
        x[k + 1] = ad @ x[k] + bd * r[k + 1 if reference.kind == "step" else k]
    u = -x @ design.K.T
    p = x @ sys.C[0] + u @ sys.D[0]
    n_joints = sys.n_inputs
    result = SimulationResult(t, x, u, p, r, n_joints)
    result.metrics = _metrics_for(reference, t, p, result.theta, u)
    return result


def simulate_sampled(design: LqDesign, robot: RobotParameters,
                     reference: ReferenceProfile | None = None, duration: float = 5.0,
                     rate_hz: float = 1000.0,
                     physics_rate_hz: float = 1000.0,
                     zmp_model: str = "nonlinear",
                     limits: tuple[float, float] = (math.inf, math.inf),
                     disturbance: Callable[[float], tuple[float, float]] | None = None
                     ) -> SimulationResult:
    """Two-mass plant (θ̈ = u, ZMP nonlinear or linear) with the controller sampled at
    ``rate_hz``. Output on the physics grid. ``disturbance(t)`` adds [θ̈1, θ̈2] to the plant."""
    if design.K.shape != (2, 6):
        raise ValueError("simulate_sampled needs a two-mass design (K 2x6)")
    if zmp_model not in ("nonlinear", "linear"):
        raise ValueError(f"zmp_model = {zmp_model!r}: must be nonlinear or linear")
    for name, value in (("rate_hz", rate_hz), ("physics_rate_hz", physics_rate_hz),
                        ("duration", duration)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} = {value!r}: must be > 0")
    reference = reference or DEFAULT_STEP
    h = 1.0 / physics_rate_hz
    ratio = physics_rate_hz / rate_hz
    control_every = round(ratio)
    if control_every < 1 or abs(ratio - control_every) > 1e-9 * ratio:
        # Otherwise the controller would silently run at another rate than its gain's.
        raise ValueError(f"physics_rate_hz = {physics_rate_hz!r} must be a whole multiple of "
                         f"rate_hz = {rate_hz!r}")
    steps = _check_samples(round(duration * physics_rate_hz), duration,
                           f"1/physics_rate_hz = {h:g} s")
    controller = ServoController(design.K, limits)
    t = np.empty(steps + 1)
    x = np.empty((steps + 1, 6))
    u_log = np.empty((steps + 1, 2))
    p_log = np.empty(steps + 1)
    r_log = np.empty(steps + 1)
    th1 = th2 = dth1 = dth2 = 0.0
    u1 = u2 = 0.0
    dt_control = control_every * h
    nonlinear = zmp_model == "nonlinear"

    def measure(a1: float, a2: float) -> float:
        if nonlinear:
            return nonlinear_zmp(robot, th1, th2, dth1, dth2, a1, a2)
        return linear_zmp(robot, th1, th2, a1, a2)

    a1 = a2 = 0.0
    for k in range(steps + 1):
        tk = k * h
        r = reference(tk)
        if k % control_every == 0:
            # The sensor sees the ZMP with the acceleration still in force before this command.
            out = controller.step(th1, th2, dth1, dth2, measure(a1, a2), r,
                                  dt_control if k else 0.0)
            u1, u2 = out.u1, out.u2
        a1, a2 = u1, u2
        if disturbance is not None:
            d1, d2 = disturbance(tk)
            a1, a2 = a1 + d1, a2 + d2
        p = measure(a1, a2)
        t[k] = tk
        x[k] = (th1, th2, dth1, dth2, controller.z, controller.v)
        u_log[k] = (u1, u2)
        p_log[k] = p
        r_log[k] = r
        # Exact integration of θ̈ = a over one physics step (a held).
        th1 += h * dth1 + 0.5 * h * h * a1
        th2 += h * dth2 + 0.5 * h * h * a2
        dth1 += h * a1
        dth2 += h * a2
    result = SimulationResult(t, x, u_log, p_log, r_log, 2)
    result.metrics = _metrics_for(reference, t, p_log, result.theta, u_log)
    return result
