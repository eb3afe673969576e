"""One interface for every plant engine (ROS-free): commands in, sensor samples out.

:class:`PlantEngine` holds what every engine shares: the command (clipped to
``acceleration_limits``, a non-finite one rejected), the command timeout (after
``command_timeout`` without a command the engine brings the joints to rest with
θ̈ = −timeout_damping θ̇), wall-time stepping in fixed physics steps h = 1/physics_rate_hz
(:meth:`PlantEngine.advance_to`, catching up at most :data:`MAX_CATCH_UP`), and the counters.
An engine implements :meth:`PlantEngine.step` (one physics step with the acceleration
:meth:`PlantEngine.acceleration` gives), :meth:`PlantEngine.push` and
:meth:`PlantEngine.sample`.

Joint conventions (REP 103, sagittal plane, x forward, z up, rotations about +y): θ1 is the
lower link's angle from the vertical at the ankle (positive leans forward), θ2 the upper link's
angle relative to the lower one at the waist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from zmp_balance.plants.options import PlantConfig

__all__ = ["MAX_CATCH_UP", "FootState", "PlantDivergedError", "PlantEngine", "PlantSample"]

MAX_CATCH_UP = 0.1
"""Longest wall-time lag [s] made up in one :meth:`PlantEngine.advance_to` call."""


@dataclass(frozen=True, slots=True)
class FootState:
    """What the foot does: ``tilt`` [rad] of the sole from the floor plane, ``slip`` [m] of the
    sole's origin along the floor since the start, ``in_contact`` (the sole presses on the
    floor), ``fallen`` (the robot is down: the engine stops simulating, see the engine)."""

    tilt: float = 0.0
    slip: float = 0.0
    in_contact: bool = True
    fallen: bool = False


@dataclass(frozen=True, slots=True)
class PlantSample:
    """One published sample: joint angles [rad], rates [rad/s] and the ZMP [m] as the sensors
    see them (noise added); ``zmp_true`` without noise; ``at_support_edge`` from the true ZMP;
    ``commanded``: false while the command timeout holds; ``force`` [N] and ``torque`` [N·m]:
    the foot force/torque sensor's reading in its frame (see the engine); ``foot``: what the
    foot does."""

    theta1: float
    theta2: float
    dtheta1: float
    dtheta2: float
    zmp: float
    zmp_true: float
    at_support_edge: bool
    commanded: bool
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    foot: FootState = FootState()


def _clip(value: float, limit: float) -> float:
    return limit if value > limit else (-limit if value < -limit else value)


class PlantEngine:
    """Shared command, timeout and stepping logic; subclasses provide the physics."""

    def __init__(self, config: PlantConfig, start_time: float = 0.0) -> None:
        self.config = config
        self.h = 1.0 / config.physics_rate_hz
        self.time = float(start_time)
        self._u1 = self._u2 = 0.0
        self._last_command = -math.inf
        self.steps = 0
        self.dropped_steps = 0
        self.commands = 0
        self.commands_clipped = 0
        self.commands_rejected = 0
        self.pushes = 0

    # -- inputs --------------------------------------------------------------------------

    def command(self, u1: float, u2: float, now: float) -> bool:
        """Hold [θ̈1, θ̈2] from ``now`` on, clipped to the limits. A non-finite command is
        rejected (returns False, counted) and the previous one stays in force."""
        if not (math.isfinite(u1) and math.isfinite(u2)):
            self.commands_rejected += 1
            return False
        lim1, lim2 = self.config.acceleration_limits
        c1, c2 = _clip(u1, lim1), _clip(u2, lim2)
        if c1 != u1 or c2 != u2:
            self.commands_clipped += 1
        self._u1, self._u2 = c1, c2
        self._last_command = now
        self.commands += 1
        return True

    def push(self, delta_dtheta1: float, delta_dtheta2: float) -> bool:
        """Velocity impulse [rad/s] on the joints (an external push); False if not finite."""
        raise NotImplementedError

    def timed_out(self, at: float | None = None) -> bool:
        """True when no command arrived within ``command_timeout`` before ``at`` (default: the
        plant's time); true before the first command."""
        at = self.time if at is None else at
        return at - self._last_command > self.config.command_timeout

    def acceleration(self, dtheta1: float, dtheta2: float) -> tuple[float, float]:
        """The joint accelerations in force now: the command, or the timeout's damping."""
        if self.timed_out(self.time):
            cfg = self.config
            lim1, lim2 = cfg.acceleration_limits
            d = cfg.timeout_damping
            return _clip(-d * dtheta1, lim1), _clip(-d * dtheta2, lim2)
        return self._u1, self._u2

    # -- time ----------------------------------------------------------------------------

    def advance_to(self, now: float) -> int:
        """Run the physics steps that fit before ``now`` [s]; returns how many ran."""
        lag = now - self.time
        if lag > MAX_CATCH_UP:
            skipped = int((lag - MAX_CATCH_UP) / self.h)
            self.time += skipped * self.h
            self.dropped_steps += skipped
        count = 0
        while self.time + self.h <= now + 1e-12:
            self.step()
            count += 1
        return count

    def step(self) -> None:
        """One physics step of length h (advances ``time`` and ``steps``)."""
        raise NotImplementedError

    # -- outputs -------------------------------------------------------------------------

    def at_support_edge(self, zmp: float) -> bool:
        low, high = self.config.support_interval
        return not low < zmp < high

    def sample(self) -> PlantSample:
        """What the sensors report now."""
        raise NotImplementedError


class PlantDivergedError(RuntimeError):
    """The physics blew up (non-finite state, or the engine's own instability warning): the
    simulation cannot go on. The node reports it in one line and exits; nothing non-finite is
    ever published."""
