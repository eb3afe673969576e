"""The joint drives' closed loop fitted to a recording: bandwidth, damping, delay, offset
(ROS-free; ``zmp_analysis identify``, docs/command_interfaces.md "Identifying the drives").

``command_interface: position | velocity`` with ``servo.lead`` sends the drives' inverse, so
the controller needs the drives' ``servo.bandwidth_hz`` [ankle, waist] and
``servo.damping_ratio``. The model is the one the plant's ``ServoDrive`` (``plants/drives.py``)
simulates and the lead inverts, per joint (ω = 2π f):

* position: θ̈ = ω² (r(t − τ) + o − θ) − 2ζω θ̇, i.e. θ/r = ω²/(s² + 2ζωs + ω²), with a
  pure delay τ [s] and a constant offset o [rad]: a load L (torque over inertia, rad/s², e.g.
  gravity) on a PD drive stands it off its setpoint by o = L/ω² = load/k_p;
* velocity: θ̈ = ω (w(t − τ) − θ̇), i.e. θ̇/w = ω/(s + ω), with a pure delay τ.

The setpoint r(t) (w(t)) is rebuilt from the recorded commands c_k at their times t_k, either
**linear** between them (the default: the project's simulated drives and interpolating drives,
e.g. cyclic synchronous position with interpolation, ramp from one setpoint to the next over
one period, which is the linear interpolation of the c_k delayed by that period, so the period
lands in τ) or **held** (``hold``: a drive that applies each setpoint at once). τ is then the
whole lag between the recorded command time and the drive's own setpoint: transport,
interpolation, the drive's cycle.

Method. The model is simulated from the recorded state at the first joint state after the
first command, exactly for the rebuilt setpoint, on a uniform grid of the joint states' median
interval: each cell gets the response to the setpoint's value and slope at its start plus, for
each command inside the cell, the response to its step (held) or change of slope (linear) from
its time on, from the loop's transition matrix in closed form; the recursion runs in
``scipy.signal.lfilter``, and each joint state is reached the same way from the grid point
before it, so irregular (networked) times cost no accuracy. That also keeps the response
smooth in τ, so the optimiser can move it. The parameters (f, ζ, τ, o) or (f, τ) minimise the
sum of squared errors on the recorded position (position drives) or velocity (velocity
drives), ``scipy.optimize.least_squares`` (trust region, bounds), started from the best few
points of a coarse scan over f and τ (ζ 0.7, o solved linearly there).

Quality and refusal (:class:`IdentificationError`, one line): a setpoint that does not move
(no excitation); R² = 1 − Σe²/Σ(y − ȳ)² below :data:`MIN_R_SQUARED` (the model does not
describe the drive, or the recording is mostly noise); f or ζ at a bound of the search; or a
standard error (white-noise covariance s² (JᵀJ)⁻¹ at the optimum) of f above
:data:`MAX_BANDWIDTH_ERROR` of f or of ζ above :data:`MAX_DAMPING_ERROR`: the recording does
not separate the parameters (e.g. a slow ramp fixes only the lag 2ζ/ω + τ).

The controller's parameters (:func:`servo_parameters`): each model joint's bandwidth is the
harmonic mean of its joints' (a group moves together and the model reads the group's mean
angle, whose lag to first order is the mean of the joints' lags 1/ω (velocity) or 2ζ/ω
(position, ζ alike); one joint: its own value); every plane's θ1 joints are the ankle, the θ2
joints the waist (the controller takes one ``servo.bandwidth_hz`` for all planes). The one
``servo.damping_ratio`` is the mean of the position drives' ζ. A group whose drives differ by
more than :data:`GROUP_SPREAD` (or ζ by more than :data:`DAMPING_SPREAD`) gets a warning:
tune them alike.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "INTERFACES", "SETPOINT_MODELS", "DriveFit", "DriveLog", "Identification",
    "IdentificationError", "ServoParameters", "fit_drive", "identify", "servo_parameters",
    "servo_yaml", "simulate_drive",
]

INTERFACES = ("position", "velocity")
SETPOINT_MODELS = ("linear", "hold")
MODEL_JOINTS = ("ankle", "waist")

MIN_R_SQUARED = 0.9
"""Below this the model explains less than 90 % of the response's variance: noise of a third
of the response's spread, or a drive that is not this model (saturation, friction)."""
MAX_BANDWIDTH_ERROR = 0.1
"""Relative standard error of f above which a fit is refused: the lead balances with a model
off by x0.7 or x1.4 (docs/command_interfaces.md), so 10 % (1 sigma) keeps 3 sigma inside."""
MAX_DAMPING_ERROR = 0.1
"""Standard error of ζ above which a position fit is refused (ζ enters the lead as 2ζ/ω)."""
GROUP_SPREAD = 0.2
"""Relative spread (max − min over the harmonic mean) of a group's bandwidths that warns."""
DAMPING_SPREAD = 0.1
"""Spread of the position drives' ζ (max − min) that warns: the controller takes one ζ."""
MIN_SAMPLES = 20
MAX_GRID_POINTS = 4_000_000
"""About 4 x 32 MB of working arrays per evaluation; 4e6 is 2000 s at 2 kHz of joint states."""
MAX_DELAY = 0.25
"""Longest delay searched [s]: a 4 Hz command stream interpolated over its period."""
DAMPING_BOUNDS = (0.02, 10.0)
_SCAN_POINTS = 16
_STARTS = 3


