"""The controller's input validation and safety logic (ROS-free).

:class:`Supervisor` sits between the controller node's subscriptions and its publisher:

* **Joint states by name.** :class:`JointStateReader` finds θ1, θ2 by ``joint_names`` in the
  message's ``name`` list, never by index, so any joint order and extra joints work. A message
  is ignored and counted when a name is missing (``missing_joint``), ``position`` or
  ``velocity`` does not have one entry per name (``length_mismatch``; an empty ``velocity`` is
  one), or a value of one of our joints is NaN/inf (``non_finite``; other joints' values are
  not read, so a bad finger sensor does not stop the balance controller) or beyond what a
  joint can report (``out_of_range``: |θ| > MAX_JOINT_ANGLE or |θ̇| > MAX_JOINT_RATE; one
  such sample would otherwise wind v = ∫θ2 dt up so far that the command sat at its limit for
  good).
* **Measured ZMP and reference.** Non-finite → ignored and counted. References are clamped to
  ``support_interval`` shrunk by ``reference_margin`` (counted). Before any reference arrives
  the controller holds the first measured ZMP (clamped) as reference: starting up moves nothing.
* **Foot wrenches** (``zmp_source: wrench``, :meth:`Supervisor.on_wrench`): each sensor's
  wrench is checked (non-finite, wrong frame_id, normal force below −``min_normal_force``:
  ignored and counted), and the normal-force-weighted ZMP of the feet in contact
  (``control.wrench.combined_zmp``) is the measured ZMP. No foot in contact: no ZMP, the
  measured one is dropped at once, so the watchdog sees a stale input.
* **Watchdog** (:class:`Mode`): ``waiting`` until a joint state and a measured ZMP have both
  arrived: :meth:`Supervisor.tick` returns None and nothing is published (a robot must not be
  driven by a controller that has never seen it; its own command timeout holds it). ``active``:
  u = −K x from ``ServoController.step`` over the real elapsed time. ``safe``: the newest joint
  state or ZMP is older than ``state_timeout`` (arrival time, monotonic clock): the command is
  ``control.rest_command`` and the integrators are frozen. The rest command damps an estimate
  of θ̇: the last measured rate dead-reckoned with the commands published since (θ̈ = u), so a
  lost joint-state stream does not keep pushing a stale velocity forever. ``resuming``: when
  both inputs are fresh again, the integrators are re-initialised so that the LQ law at the
  new state gives the last safe command (bumpless transfer, ``ServoController.match_command``:
  a robot resting in steady state keeps its integrals, a restarted plant starts afresh), and
  the command goes linearly from the last safe command to the LQ
  command over ``resume_blend_time`` (no jump: the first resumed command equals the last safe
  one, then each tick moves at most dt/resume_blend_time of the gap plus the LQ command's own
  change), then ``active``.
* **Last check.** Every command returned is finite and within ``acceleration_limits``; if the
  law ever produced anything else, the safe command is returned instead (``unsafe_commands``).

Counters and :class:`LoopStats` feed the node's diagnostics; :class:`Throttle` decides when a
warning may be logged again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

from zmp_balance.control.law import ServoController, rest_command
from zmp_balance.control.wrench import FootWrench, NoContactError, combined_zmp
from zmp_balance.params import ControllerConfig

__all__ = [
    "MAX_JOINT_ANGLE",
    "MAX_JOINT_RATE",
    "JointStateReader",
    "LoopStats",
    "Mode",
    "Rejection",
    "Supervisor",
    "SupervisorCounters",
    "Throttle",
]


MAX_JOINT_ANGLE = math.pi
"""Largest |joint angle| [rad] accepted: a link half a turn from upright is no standing robot."""

MAX_JOINT_RATE = 100.0
"""Largest |joint rate| [rad/s] accepted (about 950 rpm, beyond any humanoid's joints)."""


class Mode(StrEnum):
    """Watchdog state (the diagnostics show the value)."""

    WAITING = "waiting"
    ACTIVE = "active"
    SAFE = "safe"
    RESUMING = "resuming"


class Rejection(StrEnum):
    """Why an input was ignored."""

    NON_FINITE = "non_finite"
    MISSING_JOINT = "missing_joint"
    LENGTH_MISMATCH = "length_mismatch"
    OUT_OF_RANGE = "out_of_range"
    WRONG_FRAME = "wrong_frame"
    NEGATIVE_NORMAL_FORCE = "negative_normal_force"


JOINT_STATE_REJECTIONS = (Rejection.NON_FINITE, Rejection.MISSING_JOINT,
                          Rejection.LENGTH_MISMATCH, Rejection.OUT_OF_RANGE)
WRENCH_REJECTIONS = (Rejection.NON_FINITE, Rejection.WRONG_FRAME,
                     Rejection.NEGATIVE_NORMAL_FORCE)


class JointStateReader:
    """θ1, θ2, θ̇1, θ̇2 of ``joint_names`` from a JointState's name/position/velocity."""

    __slots__ = ("_i1", "_i2", "_key", "joint_names", "last_detail")

    def __init__(self, joint_names: Sequence[str]) -> None:
        if len(joint_names) != 2 or joint_names[0] == joint_names[1]:
            raise ValueError(f"joint_names must be two distinct names, got {list(joint_names)}")
        self.joint_names = (str(joint_names[0]), str(joint_names[1]))
        self._key: list[str] | None = None
        self._i1 = self._i2 = -1
        self.last_detail = ""

    def read(self, names: Sequence[str], positions: Sequence[float],
             velocities: Sequence[float]) -> tuple[float, float, float, float] | Rejection:
        """The four values, or the reason the message is unusable (``last_detail`` says more)."""
        n = len(names)
        if len(positions) != n or len(velocities) != n:
            self.last_detail = (f"{n} names but {len(positions)} positions and "
                                f"{len(velocities)} velocities")
            return Rejection.LENGTH_MISMATCH
        if names != self._key:
            # New name order: look the joints up once, then reuse while the order stays.
            try:
                i1 = names.index(self.joint_names[0])
                i2 = names.index(self.joint_names[1])
            except ValueError:
                missing = [j for j in self.joint_names if j not in names]
                self.last_detail = f"joint(s) {missing} not in {list(names)}"
                return Rejection.MISSING_JOINT
            self._key, self._i1, self._i2 = list(names), i1, i2
        i1, i2 = self._i1, self._i2
        t1, t2, w1, w2 = positions[i1], positions[i2], velocities[i1], velocities[i2]
        if not (math.isfinite(t1) and math.isfinite(t2) and math.isfinite(w1)
                and math.isfinite(w2)):
            self.last_detail = (f"{self.joint_names}: position [{t1}, {t2}], "
                                f"velocity [{w1}, {w2}]")
            return Rejection.NON_FINITE
        if not (abs(t1) <= MAX_JOINT_ANGLE and abs(t2) <= MAX_JOINT_ANGLE
                and abs(w1) <= MAX_JOINT_RATE and abs(w2) <= MAX_JOINT_RATE):
            self.last_detail = (f"{self.joint_names}: position [{t1}, {t2}] rad, velocity "
                                f"[{w1}, {w2}] rad/s beyond {MAX_JOINT_ANGLE:.4g} rad or "
                                f"{MAX_JOINT_RATE:g} rad/s")
            return Rejection.OUT_OF_RANGE
        return t1, t2, w1, w2


class Throttle:
    """Allows one event per ``period`` seconds per key (rate limit for log warnings)."""

    __slots__ = ("_last", "period")

    def __init__(self, period: float = 1.0) -> None:
        self.period = float(period)
        self._last: dict[str, float] = {}

    def due(self, key: str, now: float) -> bool:
        last = self._last.get(key)
        if last is not None and now - last < self.period:
            return False
        self._last[key] = now
        return True


@dataclass
class SupervisorCounters:
    """Totals since start (the diagnostics publish them)."""

    joint_states: int = 0
    zmp_measurements: int = 0
    references: int = 0
    joint_state_rejected: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys((r.value for r in JOINT_STATE_REJECTIONS), 0))
    zmp_rejected: int = 0
    wrenches: int = 0
    wrench_rejected: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys((r.value for r in WRENCH_REJECTIONS), 0))
    no_contact: int = 0
    reference_rejected: int = 0
    reference_clamped: int = 0
    commands: int = 0
    saturated: int = 0
    unsafe_commands: int = 0
    safe_mode_entries: int = 0
    resumes: int = 0

    @property
    def rejected(self) -> int:
        return (sum(self.joint_state_rejected.values()) + self.zmp_rejected
                + self.reference_rejected + sum(self.wrench_rejected.values()))


