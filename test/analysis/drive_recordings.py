"""Synthetic drive recordings for test_identify.py, made without the code under test.

Every time is an integer number of ticks of TICK (0.1 ms), so the delayed setpoint's knots lie
on the generator's own uniform grid and ``scipy.signal.lsim`` is exact for it: a first-order
hold (``interp=True``) for the linear setpoint, a zero-order hold for the held one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

TICK = 1e-4  # s


@dataclass
class Recording:
    state_time: np.ndarray   # s
    position: np.ndarray     # rad
    velocity: np.ndarray     # rad/s
    command_time: np.ndarray
    command: np.ndarray      # rad | rad/s


def drive_model(interface: str, f: float, zeta: float) -> signal.StateSpace:
    """The drive's closed loop with state [θ, θ̇] and both as outputs: position
    θ/r = ω²/(s² + 2ζωs + ω²), velocity θ̇/w = ω/(s + ω) (θ its integral)."""
    w = 2.0 * math.pi * f
    if interface == "position":
        a = [[0.0, 1.0], [-w * w, -2.0 * zeta * w]]
        b = [[0.0], [w * w]]
    else:
        a = [[0.0, 1.0], [0.0, -w]]
        b = [[0.0], [w]]
    return signal.StateSpace(a, b, np.eye(2), np.zeros((2, 1)))


def setpoint_on_ticks(command_ticks: np.ndarray, command: np.ndarray, delay_ticks: int,
                      ticks: int, model: str) -> np.ndarray:
    """The drive's setpoint at every tick: command k from tick command_ticks[k] + delay on,
    linear to the next command (``linear``) or held (``hold``); command 0 before."""
    knots = command_ticks + delay_ticks
    grid = np.arange(ticks)
    if model == "linear":
        return np.interp(grid, knots, command)
    k = np.clip(np.searchsorted(knots, grid, side="right") - 1, 0, None)
    return command[k]


def record(interface: str, f: float, zeta: float, command: np.ndarray, *,
           command_every: int = 20, state_every: int = 20, delay_ticks: int = 30,
           offset: float = 0.0, model: str = "linear", position_std: float = 0.0,
           velocity_std: float = 0.0, seed: int = 0, jitter: int = 0) -> Recording:
    """``command`` sent every ``command_every`` ticks from t = 0, the joint states (with
    seeded Gaussian noise) every ``state_every`` ticks, the drive at rest on command 0 (plus
    ``offset``) at t = 0. ``offset`` [rad] adds to the position setpoint (a standing error).
    ``jitter``: each command and each state (but the first) up to that many ticks late
    (seeded, uniform), as over a network."""
    m = len(command)
    late = np.random.default_rng(seed + 1000)
    command_ticks = np.arange(m) * command_every
    if jitter:
        command_ticks[1:] += late.integers(0, jitter + 1, m - 1)
    ticks = int(command_ticks[-1]) + 1
    u = setpoint_on_ticks(command_ticks, np.asarray(command, dtype=float), delay_ticks, ticks,
                          model) + offset
    t = np.arange(ticks) * TICK
    x0 = [command[0] + offset, 0.0] if interface == "position" else [0.0, command[0]]
    _, y, _ = signal.lsim(drive_model(interface, f, zeta), u, t, X0=x0,
                          interp=model == "linear")
    rng = np.random.default_rng(seed)
    pick = np.arange(0, ticks, state_every)
    if jitter:
        pick[1:] = np.minimum(pick[1:] + late.integers(0, jitter + 1, len(pick) - 1), ticks - 1)
        pick = np.unique(pick)
    return Recording(t[pick], y[pick, 0] + rng.normal(0.0, position_std, len(pick)),
                     y[pick, 1] + rng.normal(0.0, velocity_std, len(pick)),
                     command_ticks * TICK, np.asarray(command, dtype=float))


def step(seconds: float, at: float, size: float, every: int = 20) -> np.ndarray:
    t = np.arange(round(seconds / (every * TICK))) * every * TICK
    return np.where(t >= at, size, 0.0)


def chirp(seconds: float, f0: float, f1: float, size: float, every: int = 20) -> np.ndarray:
    """A logarithmic sweep f0 → f1 [Hz] of amplitude ``size``, starting at 0 (a sine)."""
    t = np.arange(round(seconds / (every * TICK))) * every * TICK
    return size * signal.chirp(t, f0, seconds, f1, method="logarithmic", phi=-90.0)
