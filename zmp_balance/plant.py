"""The plant simulator's stepping logic (ROS-free): the two-mass kinematics θ̈ = u of eq. (7).

:class:`PlantSimulator` integrates θ̈ = a in fixed physics steps h = 1/physics_rate_hz, exactly
for a held over a step (θ += h θ̇ + h²/2 a, θ̇ += h a). The acceleration a in force is

* the latest command, clipped to ``acceleration_limits`` (as a drive's limits would), or
* after ``command_timeout`` without a command: a = −timeout_damping θ̇ (clipped), which brings
  the joints to rest like the controller's safe mode (no position hold);
* zero for a joint at a ``joint_position_limits`` end while a pushes it further (the joint
  stops at the limit, its velocity into the limit is zeroed).

The ZMP is ``model.nonlinear_zmp`` (``zmp_model: nonlinear``) or ``model.linear_zmp`` with the
acceleration in force. ``at_support_edge`` is true while the true ZMP is on or past an end of
``support_interval``: a real foot would start to tip there; the model keeps integrating.
Sensor noise (seeded Gaussian) is added to the published sample only, never to the state.

Time: :meth:`PlantSimulator.advance_to` takes the wall time [s, monotonic] and runs as many
physics steps as fit since the last call; when the caller was late by more than
``MAX_CATCH_UP`` it skips the excess (counted in ``dropped_steps``) instead of freezing.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from .model import linear_zmp, nonlinear_zmp
from .params import PlantConfig

__all__ = ["MAX_CATCH_UP", "PlantSample", "PlantSimulator"]

MAX_CATCH_UP = 0.1
"""Longest wall-time lag [s] made up in one :meth:`PlantSimulator.advance_to` call."""


@dataclass(frozen=True, slots=True)
class PlantSample:
    """One published sample: joint angles [rad], rates [rad/s] and the ZMP [m] as the sensors
    see them (noise added); ``zmp_true`` without noise; ``at_support_edge`` from the true ZMP;
    ``commanded``: false while the command timeout holds."""

    theta1: float
    theta2: float
    dtheta1: float
    dtheta2: float
    zmp: float
    zmp_true: float
    at_support_edge: bool
    commanded: bool


class PlantSimulator:
    """θ̈ = u at ``physics_rate_hz`` with limits, command timeout, pushes and sensor noise."""

    def __init__(self, config: PlantConfig, start_time: float = 0.0) -> None:
        self.config = config
        self.h = 1.0 / config.physics_rate_hz
        self.time = float(start_time)
        self.theta1, self.theta2, self.dtheta1, self.dtheta2 = config.initial_state
        self.a1 = self.a2 = 0.0
        self._u1 = self._u2 = 0.0
        self._last_command = -math.inf
        self._rng = random.Random(config.noise_seed)
        self._nonlinear = config.zmp_model == "nonlinear"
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
        c1 = lim1 if u1 > lim1 else (-lim1 if u1 < -lim1 else u1)
        c2 = lim2 if u2 > lim2 else (-lim2 if u2 < -lim2 else u2)
        if c1 != u1 or c2 != u2:
            self.commands_clipped += 1
        self._u1, self._u2 = c1, c2
        self._last_command = now
        self.commands += 1
        return True

    def push(self, delta_dtheta1: float, delta_dtheta2: float) -> bool:
        """Velocity impulse [rad/s] (an external push); False (ignored) if not finite."""
        if not (math.isfinite(delta_dtheta1) and math.isfinite(delta_dtheta2)):
            return False
        self.dtheta1 += delta_dtheta1
        self.dtheta2 += delta_dtheta2
        self._stop_at_limits()
        self.pushes += 1
        return True

    def timed_out(self, at: float | None = None) -> bool:
        """True when no command arrived within ``command_timeout`` before ``at`` (default: the
        plant's time); true before the first command."""
        at = self.time if at is None else at
        return at - self._last_command > self.config.command_timeout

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
        """One physics step of length h with the acceleration in force held."""
        h = self.h
        cfg = self.config
        lim1, lim2 = cfg.acceleration_limits
        if self.timed_out(self.time):
            d = cfg.timeout_damping
            a1, a2 = -d * self.dtheta1, -d * self.dtheta2
            a1 = lim1 if a1 > lim1 else (-lim1 if a1 < -lim1 else a1)
            a2 = lim2 if a2 > lim2 else (-lim2 if a2 < -lim2 else a2)
        else:
            a1, a2 = self._u1, self._u2
        lo1, hi1, lo2, hi2 = cfg.joint_position_limits
        if (self.theta1 >= hi1 and a1 > 0.0) or (self.theta1 <= lo1 and a1 < 0.0):
            a1 = 0.0
        if (self.theta2 >= hi2 and a2 > 0.0) or (self.theta2 <= lo2 and a2 < 0.0):
            a2 = 0.0
        self.theta1 += h * self.dtheta1 + 0.5 * h * h * a1
        self.theta2 += h * self.dtheta2 + 0.5 * h * h * a2
        self.dtheta1 += h * a1
        self.dtheta2 += h * a2
        self.a1, self.a2 = a1, a2
        self._stop_at_limits()
        self.time += h
        self.steps += 1

    def _stop_at_limits(self) -> None:
        lo1, hi1, lo2, hi2 = self.config.joint_position_limits
        if self.theta1 >= hi1:
            self.theta1 = hi1
            self.dtheta1 = min(self.dtheta1, 0.0)
        elif self.theta1 <= lo1:
            self.theta1 = lo1
            self.dtheta1 = max(self.dtheta1, 0.0)
        if self.theta2 >= hi2:
            self.theta2 = hi2
            self.dtheta2 = min(self.dtheta2, 0.0)
        elif self.theta2 <= lo2:
            self.theta2 = lo2
            self.dtheta2 = max(self.dtheta2, 0.0)

    # -- outputs -------------------------------------------------------------------------

    def zmp(self) -> float:
        """True ZMP [m] of the current state with the acceleration in force."""
        robot = self.config.robot
        if self._nonlinear:
            return nonlinear_zmp(robot, self.theta1, self.theta2, self.dtheta1, self.dtheta2,
                                 self.a1, self.a2)
        return linear_zmp(robot, self.theta1, self.theta2, self.a1, self.a2)

    def at_support_edge(self, zmp: float | None = None) -> bool:
        low, high = self.config.support_interval
        p = self.zmp() if zmp is None else zmp
        return not low < p < high

    def sample(self) -> PlantSample:
        """What the sensors report now (seeded noise on angles, rates and ZMP)."""
        cfg = self.config
        p = self.zmp()
        gauss = self._rng.gauss
        sp, sv, sz = cfg.joint_position_std, cfg.joint_velocity_std, cfg.zmp_std
        return PlantSample(
            theta1=self.theta1 + (gauss(0.0, sp) if sp else 0.0),
            theta2=self.theta2 + (gauss(0.0, sp) if sp else 0.0),
            dtheta1=self.dtheta1 + (gauss(0.0, sv) if sv else 0.0),
            dtheta2=self.dtheta2 + (gauss(0.0, sv) if sv else 0.0),
            zmp=p + (gauss(0.0, sz) if sz else 0.0),
            zmp_true=p,
            at_support_edge=self.at_support_edge(p),
            commanded=not self.timed_out(),
        )