class LoopStats:
    """Loop rate and compute time over a window (reset by :meth:`take`)."""

    __slots__ = ("_compute_max", "_compute_sum", "_count", "_first", "_last")

    def __init__(self) -> None:
        self._count = 0
        self._compute_sum = 0.0
        self._compute_max = 0.0
        self._first = self._last = math.nan

    def record(self, now: float, compute_time: float) -> None:
        if self._count == 0:
            self._first = now
        self._last = now
        self._count += 1
        self._compute_sum += compute_time
        if compute_time > self._compute_max:
            self._compute_max = compute_time

    def take(self) -> tuple[float, float, float, int]:
        """(rate [Hz], mean compute [s], max compute [s], ticks) of the window; resets it."""
        count = self._count
        span = self._last - self._first
        rate = (count - 1) / span if count > 1 and span > 0.0 else math.nan
        mean = self._compute_sum / count if count else math.nan
        result = (rate, mean, self._compute_max if count else math.nan, count)
        self.__init__()
        return result


class Supervisor:
    """Validation, reference handling, watchdog and bumpless resume around a ServoController."""

    def __init__(self, config: ControllerConfig, controller: ServoController) -> None:
        self.controller = controller
        self.reader = JointStateReader(config.joint_names)
        self.counters = SupervisorCounters()
        self.mode = Mode.WAITING
        self.configure(config)
        self.reference: float | None = None
        self.reference_requested: float | None = None
        self.theta1 = self.theta2 = self.dtheta1 = self.dtheta2 = 0.0
        self.zmp = math.nan
        self.zmp_y = math.nan  # lateral ZMP; only the wrench input measures it so far
        self.in_contact = True  # False while the wrenches say that no foot is on the floor
        self.feet_in_contact = 0
        self.state_time = -math.inf
        self.zmp_time = -math.inf
        self.last_tick = math.nan
        self.last_command: tuple[float, float] = (0.0, 0.0)
        self.saturated = False
        self._v1 = self._v2 = 0.0  # dead-reckoned θ̇ for the rest command
        self._resume_start = 0.0
        self._resume_from = (0.0, 0.0)

    def configure(self, config: ControllerConfig) -> None:
        """Apply (new) limits, timeouts, margins and blend time; the gain is the controller's."""
        if config.joint_names != self.reader.joint_names:
            raise ValueError("joint_names cannot change at run time")
        self.config = config
        self.limits = config.acceleration_limits
        self.timeout = config.state_timeout
        self.damping = config.safe_mode_damping
        self.blend_time = config.resume_blend_time
        sensors = config.wrench.sensors
        if len(sensors) != len(getattr(self, "_wrench_sensors", sensors)):
            raise ValueError("the number of wrench sensors cannot change at run time")
        self._wrench_sensors = sensors
        self.min_normal_force = config.wrench.min_normal_force
        if not hasattr(self, "_feet"):
            # Per sensor: (force, torque, arrival time) of the newest accepted wrench.
            self._feet: list[tuple[tuple[float, float, float], tuple[float, float, float],
                                   float] | None] = [None] * len(sensors)
        low, high = config.support_interval
        self.reference_bounds = (low + config.reference_margin, high - config.reference_margin)
        self.controller.set_limits(config.acceleration_limits)
        requested = getattr(self, "reference_requested", None)
        if requested is not None:
            self.reference = self._clamp(requested)

    # -- inputs --------------------------------------------------------------------------

    def on_joint_state(self, names: Sequence[str], positions: Sequence[float],
                       velocities: Sequence[float], now: float) -> Rejection | None:
        values = self.reader.read(names, positions, velocities)
        if isinstance(values, Rejection):
            self.counters.joint_state_rejected[values.value] += 1
            return values
        self.theta1, self.theta2, self.dtheta1, self.dtheta2 = values
        self._v1, self._v2 = values[2], values[3]
        self.state_time = now
        self.counters.joint_states += 1
        return None

    def on_zmp(self, x: float, now: float) -> Rejection | None:
        if not math.isfinite(x):
            self.counters.zmp_rejected += 1
            return Rejection.NON_FINITE
        self.zmp = x
        self.zmp_time = now
        self.counters.zmp_measurements += 1
        return None

    def on_wrench(self, index: int, frame_id: str, force: Sequence[float],
                  torque: Sequence[float], now: float) -> Rejection | None:
        """A foot sensor's wrench (``zmp_source: wrench``): validate, then update the ZMP.

        Rejected (and counted, the previous reading of that foot stays until it is older than
        ``state_timeout``): a non-finite entry, a frame_id other than the sensor's, a normal
        force below −``min_normal_force`` (no contact pulls on the floor and a foot hanging in
        the air reads minus its own weight, which the threshold covers: a faulty reading).
        Accepted: the combined ZMP (control/wrench.py) of every foot with f_z above
        ``min_normal_force`` becomes the measured ZMP (x; y kept as ``zmp_y``), provided every
        sensor has a reading no older than ``state_timeout`` (a silent foot's load is unknown,
        and so is the ZMP: it goes stale as a missing zmp/measured would). When no foot is in
        contact there is no ZMP: the measured ZMP is invalidated at once and the next tick
        enters safe mode (a stale input), until a foot touches the floor again.
        """
        fx, fy, fz = force
        tx, ty, tz = torque
        if not (math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fz)
                and math.isfinite(tx) and math.isfinite(ty) and math.isfinite(tz)):
            reason = Rejection.NON_FINITE
        elif frame_id != self._wrench_sensors[index].frame_id:
            reason = Rejection.WRONG_FRAME
        elif fz < -self.min_normal_force:
            reason = Rejection.NEGATIVE_NORMAL_FORCE
        else:
            reason = None
        if reason is not None:
            self.counters.wrench_rejected[reason.value] += 1
            return reason
        self.counters.wrenches += 1
        feet = self._feet
        feet[index] = ((fx, fy, fz), (tx, ty, tz), now)
        wrenches = []
        for sensor, reading in zip(self._wrench_sensors, feet, strict=True):
            if reading is None or now - reading[2] > self.timeout:
                return None  # a foot without a fresh reading: its load, and the ZMP, unknown
            wrenches.append(FootWrench(reading[0], reading[1], sensor.position, sensor.height))
        self.feet_in_contact = sum(w.force[2] > self.min_normal_force for w in wrenches)
        try:
            x, y = combined_zmp(wrenches, self.min_normal_force)
        except NoContactError:
            self.counters.no_contact += 1
            if self.in_contact:
                self.in_contact = False
                self.zmp_time = -math.inf  # no ZMP: stale from now on
            return None
        self.in_contact = True
        self.zmp_y = y
        return self.on_zmp(x, now)

    def on_reference(self, x: float) -> Rejection | None:
        """Set p_ref (clamped). Returns NON_FINITE if ignored."""
        if not math.isfinite(x):
            self.counters.reference_rejected += 1
            return Rejection.NON_FINITE
        self.counters.references += 1
        self.reference_requested = x
        self.reference = self._clamp(x)
        return None

    def _clamp(self, x: float) -> float:
        low, high = self.reference_bounds
        if x < low or x > high:
            self.counters.reference_clamped += 1
            return low if x < low else high
        return x

    def stale(self, now: float) -> bool:
        return now - self.state_time > self.timeout or now - self.zmp_time > self.timeout

    # -- the loop ------------------------------------------------------------------------

    def tick(self, now: float, stale: bool | None = None) -> tuple[float, float] | None:
        """The command for this period, or None while waiting for the first inputs.

        ``stale``: whether the inputs are stale, decided by the caller (one watchdog for
        several planes, ``control.planes.PlanesSupervisor``); None: this supervisor's own."""
        mode = self.mode
        if mode is Mode.WAITING:
            if self.state_time == -math.inf or self.zmp_time == -math.inf:
                return None
            if self.reference is None:
                self.reference = self._clamp(self.zmp)
            self.mode = mode = Mode.ACTIVE
            self.last_tick = now
        previous = self.last_tick
        dt = now - previous
        if dt < 0.0:
            dt = 0.0
        self.last_tick = now
        # Dead-reckon θ̇ with the command in force since the later of the last tick and the
        # last joint state (which resets the estimate to the measurement).
        since = now - (previous if previous > self.state_time else self.state_time)
        if since > 0.0:
            u_prev1, u_prev2 = self.last_command
            self._v1 += u_prev1 * since
            self._v2 += u_prev2 * since
        if stale is None:
            stale = now - self.state_time > self.timeout or now - self.zmp_time > self.timeout
        if stale:
            if mode is not Mode.SAFE:
                self.mode = Mode.SAFE
                self.counters.safe_mode_entries += 1
            u1, u2 = rest_command(self._v1, self._v2, self.damping, self.limits)
            self.saturated = False
        else:
            if mode is Mode.SAFE:
                # Integrators frozen in safe mode may belong to another state (a restarted
                # plant): re-initialise them so the LQ law starts from the last safe command.
                self.controller.match_command(self.theta1, self.theta2, self.dtheta1,
                                              self.dtheta2, *self.last_command)
            out = self.controller.step(self.theta1, self.theta2, self.dtheta1, self.dtheta2,
                                       self.zmp, self.reference, dt)
            u1, u2 = out.u1, out.u2
            self.saturated = out.saturated
            if out.saturated:
                self.counters.saturated += 1
            if mode is Mode.SAFE:
                self.mode = mode = Mode.RESUMING
                self.counters.resumes += 1
                self._resume_start = now
                self._resume_from = self.last_command
            if mode is Mode.RESUMING:
                alpha = (now - self._resume_start) / self.blend_time if self.blend_time > 0 \
                    else 1.0
                if alpha >= 1.0:
                    self.mode = Mode.ACTIVE
                else:
                    h1, h2 = self._resume_from
                    u1 = h1 + alpha * (u1 - h1)
                    u2 = h2 + alpha * (u2 - h2)
        lim1, lim2 = self.limits
        if not (-lim1 <= u1 <= lim1 and -lim2 <= u2 <= lim2):  # False for NaN as well
            self.counters.unsafe_commands += 1
            u1, u2 = rest_command(self._v1, self._v2, self.damping, self.limits)
        self.last_command = (u1, u2)
        self.counters.commands += 1
        return u1, u2
