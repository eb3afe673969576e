"""The control law in the form the controller node calls it, once per period.

:class:`ServoController` keeps the integrators z = ∫(p_ref − p) dt and v = ∫θ2 dt (eq. 10)
over the real elapsed time, returns u = −K x clipped to per-joint limits, and stops
integrating while a limit is active (anti-windup by conditional integration). It works on
plain floats: a 2×6 product in Python is faster than numpy's call overhead on 6-vectors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["ControlOutput", "ServoController", "rest_command"]


@dataclass(frozen=True, slots=True)
class ControlOutput:
    """u1, u2: commanded [θ̈1, θ̈2] in rad/s² (finite, within limits); saturated: a limit
    clipped the command; integrating: the integrators moved this step."""

    u1: float
    u2: float
    saturated: bool
    integrating: bool


def _check_gain(gain: np.ndarray | Sequence[Sequence[float]]) -> tuple[tuple[float, ...], ...]:
    k = np.asarray(gain, dtype=float)
    if k.shape != (2, 6):
        raise ValueError(f"gain K must be 2x6 (rows u1, u2; columns theta1, theta2, dtheta1, "
                         f"dtheta2, z, v), got shape {k.shape}")
    if not np.all(np.isfinite(k)):
        raise ValueError("gain K must be finite")
    return tuple(tuple(float(x) for x in row) for row in k)


def _check_limits(limits: Sequence[float]) -> tuple[float, float]:
    if len(limits) != 2:
        raise ValueError(f"acceleration limits must be [u1_max, u2_max], got {list(limits)}")
    a, b = (float(x) for x in limits)
    if not (math.isfinite(a) and math.isfinite(b) and a > 0.0 and b > 0.0):
        raise ValueError(f"acceleration limits must be finite and > 0, got {[a, b]}")
    return a, b


class ServoController:
    """u = −K [θ1, θ2, θ̇1, θ̇2, z, v] with integrators on real elapsed time.

    ``step`` integrates the error over the elapsed ``dt`` with the current measurement, then
    computes the command from the updated state. Swap gains atomically with ``set_gain``.
    """

    __slots__ = ("_k", "_limits", "anti_windup", "v", "z")

    def __init__(self, gain: np.ndarray, limits: Sequence[float] = (math.inf, math.inf),
                 anti_windup: bool = True) -> None:
        self._k = _check_gain(gain)
        self.anti_windup = bool(anti_windup)  # False only to show what windup does (tests)
        self._limits = (float(limits[0]), float(limits[1])) if all(
            math.isinf(x) for x in limits) else _check_limits(limits)
        self.z = 0.0
        self.v = 0.0

    @property
    def gain(self) -> np.ndarray:
        return np.array(self._k)

    @property
    def limits(self) -> tuple[float, float]:
        return self._limits

    def set_gain(self, gain: np.ndarray) -> None:
        """Replace K (checked first, so a bad gain leaves the running one in place)."""
        self._k = _check_gain(gain)

    def set_limits(self, limits: Sequence[float]) -> None:
        self._limits = _check_limits(limits)

    def reset(self, z: float = 0.0, v: float = 0.0) -> None:
        self.z, self.v = float(z), float(v)

    def match_command(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float,
                      u1: float, u2: float) -> bool:
        """Bumpless transfer: set z, v so that −K x equals (u1, u2) at this state.

        Solves the 2×2 block of K on [z, v]. A robot at rest in steady state gets back the
        integrators it had; after a plant restart (state back at rest) they start afresh
        instead of driving the new state with the old run's integrals. Returns False, and
        leaves the integrators alone, if the block is singular or a value is not finite.
        """
        k1, k2 = self._k
        a, b, c, d = k1[4], k1[5], k2[4], k2[5]
        det = a * d - b * c
        if not math.isfinite(det) or abs(det) <= 1e-12 * max(1.0, a * a + b * b + c * c + d * d):
            return False
        r1 = -u1 - (k1[0] * theta1 + k1[1] * theta2 + k1[2] * dtheta1 + k1[3] * dtheta2)
        r2 = -u2 - (k2[0] * theta1 + k2[1] * theta2 + k2[2] * dtheta1 + k2[3] * dtheta2)
        z = (d * r1 - b * r2) / det
        v = (a * r2 - c * r1) / det
        if not (math.isfinite(z) and math.isfinite(v)):
            return False
        self.z, self.v = z, v
        return True

    def law(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float, z: float,
            v: float) -> tuple[float, float]:
        """Unclipped u = −K x."""
        k1, k2 = self._k
        u1 = -(k1[0] * theta1 + k1[1] * theta2 + k1[2] * dtheta1 + k1[3] * dtheta2
               + k1[4] * z + k1[5] * v)
        u2 = -(k2[0] * theta1 + k2[1] * theta2 + k2[2] * dtheta1 + k2[3] * dtheta2
               + k2[4] * z + k2[5] * v)
        return u1, u2

    def step(self, theta1: float, theta2: float, dtheta1: float, dtheta2: float, p: float,
             p_ref: float, dt: float, freeze: bool = False) -> ControlOutput:
        """Integrate over ``dt`` [s], then return the clipped command.

        Raises ValueError on a non-finite input or a negative dt, so no NaN reaches a robot.
        ``freeze`` holds the integrators (safe mode, stale data).
        """
        if not (math.isfinite(theta1) and math.isfinite(theta2) and math.isfinite(dtheta1)
                and math.isfinite(dtheta2) and math.isfinite(p) and math.isfinite(p_ref)
                and math.isfinite(dt) and dt >= 0.0):
            raise ValueError("controller input must be finite with dt >= 0")
        lim1, lim2 = self._limits
        z, v = self.z, self.v
        if freeze or dt == 0.0:
            u1, u2 = self.law(theta1, theta2, dtheta1, dtheta2, z, v)
            integrating = False
        else:
            z_new = z + dt * (p_ref - p)
            v_new = v + dt * theta2
            u1, u2 = self.law(theta1, theta2, dtheta1, dtheta2, z_new, v_new)
            integrating = True
            # "not <=" is also true for NaN: a law that overflowed never moves the integrators.
            if self.anti_windup and not (abs(u1) <= lim1 and abs(u2) <= lim2):
                # Anti-windup: keep the old integrators if integrating pushes a saturated
                # input further past its limit.
                h1, h2 = self.law(theta1, theta2, dtheta1, dtheta2, z, v)
                if not (abs(u1) <= max(lim1, abs(h1)) and abs(u2) <= max(lim2, abs(h2))):
                    u1, u2 = h1, h2
                    integrating = False
            if integrating and not (math.isfinite(z_new) and math.isfinite(v_new)):
                u1, u2 = self.law(theta1, theta2, dtheta1, dtheta2, z, v)
                integrating = False
            if integrating:
                self.z, self.v = z_new, v_new
        saturated = not (abs(u1) <= lim1 and abs(u2) <= lim2)  # NaN counts as saturated
        u1 = lim1 if u1 > lim1 else (-lim1 if u1 < -lim1 else u1)
        u2 = lim2 if u2 > lim2 else (-lim2 if u2 < -lim2 else u2)
        return ControlOutput(u1, u2, saturated, integrating)


def rest_command(dtheta1: float, dtheta2: float, damping: float, limits: Sequence[float]
                 ) -> tuple[float, float]:
    """Safe-mode command u = −damping θ̇, clipped: brings the joints to rest, no position hold."""
    lim1, lim2 = limits
    u1 = -damping * dtheta1 if math.isfinite(dtheta1) else 0.0
    u2 = -damping * dtheta2 if math.isfinite(dtheta2) else 0.0
    return max(-lim1, min(lim1, u1)), max(-lim2, min(lim2, u2))