class IdentificationError(ValueError):
    """A recording the drives cannot be identified from; ``str()`` is one line."""


@dataclass(frozen=True)
class DriveLog:
    """A recording of commanded joints: joint states and commands, one column per joint.

    ``names``: the commanded joints, the command's order; ``state_time`` (n,) [s] with
    ``position`` (n, J) [rad] and ``velocity`` (n, J) [rad/s]; ``command_time`` (m,) [s] with
    ``command`` (m, J) [rad | rad/s], the setpoint each joint was sent. NaN: no sample of that
    joint in that row. Times on one clock, any origin. ``source``, ``notes``: for the report.
    """

    names: tuple[str, ...]
    state_time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    command_time: np.ndarray
    command: np.ndarray
    source: str = ""
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n, m, j = len(self.state_time), len(self.command_time), len(self.names)
        shapes = {"position": (self.position, n), "velocity": (self.velocity, n),
                  "command": (self.command, m)}
        for name, (array, rows) in shapes.items():
            if np.shape(array) != (rows, j):
                raise ValueError(f"DriveLog.{name} has shape {np.shape(array)}, expected "
                                 f"({rows}, {j})")


@dataclass(frozen=True)
class DriveFit:
    """One joint's drive: ``bandwidth_hz`` f (ω = 2π f), ``damping_ratio`` ζ (position only,
    else None), ``delay`` τ [s], ``offset`` o [rad] (position only, else None); the fit's
    ``rms_residual`` [rad | rad/s], ``r_squared``, ``normalised_residual`` (rms residual over
    the response's standard deviation), ``samples`` used, ``window`` [s] of the recording's
    clock, and ``standard_errors`` per parameter (white-noise estimate)."""

    joint: str
    interface: str
    setpoint_model: str
    bandwidth_hz: float
    damping_ratio: float | None
    delay: float
    offset: float | None
    rms_residual: float
    r_squared: float
    normalised_residual: float
    samples: int
    window: tuple[float, float]
    standard_errors: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return {"joint": self.joint, "interface": self.interface,
                "setpoint_model": self.setpoint_model, "bandwidth_hz": self.bandwidth_hz,
                "damping_ratio": self.damping_ratio, "delay": self.delay,
                "offset": self.offset, "rms_residual": self.rms_residual,
                "r_squared": self.r_squared, "normalised_residual": self.normalised_residual,
                "samples": self.samples, "window": list(self.window),
                "standard_errors": dict(self.standard_errors)}


@dataclass(frozen=True)
class ServoParameters:
    """What the controller takes: ``bandwidth_hz`` [ankle, waist] and ``damping_ratio``
    (None on velocity drives: they have none), with how each was made (``how``) and
    ``warnings``."""

    bandwidth_hz: tuple[float, float]
    damping_ratio: float | None
    how: dict[str, str]
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class Identification:
    """Every joint's :class:`DriveFit`, which model joint it drives, and the parameters."""

    interface: str
    setpoint_model: str
    fits: tuple[DriveFit, ...]
    model_joints: tuple[str, ...]
    servo: ServoParameters
    source: str = ""
    notes: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {"interface": self.interface, "setpoint_model": self.setpoint_model,
                "source": self.source, "notes": list(self.notes),
                "joints": [{**fit.as_dict(), "model_joint": group}
                           for fit, group in zip(self.fits, self.model_joints, strict=True)],
                "servo": {"bandwidth_hz": list(self.servo.bandwidth_hz),
                          "damping_ratio": self.servo.damping_ratio},
                "servo_how": dict(self.servo.how), "warnings": list(self.servo.warnings)}


# --------------------------------------------------------------------------------------------
# The model, simulated


