"""ZMP reference profiles p_ref(t) for the ``setpoint`` node and the simulations (ROS-free).

Five profiles, t in seconds since the publisher (or simulation) started, values in m along x of
``frame_id``:

* ``constant``: p_ref = value.
* ``step``:     p_ref = offset before ``step_time``, offset + amplitude from then on.
* ``ramp``:     p_ref = offset + amplitude · max(0, t − step_time) (amplitude in m/s; for
  simulations: the setpoint node does not offer it, a ramp would run off the foot).
* ``square``:   p_ref = offset + amplitude for the first half of each period, offset − amplitude
  for the second half (the sign of sin(2π t / period), +1 at the switching instants).
* ``sine``:     p_ref = offset + amplitude sin(2π t / period).

The profile does not clamp: the controller clamps every reference to the support interval less
``reference_margin`` and counts it. :meth:`ReferenceProfile.outside` tells the node whether the
profile will be clamped, so it can say so once at start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from zmp_balance.errors import ParameterError

__all__ = ["PROFILES", "ReferenceProfile", "SetpointConfig"]

PROFILES = ("constant", "step", "ramp", "square", "sine")


@dataclass(frozen=True)
class SetpointConfig:
    """The setpoint publisher's options: the profile (``profile``, ``value``, ``amplitude``,
    ``offset`` [m], ``period``, ``step_time`` [s]), ``rate_hz``, the ``frame_id`` of its
    points and the ``support_interval`` [m] it warns about."""

    profile: str
    value: float
    amplitude: float
    offset: float
    period: float
    step_time: float
    rate_hz: float
    frame_id: str
    support_interval: tuple[float, float]


@dataclass(frozen=True)
class ReferenceProfile:
    """p_ref(t) [m]; see the module docstring for each ``kind``."""

    kind: str = "constant"
    amplitude: float = 0.1
    offset: float = 0.0
    step_time: float = 0.0
    period: float = 4.0
    value: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in PROFILES:
            raise ParameterError("profile", self.kind, f"must be one of {', '.join(PROFILES)}")
        for name in ("value", "amplitude", "offset", "period", "step_time"):
            number = getattr(self, name)
            if isinstance(number, bool) or not isinstance(number, int | float) \
                    or not math.isfinite(number):
                raise ParameterError(name, number, "must be a finite number")
            object.__setattr__(self, name, float(number))
        if self.period <= 0.0:
            raise ParameterError("period", self.period, "must be > 0 (a period in s)")
        if self.step_time < 0.0:
            raise ParameterError("step_time", self.step_time, "must be >= 0 (a time in s)")

    @classmethod
    def from_config(cls, config: SetpointConfig) -> ReferenceProfile:
        return cls(kind=config.profile, value=config.value, amplitude=config.amplitude,
                   offset=config.offset, period=config.period, step_time=config.step_time)

    def __call__(self, t: float) -> float:
        kind = self.kind
        if kind == "constant":
            return self.value
        if kind == "step":
            return self.offset + (self.amplitude if t >= self.step_time else 0.0)
        if kind == "ramp":
            return self.offset + self.amplitude * max(0.0, t - self.step_time)
        phase = (t / self.period) % 1.0
        if kind == "square":
            return self.offset + (self.amplitude if phase < 0.5 else -self.amplitude)
        return self.offset + self.amplitude * math.sin(2.0 * math.pi * phase)

    def bounds(self) -> tuple[float, float]:
        """Smallest and largest value the profile takes over all t >= 0."""
        if self.kind == "constant":
            return self.value, self.value
        if self.kind == "step":
            end = self.offset + self.amplitude
            return min(self.offset, end), max(self.offset, end)
        if self.kind == "ramp":
            if self.amplitude == 0.0:
                return self.offset, self.offset
            return (-math.inf, self.offset) if self.amplitude < 0 else (self.offset, math.inf)
        spread = abs(self.amplitude)
        return self.offset - spread, self.offset + spread

    def outside(self, interval: tuple[float, float]) -> bool:
        """Whether some value of the profile leaves ``interval`` = (low, high)."""
        low, high = self.bounds()
        return low < interval[0] or high > interval[1]
