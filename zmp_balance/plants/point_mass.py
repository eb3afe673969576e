"""The point-mass engine (ROS-free): the two-mass kinematics θ̈ = u of eq. (7).

:class:`PlantSimulator` integrates θ̈ = a in fixed physics steps h = 1/physics_rate_hz, exactly
for a held over a step (θ += h θ̇ + h²/2 a, θ̇ += h a). The acceleration a in force is the
latest command or the command timeout's damping (:class:`~zmp_balance.plants.base.PlantEngine`),
and zero for a joint at a ``joint_position_limits`` end while a pushes it further (the joint
stops at the limit, its velocity into the limit is zeroed).

The ZMP is ``model.nonlinear_zmp`` (``zmp_model: nonlinear``) or ``model.linear_zmp`` with the
acceleration in force. ``at_support_edge`` is true while the true ZMP is on or past an end of
``support_interval``: a real foot would start to tip there; the model keeps integrating (the
foot is bolted to the floor). Sensor noise (seeded Gaussian) is added to the published sample
only, never to the state.
"""

from __future__ import annotations

import math
import random

from zmp_balance.control.model import linear_zmp, nonlinear_zmp
from zmp_balance.params import PlantConfig
from zmp_balance.plants.base import MAX_CATCH_UP, PlantEngine, PlantSample

__all__ = ["MAX_CATCH_UP", "PlantSample", "PlantSimulator"]


class PlantSimulator(PlantEngine):
    """θ̈ = u at ``physics_rate_hz`` with limits, command timeout, pushes and sensor noise."""

    def __init__(self, config: PlantConfig, start_time: float = 0.0) -> None:
        super().__init__(config, start_time)
        self.theta1, self.theta2, self.dtheta1, self.dtheta2 = config.initial_state
        self.a1 = self.a2 = 0.0
        self._rng = random.Random(config.noise_seed)
        self._nonlinear = config.zmp_model == "nonlinear"

    def push(self, delta_dtheta1: float, delta_dtheta2: float) -> bool:
        """Velocity impulse [rad/s] (an external push); False (ignored) if not finite."""
        if not (math.isfinite(delta_dtheta1) and math.isfinite(delta_dtheta2)):
            return False
        self.dtheta1 += delta_dtheta1
        self.dtheta2 += delta_dtheta2
        self._stop_at_limits()
        self.pushes += 1
        return True

    # -- time ----------------------------------------------------------------------------

    def step(self) -> None:
        """One physics step of length h with the acceleration in force held."""
        h = self.h
        cfg = self.config
        a1, a2 = self.acceleration(self.dtheta1, self.dtheta2)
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
        return super().at_support_edge(self.zmp() if zmp is None else zmp)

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