def _transitions(interface: str, omega: float, zeta: float, length: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each L of ``length`` [s]: Φ = e^{AL} (…, n, n), Γ(L) = ∫_0^L e^{Aσ} dσ B and
    R(L) = ∫_0^L e^{Aσ} (L − σ) dσ B (…, n): over a time L, x(L) = Φ x(0) + Γ u(0) + R u̇
    for a setpoint u linear in t. Closed forms: Γ = (I − Φ) x_u, R = x_r(L) − Φ x_r(0) from
    the steady responses x_u to u = 1 and x_r to u = t (position: x_u = [1, 0],
    x_r = [t − 2ζ/ω, 1]; velocity: x_u = 1, x_r = t − 1/ω); e^{AL} of the position loop from
    its eigenvalues −ζω ± ω√(ζ² − 1) (cos/sin below ζ = 1, cosh/sinh above, series near it)."""
    length = np.asarray(length, dtype=float)
    if interface == "velocity":
        decay = np.exp(-omega * length)
        phi = decay[..., None, None]
        gamma = -np.expm1(-omega * length)[..., None]
        ramp = (length + np.expm1(-omega * length) / omega)[..., None]
        return phi, gamma, ramp
    a = zeta * omega
    d = omega * omega * (1.0 - zeta * zeta)  # ω_d² (negative: overdamped)
    x = d * length * length
    if abs(d) * float(np.max(length)) ** 2 < 1e-6:  # near ζ = 1: the series of cos and sin
        cos = 1.0 - x / 2.0 + x * x / 24.0
        sin_over = length * (1.0 - x / 6.0 + x * x / 120.0)
    elif d > 0.0:
        wd = math.sqrt(d)
        cos, sin_over = np.cos(wd * length), np.sin(wd * length) / wd
    else:
        q = math.sqrt(-d)
        cos, sin_over = np.cosh(q * length), np.sinh(q * length) / q
    e = np.exp(-a * length)
    phi = np.empty((*length.shape, 2, 2))
    phi[..., 0, 0] = e * (cos + a * sin_over)
    phi[..., 0, 1] = e * sin_over
    phi[..., 1, 0] = -e * omega * omega * sin_over
    phi[..., 1, 1] = e * (cos - a * sin_over)
    gamma = np.stack([1.0 - phi[..., 0, 0], -phi[..., 1, 0]], axis=-1)
    c = 2.0 * zeta / omega
    ramp = np.stack([length - c + c * phi[..., 0, 0] - phi[..., 0, 1],
                     1.0 + c * phi[..., 1, 0] - phi[..., 1, 1]], axis=-1)
    return phi, gamma, ramp


class _Problem:
    """One joint's recording on the simulation grid t_n = t_0 + n h (module docstring).

    The setpoint is integrated exactly: each cell gets the response to the setpoint's value
    and slope at its start (Φ, Γ, R of :func:`_transitions` over h) plus, for every command
    inside it, the response to that command's step (held: Γ) or slope change (linear: R)
    from its time to the cell's end. A joint state between grid points is reached the same
    way from the grid point before it (the transitions over the part of the cell, and the
    commands in that part), so it is exact wherever it falls."""

    def __init__(self, interface: str, setpoint_model: str, ts: np.ndarray, y: np.ndarray,
                 x0: np.ndarray, tc: np.ndarray, c: np.ndarray, h: float) -> None:
        self.interface, self.setpoint_model = interface, setpoint_model
        self.ts, self.y, self.x0, self.tc, self.c, self.h = ts, y, x0, tc, c, h
        self.t0 = ts[0]
        self.cells = max(1, math.ceil((ts[-1] - self.t0) / h - 1e-9))
        self.grid = self.t0 + h * np.arange(self.cells + 1)
        # The grid point at or before each sample (a sample on a point up to rounding: that
        # point), and the time from it.
        self.idx = np.clip(np.floor((ts - self.t0) / h + 1e-9).astype(int), 0, self.cells - 1)
        self.part = ts - self.grid[self.idx]
        if setpoint_model == "linear":
            # Slope of segment j (after command j), 0 before the first and after the last.
            self._slopes = np.concatenate(([0.0], np.diff(c) / np.diff(tc), [0.0]))
            self._jumps = np.diff(self._slopes)  # slope change at each command
        else:
            self._slopes = np.zeros(len(c) + 1)
            self._jumps = np.concatenate(([0.0], np.diff(c)))  # step at each command

    def setpoint(self, delay: float) -> tuple[np.ndarray, np.ndarray]:
        """The setpoint delayed by ``delay`` [s] at the grid points (the value and the slope
        just after them; c_0 before the first command, the last one after)."""
        knots = self.tc + delay
        j = np.searchsorted(knots, self.grid, side="right") - 1  # last command at or before
        if self.setpoint_model == "linear":
            value = np.interp(self.grid, knots, self.c)
        else:
            value = self.c[np.maximum(j, 0)]
        return value, self._slopes[j + 1]

    def response(self, omega: float, zeta: float, delay: float, offset: float) -> np.ndarray:
        """The model's θ (position) or θ̇ (velocity) at the joint states' times."""
        from scipy.signal import lfilter

        value, slope = self.setpoint(delay)
        u = value + offset
        h = self.h
        phi, gamma, ramp = _transitions(self.interface, omega, zeta, np.array(h))
        n = len(gamma)
        # x_{n+1} = Φ x_n + s_{n+1}, s_0 = x_0: x = (I − Φ z⁻¹)⁻¹ s, one lfilter per entry.
        s = np.empty((n, self.cells + 1))
        s[:, 0] = self.x0
        s[:, 1:] = np.outer(gamma, u[:-1]) + np.outer(ramp, slope[:-1])
        knots = self.tc + delay
        cell = np.searchsorted(self.grid, knots, side="left") - 1  # t_n < knot <= t_n+1
        inside = (cell >= 0) & (cell < self.cells) & (self._jumps != 0.0)
        cell, knots, jumps = cell[inside], knots[inside], self._jumps[inside]
        if len(cell):
            self._add_commands(s[:, 1:], cell, self.grid[cell + 1] - knots, jumps,
                               omega, zeta)
        if self.interface == "position":
            p11, p12, p21, p22 = phi[0, 0], phi[0, 1], phi[1, 0], phi[1, 1]
            den = [1.0, -(p11 + p22), p11 * p22 - p12 * p21]
            grid_state = np.stack([
                lfilter([1.0, -p22], den, s[0]) + lfilter([0.0, p12], den, s[1]),
                lfilter([0.0, p21], den, s[0]) + lfilter([1.0, -p11], den, s[1])])
        else:
            grid_state = lfilter([1.0], [1.0, -phi[0, 0]], s[0])[None, :]
        # From the grid point before each sample to the sample.
        i = self.idx
        phi_s, gamma_s, ramp_s = _transitions(self.interface, omega, zeta, self.part)
        state = (np.einsum("kij,jk->ik", phi_s, grid_state[:, i]) + gamma_s.T * u[i]
                 + ramp_s.T * slope[i])
        if len(cell):
            # Commands between a sample's grid point and the sample (in its cell, before it).
            first = np.searchsorted(self.ts, knots, side="right")
            last = np.searchsorted(i, cell, side="right")
            count = np.maximum(last - first, 0)
            if count.sum():
                which = np.repeat(np.arange(len(cell)), count)
                sample = np.repeat(first, count) + (np.arange(count.sum())
                                                    - np.repeat(np.cumsum(count) - count, count))
                self._add_commands(state, sample, self.ts[sample] - knots[which],
                                   jumps[which], omega, zeta)
        return state[0]

    def _add_commands(self, target: np.ndarray, index: np.ndarray, length: np.ndarray,
                      jumps: np.ndarray, omega: float, zeta: float) -> None:
        """Add to the columns ``index`` of ``target`` (state x column) the response, a time
        ``length`` after each command, to its step (held) or slope change (linear)
        ``jumps``."""
        _, gamma, ramp = _transitions(self.interface, omega, zeta, length)
        effect = (gamma if self.setpoint_model == "hold" else ramp) * jumps[:, None]
        for row in range(target.shape[0]):
            np.add.at(target[row], index, effect[:, row])


def simulate_drive(interface: str, bandwidth_hz: float, damping_ratio: float, time: np.ndarray,
                   initial_state: Sequence[float], command_time: np.ndarray,
                   command: np.ndarray, delay: float = 0.0, offset: float = 0.0,
                   setpoint_model: str = "linear", step: float | None = None) -> np.ndarray:
    """The model's θ [rad] (position) or θ̇ [rad/s] (velocity) at ``time`` (ascending, from
    the ``initial_state`` [θ, θ̇] (position) or [θ̇] (velocity) at ``time[0]``), driven by the
    commands at ``command_time``, rebuilt per ``setpoint_model``, delayed by ``delay`` [s]
    (plus ``offset`` [rad], position). ``step``: the reading grid [s] (default as
    the fit's). What the fit minimises against; exposed for checks."""
    time, tc, c = (np.asarray(v, dtype=float) for v in (time, command_time, command))
    h = step or _grid_step(time, tc)
    problem = _Problem(interface, setpoint_model, time, np.zeros_like(time),
                       np.asarray(initial_state, dtype=float), tc, c, h)
    return problem.response(2.0 * math.pi * bandwidth_hz, damping_ratio, delay, offset)


def _grid_step(ts: np.ndarray, tc: np.ndarray) -> float:
    """The joint states' median interval (regular states fall on the grid), or longer for a
    recording of more than MAX_GRID_POINTS of them."""
    return max(float(np.median(np.diff(ts))), (ts[-1] - ts[0]) / MAX_GRID_POINTS)


# --------------------------------------------------------------------------------------------
# The fit


def fit_drive(interface: str, state_time: np.ndarray, position: np.ndarray,
              velocity: np.ndarray, command_time: np.ndarray, command: np.ndarray,
              setpoint_model: str = "linear", joint: str = "joint") -> DriveFit:
    """Fit one joint's drive model (module docstring) to its recording.

    ``state_time`` [s] with ``position`` [rad] and ``velocity`` [rad/s] (NaN: no sample; a
    position drive needs the velocity at the first sample only and estimates it from the
    positions if it is missing); ``command_time`` [s] with ``command`` [rad | rad/s]. The
    fit uses the joint states from the first command to the last. Raises
    :class:`IdentificationError` (one line, naming ``joint``) for a recording it refuses.
    """
    from scipy.optimize import least_squares

    if interface not in INTERFACES:
        raise ValueError(f"interface {interface!r}: must be one of {', '.join(INTERFACES)}")
    if setpoint_model not in SETPOINT_MODELS:
        raise ValueError(f"setpoint model {setpoint_model!r}: must be one of "
                         f"{', '.join(SETPOINT_MODELS)}")
    where = f"joint '{joint}'"
    tc, c = _finite_pairs(command_time, command)
    last = np.append(np.diff(tc) > 0.0, True)  # of commands at one time, the last counts
    tc, c = tc[last], c[last]
    if len(tc) < 2:
        raise IdentificationError(f"{where}: {len(tc)} command(s) recorded, need at least 2")
    measured = position if interface == "position" else velocity
    ts, y = _finite_pairs(state_time, measured)
    keep = (ts >= tc[0]) & (ts <= tc[-1])
    ts, y = ts[keep], y[keep]
    signal = "position" if interface == "position" else "velocity"
    if len(ts) < MIN_SAMPLES:
        raise IdentificationError(
            f"{where}: {len(ts)} joint states with a {signal} between the first and the last "
            f"command, need at least {MIN_SAMPLES}")
    span = float(np.ptp(c[(tc >= ts[0] - MAX_DELAY) & (tc <= ts[-1])]))
    if span <= 1e-9 * (1.0 + float(np.max(np.abs(c)))):
        unit = "rad" if interface == "position" else "rad/s"
        raise IdentificationError(
            f"{where}: flat setpoint (constant {c[0]:.6g} {unit} over the "
            f"{ts[-1] - ts[0]:.3g} s recorded): no excitation, nothing to fit; record a step "
            f"or a chirp on the drive's setpoint")
    x0 = _initial_state(interface, state_time, position, velocity, ts[0])
    h = _grid_step(ts, tc)
    if (ts[-1] - ts[0]) / h > MAX_GRID_POINTS + 1:
        raise IdentificationError(f"{where}: {ts[-1] - ts[0]:.1f} s recorded is above the "
                                  f"bound of {MAX_GRID_POINTS} grid steps")
    problem = _Problem(interface, setpoint_model, ts, y, x0, tc, c, h)

    duration = float(ts[-1] - ts[0])
    f_low = 1.0 / (2.0 * math.pi * duration)  # a time constant as long as the recording
    f_high = 0.5 / float(np.median(np.diff(ts)))  # the joint states' Nyquist frequency
    tau_high = min(MAX_DELAY, 0.25 * duration)
    position_drive = interface == "position"

    def unpack(p: np.ndarray) -> tuple[float, float, float, float]:
        if position_drive:
            return 2.0 * math.pi * p[0], p[1], p[2], p[3]
        return 2.0 * math.pi * p[0], 1.0, p[1], 0.0

    # Residuals over the response's spread: the optimiser's gradient test is absolute, and
    # on a noise-free recording (rms 1e-8 rad) it stopped 1e-5 short of the optimum.
    scale = float(np.std(y)) or 1.0

    def residual(p: np.ndarray) -> np.ndarray:
        return (problem.response(*unpack(p)) - y) / scale

    # Coarse scan (ζ 0.7; the offset, linear in the response, solved in closed form).
    dt_command = float(np.median(np.diff(tc)))
    taus = sorted({min(t, tau_high) for t in (0.0, dt_command, 3.0 * dt_command)})
    scored = []
    for f in np.geomspace(f_low, f_high, _SCAN_POINTS + 2)[1:-1]:
        for tau in taus:
            w = 2.0 * math.pi * f
            base = problem.response(w, 0.7, tau, 0.0)
            offset = 0.0
            if position_drive:
                unit = problem.response(w, 0.7, tau, 1.0) - base
                norm = float(unit @ unit)
                offset = float(unit @ (y - base)) / norm if norm > 0.0 else 0.0
                base = base + offset * unit
            start = [f, 0.7, tau, offset] if position_drive else [f, tau]
            scored.append((float(np.sum((base - y) ** 2)), start))
    scored.sort(key=lambda item: item[0])

    if position_drive:
        lower = [f_low, DAMPING_BOUNDS[0], 0.0, -np.inf]
        upper = [f_high, DAMPING_BOUNDS[1], tau_high, np.inf]
    else:
        lower, upper = [f_low, 0.0], [f_high, tau_high]
    best = None
    for _, start in scored[:_STARTS]:
        result = least_squares(residual, np.array(start), bounds=(lower, upper),
                               x_scale="jac", ftol=1e-12, xtol=1e-12, gtol=1e-12,
                               max_nfev=300)
        if best is None or result.cost < best.cost:
            best = result
    assert best is not None
    p = best.x
    errors = best.fun * scale
    n, k = len(y), len(p)
    rms = float(np.sqrt(np.mean(errors ** 2)))
    spread = float(np.sum((y - np.mean(y)) ** 2))
    r_squared = 1.0 - float(np.sum(errors ** 2)) / spread if spread > 0.0 else -math.inf
    names = ["bandwidth_hz", "damping_ratio", "delay", "offset"] if position_drive else [
        "bandwidth_hz", "delay"]
    se = _standard_errors(best.jac * scale, errors, n, k)
    standard_errors = dict(zip(names, se, strict=True))
    fit = DriveFit(
        joint=joint, interface=interface, setpoint_model=setpoint_model,
        bandwidth_hz=float(p[0]), damping_ratio=float(p[1]) if position_drive else None,
        delay=float(p[2] if position_drive else p[1]),
        offset=float(p[3]) if position_drive else None, rms_residual=rms,
        r_squared=r_squared, normalised_residual=rms / float(np.std(y)) if spread else math.inf,
        samples=n, window=(float(ts[0]), float(ts[-1])), standard_errors=standard_errors)
    _refuse_if_poor(fit, where, (f_low, f_high))
    return fit


def _finite_pairs(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t, v = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
    keep = np.isfinite(t) & np.isfinite(v)
    t, v = t[keep], v[keep]
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


def _initial_state(interface: str, state_time: np.ndarray, position: np.ndarray,
                   velocity: np.ndarray, t0: float) -> np.ndarray:
    """[θ, θ̇] (position) or [θ̇] (velocity) recorded at ``t0``; a missing θ̇ of a position
    drive from a straight line through the first five positions."""
    state_time, position, velocity = (np.asarray(v, dtype=float)
                                      for v in (state_time, position, velocity))
    measured = position if interface == "position" else velocity
    at = int(np.flatnonzero((state_time == t0) & np.isfinite(measured))[0])
    dtheta = float(velocity[at])
    if interface == "velocity":
        return np.array([dtheta])
    if not math.isfinite(dtheta):
        ts, ps = _finite_pairs(state_time, position)
        ts, ps = ts[ts >= t0][:5], ps[ts >= t0][:5]
        dtheta = float(np.polyfit(ts - t0, ps, 1)[0]) if len(ts) >= 2 else 0.0
    return np.array([float(position[at]), dtheta])


def _standard_errors(jac: np.ndarray, errors: np.ndarray, n: int, k: int) -> list[float]:
    """√diag(s² (JᵀJ)⁻¹), s² = Σe²/(n − k); inf for a parameter the data do not fix (a zero
    or dependent column of J)."""
    jac = np.asarray(jac, dtype=float)
    norms = np.linalg.norm(jac, axis=0)
    if n <= k or not np.all(norms > 0.0):
        return [math.inf] * k
    scaled = jac / norms
    normal = scaled.T @ scaled
    if np.linalg.cond(normal) > 1e12:
        return [math.inf] * k
    s2 = float(errors @ errors) / (n - k)
    cov = s2 * np.linalg.inv(normal) / np.outer(norms, norms)
    return [float(math.sqrt(max(v, 0.0))) for v in np.diag(cov)]


def _refuse_if_poor(fit: DriveFit, where: str, f_bounds: tuple[float, float]) -> None:
    unit = "rad" if fit.interface == "position" else "rad/s"
    if not fit.r_squared >= MIN_R_SQUARED:
        raise IdentificationError(
            f"{where}: poor fit, R^2 {fit.r_squared:.3g} < {MIN_R_SQUARED} (rms residual "
            f"{fit.rms_residual:.3g} {unit}, {fit.normalised_residual:.2g} of the response's "
            f"spread): the recording is mostly noise or the drive is not this model "
            f"(saturation, friction, a wrong --interface or --setpoint)")
    f = fit.bandwidth_hz
    low, high = f_bounds
    if f >= high * (1.0 - 1e-3) or f <= low * (1.0 + 1e-3):
        side = "above" if f >= high * (1.0 - 1e-3) else "below"
        why = ("the joint states' Nyquist frequency: sample them faster" if side == "above"
               else "one over the recording's length: record longer")
        raise IdentificationError(f"{where}: bandwidth at the search bound {f:.4g} Hz: the "
                                  f"drive is {side} what the recording resolves ({why})")
    zeta = fit.damping_ratio
    if zeta is not None and not DAMPING_BOUNDS[0] * 1.001 < zeta < DAMPING_BOUNDS[1] * 0.999:
        raise IdentificationError(f"{where}: damping ratio at the search bound {zeta:.3g} "
                                  f"(searched {DAMPING_BOUNDS[0]:g} to {DAMPING_BOUNDS[1]:g})")
    se_f = fit.standard_errors["bandwidth_hz"]
    se_z = fit.standard_errors.get("damping_ratio", 0.0)
    if not (se_f <= MAX_BANDWIDTH_ERROR * f and se_z <= MAX_DAMPING_ERROR):
        detail = f"bandwidth {f:.4g} Hz +- {se_f / f:.0%}" + (
            f", damping ratio {zeta:.3g} +- {se_z:.2g}" if zeta is not None else "")
        raise IdentificationError(
            f"{where}: ill-conditioned fit ({detail}; at most {MAX_BANDWIDTH_ERROR:.0%} and "
            f"+-{MAX_DAMPING_ERROR:g}): the setpoint does not excite the drive near its "
            f"bandwidth; record a step or a chirp up to about twice the bandwidth")


# --------------------------------------------------------------------------------------------
# All joints, and the controller's parameters


def identify(log: DriveLog, interface: str, model_joints: Sequence[str],
             setpoint_model: str = "linear") -> Identification:
    """Fit every joint of ``log`` (:func:`fit_drive`); ``model_joints``: 'ankle' or 'waist'
    per ``log.names`` entry. Every refusal is collected into one IdentificationError."""
    if len(model_joints) != len(log.names) or not set(model_joints) <= set(MODEL_JOINTS):
        raise ValueError(f"model_joints {list(model_joints)}: one of ankle|waist per joint "
                         f"{list(log.names)}")
    fits, refused = [], []
    for j, name in enumerate(log.names):
        try:
            fits.append(fit_drive(interface, log.state_time, log.position[:, j],
                                  log.velocity[:, j], log.command_time, log.command[:, j],
                                  setpoint_model, name))
        except IdentificationError as error:
            refused.append(str(error))
    if refused:
        raise IdentificationError("; ".join(refused))
    servo = servo_parameters(fits, model_joints)
    return Identification(interface, setpoint_model, tuple(fits), tuple(model_joints), servo,
                          log.source, log.notes)


def servo_parameters(fits: Sequence[DriveFit], model_joints: Sequence[str]) -> ServoParameters:
    """``servo.bandwidth_hz`` [ankle, waist]: the harmonic mean of each model joint's drives;
    ``servo.damping_ratio``: the mean ζ of the position drives (module docstring)."""
    bandwidth, how, warnings = [], {}, []
    for group in MODEL_JOINTS:
        members = [fit for fit, g in zip(fits, model_joints, strict=True) if g == group]
        if not members:
            raise ValueError(f"no joint drives the {group}: model_joints {list(model_joints)}")
        values = [fit.bandwidth_hz for fit in members]
        mean = values[0] if len(values) == 1 else len(values) / sum(1.0 / v for v in values)
        bandwidth.append(mean)
        listed = ", ".join(f"{fit.joint} {fit.bandwidth_hz:.4g}" for fit in members)
        if len(members) == 1:
            how[group] = members[0].joint
        else:
            how[group] = f"harmonic mean of {listed} Hz"
            spread = (max(values) - min(values)) / mean
            if spread > GROUP_SPREAD:
                warnings.append(f"the {group} drives differ by {spread:.0%} ({listed} Hz): "
                                f"tune them alike, the controller takes one value")
    zetas = [fit.damping_ratio for fit in fits if fit.damping_ratio is not None]
    zeta = None
    if zetas:
        zeta = float(np.mean(zetas))
        listed = ", ".join(f"{fit.joint} {fit.damping_ratio:.3g}" for fit in fits
                           if fit.damping_ratio is not None)
        how["damping_ratio"] = listed if len(zetas) == 1 else f"mean of {listed}"
        if max(zetas) - min(zetas) > DAMPING_SPREAD:
            warnings.append(f"the drives' damping ratios spread {min(zetas):.3g} to "
                            f"{max(zetas):.3g}: the controller takes one value (their mean)")
    return ServoParameters((bandwidth[0], bandwidth[1]), zeta, how, tuple(warnings))


def servo_yaml(result: Identification, command: str = "") -> str:
    """The controller's ``servo.*`` as a ROS 2 parameter file (``/**:`` ``ros__parameters:``,
    as config/zmp_balance.yaml), each value with its derivation; the per-joint fits and the
    method in comments above."""
    position = result.interface == "position"
    lines = ["# joint drives identified by zmp_analysis identify (docs/command_interfaces.md, "
             "Identifying the drives)"]
    if command:
        lines.append(f"#   {command}")
    if result.source:
        lines.append(f"# recording: {result.source}")
    lines += [f"#   {note}" for note in result.notes]
    if position:
        lines.append("# model: theta/r = w^2/(s^2 + 2 zeta w s + w^2), w = 2 pi f, r(t) = "
                     "setpoint(t - delay) + offset")
    else:
        lines.append("# model: dtheta/w = w/(s + w), w = 2 pi f, w(t) = setpoint(t - delay)")
    between = "linear between" if result.setpoint_model == "linear" else "held from"
    lines.append(f"# setpoint {between} the recorded commands; least squares on the joint "
                 f"{'position' if position else 'velocity'}")
    table = [("joint", "drives", "f [Hz]", "zeta", "delay [ms]", "offset [mrad]",
              "rms residual", "R^2")]
    for fit, group in zip(result.fits, result.model_joints, strict=True):
        se = fit.standard_errors
        table.append((
            fit.joint, group, _pm(fit.bandwidth_hz, se["bandwidth_hz"], ".4g"),
            _pm(fit.damping_ratio, se.get("damping_ratio"), ".3f"),
            _pm(fit.delay * 1e3, se["delay"] * 1e3, ".3f"),
            _pm(None if fit.offset is None else fit.offset * 1e3,
                se.get("offset", math.nan) * 1e3, ".3f"),
            f"{fit.rms_residual * 1e3:.3g} {'mrad' if position else 'mrad/s'}",
            f"{fit.r_squared:.5f}"))
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    lines += ["# " + "  ".join(cell.ljust(width) for cell, width in zip(row, widths,
                                                                       strict=True)).rstrip()
              for row in table]
    lines.append("#   (+-: standard errors for white measurement noise; a residual that is not "
                 "white makes them optimistic)")
    for warning in result.servo.warnings:
        lines.append(f"#   WARNING: {warning}")
    servo = result.servo
    lines += ["/**:", "  ros__parameters:", "    servo:"]
    a, w = servo.bandwidth_hz
    lines.append(f"      bandwidth_hz: [{_number(a)}, {_number(w)}]   # [ankle, waist] Hz: "
                 f"{servo.how['ankle']}; {servo.how['waist']}")
    if servo.damping_ratio is not None:
        lines.append(f"      damping_ratio: {_number(servo.damping_ratio, 3)}   # one for all "
                     f"drives: {servo.how['damping_ratio']}")
    else:
        lines.append("      # damping_ratio: velocity drives have none (their lead is w + a/w)")
    return "\n".join(lines) + "\n"


def _number(value: float, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits, as YAML reads a float (1.0e-05, not
    1e-05, which YAML 1.1 reads as a string)."""
    mantissa, _, exponent = f"{value:.{digits}g}".partition("e")
    if "." not in mantissa and mantissa not in ("inf", "-inf", "nan"):
        mantissa += ".0"
    return mantissa + (f"e{exponent}" if exponent else "")


def _pm(value: float | None, error: float | None, spec: str) -> str:
    """``value +- error`` (``-`` for no value, the error left out if not finite)."""
    if value is None:
        return "-"
    if error is None or not math.isfinite(error):
        return format(value, spec)
    return f"{value:{spec}} +- {error:.2g}"
