"""The controller's input validation and safety logic (ROS-free), for one plane or several.

:class:`Supervisor` sits between the controller node's subscriptions and its publisher. It
holds a :class:`PlaneSupervisor` per balanced plane (docs/planes.md: the sagittal plane, ZMP
x on the pitch joints, and with ``planes: [sagittal, lateral]`` the lateral plane, ZMP y on
the roll joints) and one watchdog for the robot: one code path whatever the number of planes.

* **Joint states by name.** Each plane's :class:`JointStateReader` finds its joints by name in
  the message's ``name`` list, never by index, so any joint order and extra joints work; a
  model joint may be a group of robot joints with signs and offsets (control/joints.py). A
  message is ignored and counted when a name is missing (``missing_joint``), ``position`` or
  ``velocity`` does not have one entry per name (``length_mismatch``; an empty ``velocity``
  is one), or a value of one of our joints is NaN/inf (``non_finite``; other joints' values
  are not read, so a bad finger sensor does not stop the balance controller) or beyond what a
  joint can report (``out_of_range``: |q| > MAX_JOINT_ANGLE or |q̇| > MAX_JOINT_RATE; one such
  sample would otherwise wind v = ∫θ2 dt up so far that the command sat at its limit for
  good). The joints of a group that disagree by more than ``group_tolerance`` put the robot
  in safe mode while they do (a leg that no longer follows; counted, diagnostics).
* **Measured ZMP and reference.** A ZMP point or reference (x, y) [m] on the floor reaches
  each plane as its coordinate p = sign · (x, y)[axis] (``model.PLANE_AXES``: x; −y for the
  lateral plane). Non-finite → ignored and counted. References are clamped to each plane's
  support interval shrunk by ``reference_margin`` (counted). Before any reference arrives the
  controller holds the first measured ZMP (clamped) as reference: starting up moves nothing.
* **Foot wrenches** (``zmp_source: wrench``, :meth:`Supervisor.on_wrench`): each sensor's
  wrench is checked (non-finite, wrong frame_id, normal force below −``min_normal_force``:
  ignored and counted), and the normal-force-weighted ZMP (x, y) of the feet in contact
  (``control.wrench.combined_zmp``) is the measured ZMP. No foot in contact: no ZMP, the
  measured one is dropped at once, so the watchdog sees a stale input.
* **Watchdog** (:class:`Mode`), one for the robot: ``waiting`` until every plane has had a
  joint state and a measured ZMP: :meth:`Supervisor.tick` returns None and nothing is
  published (a robot must not be driven by a controller that has never seen it; its own
  command timeout holds it). ``active``: u = −K x from each plane's law over the real elapsed
  time. ``safe``: some plane's newest joint state or ZMP is older than ``state_timeout``
  (arrival time, monotonic clock), or its joint groups disagree: every plane's command is
  ``control.rest_command`` and the integrators are frozen. The rest command damps an estimate
  of θ̇: the last measured rate dead-reckoned with the commands published since (θ̈ = u), so a
  lost joint-state stream does not keep pushing a stale velocity forever. ``resuming``: when
  the inputs are fresh again, the integrators are re-initialised so that the LQ law at the new
  state gives the last safe command (bumpless transfer, ``ServoController.match_command``: a
  robot resting in steady state keeps its integrals, a restarted plant starts afresh), and the
  command goes linearly from the last safe command to the LQ command over
  ``resume_blend_time`` (no jump: the first resumed command equals the last safe one, then
  each tick moves at most dt/resume_blend_time of the gap plus the LQ command's own change),
  then ``active``. The planes change mode together.
* **Last check.** Every command returned is finite and within ``acceleration_limits``; if the
  law ever produced anything else, the safe command is returned instead (``unsafe_commands``).

The laws are each plane's ``controller`` (a ``ServoController``, or anything with its calling
form); :class:`Supervisor` steps them through a ``law`` object (:class:`PlaneLaws`) so that a
law over all planes at once (the support MPC with a support polygon) fits the same loop.

Counters and :class:`LoopStats` feed the node's diagnostics; :class:`Throttle` decides when a
warning may be logged again.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from zmp_balance.control.joints import PlaneJoints
from zmp_balance.control.law import ControlOutput, rest_command
from zmp_balance.control.options import (
    ControllerConfig,
    PlaneConfig,
    SupervisorOptions,
    WrenchInput,
)
from zmp_balance.control.support import SupportPolygon
from zmp_balance.control.wrench import FootWrench, NoContactError, combined_zmp

__all__ = [
    "MAX_JOINT_ANGLE",
    "MAX_JOINT_RATE",
    "JointStateReader",
    "LoopStats",
    "Mode",
    "PlaneLaws",
    "PlaneSupervisor",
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
    """θ1, θ2, θ̇1, θ̇2 of a plane's joints (control/joints.py) from a JointState's
    name/position/velocity lists."""

    __slots__ = ("_indices", "_key", "_pair", "joint_names", "joints", "last_detail")

    def __init__(self, joints: PlaneJoints) -> None:
        self.joints = joints
        self.joint_names = joints.names
        self._key: list[str] | None = None
        self._indices: tuple[tuple[tuple[int, float, float], ...], ...] = ()
        self._pair: tuple[int, float, float, int, float, float] | None = None
        self.last_detail = ""

    def read(self, names: Sequence[str], positions: Sequence[float],
             velocities: Sequence[float]) -> tuple[float, float, float, float, float] | Rejection:
        """(θ1, θ2, θ̇1, θ̇2, disagreement), or the reason the message is unusable
        (``last_detail`` says more)."""
        n = len(names)
        if len(positions) != n or len(velocities) != n:
            self.last_detail = (f"{n} names but {len(positions)} positions and "
                                f"{len(velocities)} velocities")
            return Rejection.LENGTH_MISMATCH
        if names != self._key:
            # New name order: look the joints up once, then reuse while the order stays.
            try:
                indices = tuple(tuple((names.index(name), sign, offset)
                                      for name, sign, offset in zip(group.names, group.signs,
                                                                    group.offsets, strict=True))
                                for group in self.joints.groups)
            except ValueError:
                missing = [j for j in self.joint_names if j not in names]
                self.last_detail = f"joint(s) {missing} not in {list(names)}"
                return Rejection.MISSING_JOINT
            self._key, self._indices = list(names), indices
            self._pair = (*indices[0][0], *indices[1][0]) if len(indices[0]) == 1 \
                and len(indices[1]) == 1 else None
        if self._pair is not None:
            return self._read_pair(positions, velocities)
        finite = in_range = True
        for group in self._indices:
            for index, _, _ in group:
                q, w = positions[index], velocities[index]
                if not (math.isfinite(q) and math.isfinite(w)):
                    finite = False
                elif not (abs(q) <= MAX_JOINT_ANGLE and abs(w) <= MAX_JOINT_RATE):
                    in_range = False
        if not (finite and in_range):
            ours = [i for group in self._indices for i, _, _ in group]
            q = [positions[i] for i in ours]
            w = [velocities[i] for i in ours]
            if not finite:
                self.last_detail = f"{self.joint_names}: position {q}, velocity {w}"
                return Rejection.NON_FINITE
            self.last_detail = (f"{self.joint_names}: position {q} rad, velocity {w} rad/s "
                                f"beyond {MAX_JOINT_ANGLE:.4g} rad or {MAX_JOINT_RATE:g} rad/s")
            return Rejection.OUT_OF_RANGE
        angles = []
        rates = []
        worst = 0.0
        for group in self._indices:
            total = rate = 0.0
            values = []
            for index, sign, offset in group:
                q, w = positions[index], velocities[index]
                value = sign * (q - offset)
                values.append(value)
                total += value
                rate += sign * w
            size = len(group)
            theta = total / size
            angles.append(theta)
            rates.append(rate / size)
            if size > 1:
                for value in values:
                    gap = abs(value - theta)
                    if gap > worst:
                        worst = gap
        return angles[0], angles[1], rates[0], rates[1], worst

    def _read_pair(self, positions: Sequence[float], velocities: Sequence[float]
                   ) -> tuple[float, float, float, float, float] | Rejection:
        """:meth:`read` for one joint per model joint (the hot path of most robots)."""
        i1, s1, o1, i2, s2, o2 = self._pair  # type: ignore[misc]
        q1, q2, w1, w2 = positions[i1], positions[i2], velocities[i1], velocities[i2]
        if not (math.isfinite(q1) and math.isfinite(q2) and math.isfinite(w1)
                and math.isfinite(w2)):
            self.last_detail = (f"{self.joint_names}: position [{q1}, {q2}], "
                                f"velocity [{w1}, {w2}]")
            return Rejection.NON_FINITE
        if not (abs(q1) <= MAX_JOINT_ANGLE and abs(q2) <= MAX_JOINT_ANGLE
                and abs(w1) <= MAX_JOINT_RATE and abs(w2) <= MAX_JOINT_RATE):
            self.last_detail = (f"{self.joint_names}: position [{q1}, {q2}] rad, velocity "
                                f"[{w1}, {w2}] rad/s beyond {MAX_JOINT_ANGLE:.4g} rad or "
                                f"{MAX_JOINT_RATE:g} rad/s")
            return Rejection.OUT_OF_RANGE
        return s1 * (q1 - o1), s2 * (q2 - o2), s1 * w1, s2 * w2, 0.0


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
    """Totals since start of one plane (the diagnostics publish them)."""

    joint_states: int = 0
    zmp_measurements: int = 0
    references: int = 0
    joint_state_rejected: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys((r.value for r in JOINT_STATE_REJECTIONS), 0))
    zmp_rejected: int = 0
    reference_rejected: int = 0
    reference_clamped: int = 0
    group_disagreements: int = 0
    commands: int = 0
    saturated: int = 0
    unsafe_commands: int = 0
    safe_mode_entries: int = 0
    resumes: int = 0

    @property
    def rejected(self) -> int:
        return (sum(self.joint_state_rejected.values()) + self.zmp_rejected
                + self.reference_rejected)


@dataclass
class WrenchCounters:
    """Totals since start of the foot wrenches (``zmp_source: wrench``)."""

    wrenches: int = 0
    wrench_rejected: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys((r.value for r in WRENCH_REJECTIONS), 0))
    no_contact: int = 0

    @property
    def rejected(self) -> int:
        return sum(self.wrench_rejected.values())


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


class PlaneLaws:
    """The laws of the planes, stepped one plane at a time: ``controllers[i]`` has
    ``ServoController``'s calling form (``step``, ``match_command``, ``z``, ``v``, ``reset``,
    ``set_limits``). A law over all planes at once offers the same :meth:`step` and
    ``controllers``."""

    __slots__ = ("controllers",)

    def __init__(self, controllers: Sequence[Any]) -> None:
        self.controllers = list(controllers)

    def step(self, planes: Sequence[PlaneSupervisor]) -> list[ControlOutput]:
        """Each plane's law on its (θ1, θ2, θ̇1, θ̇2, p, p_ref) over its elapsed dt."""
        out = []
        for controller, s in zip(self.controllers, planes, strict=True):
            out.append(controller.step(s.theta1, s.theta2, s.dtheta1, s.dtheta2, s.zmp,
                                       s.reference, s.dt))
        return out


class PlaneSupervisor:
    """One plane's inputs, reference, mode and bumpless transfers, around its law."""

    def __init__(self, plane: PlaneConfig, options: SupervisorOptions, controller: Any) -> None:
        self.controller = controller
        self.reader = JointStateReader(plane.joints)
        self.counters = SupervisorCounters()
        self.mode = Mode.WAITING
        self.reference: float | None = None
        self.reference_requested: float | None = None
        self.configure(plane, options)
        self.theta1 = self.theta2 = self.dtheta1 = self.dtheta2 = 0.0
        self.zmp = math.nan
        self.disagreement = 0.0
        self.disagreeing = False
        self.state_time = -math.inf
        self.zmp_time = -math.inf
        self.last_tick = math.nan
        self.last_command: tuple[float, float] = (0.0, 0.0)
        self.saturated = False
        self._v1 = self._v2 = 0.0  # dead-reckoned θ̇ for the rest command
        self._resume_start = 0.0
        self._resume_from = (0.0, 0.0)
        self.dt = 0.0
        """The elapsed time [s] of the period being ticked (from the last tick)."""

    @property
    def name(self) -> str:
        return self.plane.name

    def configure(self, plane: PlaneConfig, options: SupervisorOptions) -> None:
        """Apply (new) limits, timeouts, margins and blend time; the gain is the controller's."""
        if plane.joints != self.reader.joints:
            raise ValueError("the joints of a plane cannot change at run time")
        self.plane = plane
        self.sign = plane.sign
        self.axis = plane.axis
        self.limits = plane.acceleration_limits
        self.timeout = options.state_timeout
        self.damping = options.safe_mode_damping
        self.blend_time = options.resume_blend_time
        self.tolerance = options.group_tolerance
        low, high = plane.support_interval
        self.reference_bounds = (low + options.reference_margin, high - options.reference_margin)
        self.controller.set_limits(plane.acceleration_limits)
        if self.reference_requested is not None:
            self.reference = self._clamp(self.reference_requested)

    def restart(self) -> None:
        """Back to ``waiting`` (the controller engaged again, BalanceController.activate): the
        inputs so far are forgotten, so nothing is commanded until a joint state and a
        measured ZMP arrive after this call; a reference nobody sent is taken again from the
        first measured ZMP; the last command, the blend and the saturation flag are reset.
        Counters, the requested reference and the integrators stay (the first command
        re-initialises those)."""
        self.mode = Mode.WAITING
        self.state_time = self.zmp_time = -math.inf
        self.last_tick = math.nan
        self.last_command = (0.0, 0.0)
        self.saturated = False
        if self.reference_requested is None:
            self.reference = None

    # -- inputs --------------------------------------------------------------------------

    def on_joint_state(self, names: Sequence[str], positions: Sequence[float],
                       velocities: Sequence[float], now: float) -> Rejection | None:
        values = self.reader.read(names, positions, velocities)
        if isinstance(values, Rejection):
            self.counters.joint_state_rejected[values.value] += 1
            return values
        self.theta1, self.theta2, self.dtheta1, self.dtheta2, disagreement = values
        self._v1, self._v2 = values[2], values[3]
        self.disagreement = disagreement
        disagreeing = disagreement > self.tolerance
        if disagreeing and not self.disagreeing:
            self.counters.group_disagreements += 1
        self.disagreeing = disagreeing
        self.state_time = now
        self.counters.joint_states += 1
        return None

    def on_zmp(self, p: float, now: float) -> Rejection | None:
        """The plane's measured ZMP coordinate p [m]."""
        if not math.isfinite(p):
            self.counters.zmp_rejected += 1
            return Rejection.NON_FINITE
        self.zmp = p
        self.zmp_time = now
        self.counters.zmp_measurements += 1
        return None

    def on_reference(self, p: float) -> Rejection | None:
        """Set p_ref (clamped). Returns NON_FINITE if ignored."""
        if not math.isfinite(p):
            self.counters.reference_rejected += 1
            return Rejection.NON_FINITE
        self.counters.references += 1
        self.reference_requested = p
        self.reference = self._clamp(p)
        return None

    def _clamp(self, x: float) -> float:
        low, high = self.reference_bounds
        if x < low or x > high:
            self.counters.reference_clamped += 1
            return low if x < low else high
        return x

    def has_inputs(self) -> bool:
        return self.state_time != -math.inf and self.zmp_time != -math.inf

    def stale(self, now: float) -> bool:
        return (now - self.state_time > self.timeout or now - self.zmp_time > self.timeout
                or self.disagreeing)

    # -- the loop, in three steps (Supervisor.tick) -----------------------------------------

    def prepare(self, now: float, stale: bool) -> bool:
        """Start the period: modes, dead reckoning, the rest command when ``stale``. True when
        the law is to run on :attr:`theta1` … :attr:`zmp` over the elapsed :attr:`dt`."""
        mode = self.mode
        if mode is Mode.WAITING:
            if self.reference is None:
                self.reference = self._clamp(self.zmp)
            self.mode = mode = Mode.ACTIVE
            self.last_tick = now
        previous = self.last_tick
        dt = now - previous
        if dt < 0.0:
            dt = 0.0
        self.dt = dt
        self.last_tick = now
        # Dead-reckon θ̇ with the command in force since the later of the last tick and the
        # last joint state (which resets the estimate to the measurement).
        since = now - (previous if previous > self.state_time else self.state_time)
        if since > 0.0:
            u_prev1, u_prev2 = self.last_command
            self._v1 += u_prev1 * since
            self._v2 += u_prev2 * since
        if stale:
            if mode is not Mode.SAFE:
                self.mode = Mode.SAFE
                self.counters.safe_mode_entries += 1
            return False
        if mode is Mode.SAFE:
            # Integrators frozen in safe mode may belong to another state (a restarted
            # plant): re-initialise them so the LQ law starts from the last safe command.
            self.controller.match_command(self.theta1, self.theta2, self.dtheta1,
                                          self.dtheta2, *self.last_command)
        return True

    def complete(self, now: float, out: ControlOutput | None) -> tuple[float, float]:
        """End the period with the law's output (None: stale, the rest command)."""
        if out is None:
            u1, u2 = rest_command(self._v1, self._v2, self.damping, self.limits)
            self.saturated = False
        else:
            u1, u2 = out.u1, out.u2
            self.saturated = out.saturated
            if out.saturated:
                self.counters.saturated += 1
            mode = self.mode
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


class Supervisor:
    """A :class:`PlaneSupervisor` per plane, one watchdog and one safe mode for the robot, the
    foot wrenches' ZMP (see the module docstring)."""

    def __init__(self, config: ControllerConfig, law: PlaneLaws | Sequence[Any]) -> None:
        self.law = law if isinstance(law, PlaneLaws) or hasattr(law, "controllers") \
            else PlaneLaws(law)
        controllers = self.law.controllers
        if len(controllers) != len(config.planes):
            raise ValueError(f"{len(config.planes)} plane(s) but {len(controllers)} law(s)")
        self.planes = tuple(PlaneSupervisor(plane, config.supervisor, controller)
                            for plane, controller in zip(config.planes, controllers,
                                                         strict=True))
        self.sagittal = self.planes[0]
        self._rest: list[ControlOutput | None] = [None] * len(self.planes)
        self.wrench_counters = WrenchCounters()
        self.zmp_xy = (math.nan, math.nan)
        self.in_contact = True  # False while the wrenches say that no foot is on the floor
        self.feet_in_contact = 0
        self._wrench_sensors: tuple = ()
        self.configure(config)
        # Per sensor: (force, torque, arrival time) of the newest accepted wrench.
        self._feet: list[tuple[tuple[float, float, float], tuple[float, float, float],
                               float] | None] = [None] * len(self._wrench_sensors)

    @property
    def mode(self) -> Mode:
        """The robot's watchdog state (every plane's: they change together)."""
        return self.sagittal.mode

    @property
    def timeout(self) -> float:
        return self.sagittal.timeout

    def set_law(self, law: PlaneLaws) -> None:
        """A new law over the planes (its controllers become the planes')."""
        for supervisor, controller in zip(self.planes, law.controllers, strict=True):
            supervisor.controller = controller
        self.law = law

    def configure(self, config: ControllerConfig) -> None:
        for supervisor, plane in zip(self.planes, config.planes, strict=True):
            supervisor.configure(plane, config.supervisor)
        self._configure_wrench(config.wrench, config.supervisor.state_timeout)
        self.polygon = None if config.support_polygon is None else SupportPolygon(
            config.support_polygon, config.supervisor.reference_margin)

    def restart(self) -> None:
        """Every plane back to ``waiting`` for fresh inputs (:meth:`PlaneSupervisor.restart`),
        the foot wrenches' readings forgotten too."""
        for supervisor in self.planes:
            supervisor.restart()
        self._feet = [None] * len(self._wrench_sensors)
        self.zmp_xy = (math.nan, math.nan)
        self.in_contact = True
        self.feet_in_contact = 0

    def _configure_wrench(self, wrench: WrenchInput, timeout: float) -> None:
        sensors = wrench.sensors
        if self._wrench_sensors and len(sensors) != len(self._wrench_sensors):
            raise ValueError("the number of wrench sensors cannot change at run time")
        self._wrench_sensors = sensors
        self.min_normal_force = wrench.min_normal_force
        self._wrench_timeout = timeout

    # -- inputs ------------------------------------------------------------------------------

    def on_joint_state(self, names: Sequence[str], positions: Sequence[float],
                       velocities: Sequence[float], now: float
                       ) -> tuple[PlaneSupervisor, Rejection] | None:
        """Every plane reads its joints; the first plane that rejects the message and why."""
        rejected = None
        for supervisor in self.planes:
            rejection = supervisor.on_joint_state(names, positions, velocities, now)
            if rejection is not None and rejected is None:
                rejected = (supervisor, rejection)
        return rejected

    def on_zmp(self, x: float, y: float, now: float) -> tuple[PlaneSupervisor, Rejection] | None:
        """The measured ZMP (x, y) [m] on the floor; each plane takes its coordinate."""
        self.zmp_xy = (x, y)
        rejected = None
        for supervisor in self.planes:
            p = supervisor.sign * (y if supervisor.axis else x)
            rejection = supervisor.on_zmp(p, now)
            if rejection is not None and rejected is None:
                rejected = (supervisor, rejection)
        return rejected

    def on_reference(self, x: float, y: float) -> tuple[PlaneSupervisor, Rejection] | None:
        """The ZMP reference (x, y) [m], clamped to the support polygon less reference_margin
        (with one), then each plane's coordinate to its support interval."""
        rejected = None
        given = (x, y)
        if self.polygon is not None and math.isfinite(x) and math.isfinite(y):
            x, y = self.polygon.clamp(x, y)
        for supervisor in self.planes:
            axis = supervisor.plane.axis
            if (x, y)[axis] != given[axis]:
                supervisor.counters.reference_clamped += 1
            p = supervisor.sign * (x, y)[axis]
            rejection = supervisor.on_reference(p)
            if rejection is not None and rejected is None:
                rejected = (supervisor, rejection)
        return rejected

    def on_wrench(self, index: int, frame_id: str, force: Sequence[float],
                  torque: Sequence[float], now: float) -> Rejection | None:
        """A foot sensor's wrench (``zmp_source: wrench``): validate, then update the ZMP.

        Rejected (and counted, the previous reading of that foot stays until it is older than
        ``state_timeout``): a non-finite entry, a frame_id other than the sensor's, a normal
        force below −``min_normal_force`` (no contact pulls on the floor and a foot hanging in
        the air reads minus its own weight, which the threshold covers: a faulty reading).
        Accepted: the combined ZMP (control/wrench.py) of every foot with f_z above
        ``min_normal_force`` becomes the measured ZMP (x, y), provided every sensor has a
        reading no older than ``state_timeout`` (a silent foot's load is unknown, and so is
        the ZMP: it goes stale as a missing zmp/measured would). When no foot is in contact
        there is no ZMP: the measured ZMP is invalidated at once and the next tick enters safe
        mode (a stale input), until a foot touches the floor again.
        """
        fx, fy, fz = force
        tx, ty, tz = torque
        counters = self.wrench_counters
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
            counters.wrench_rejected[reason.value] += 1
            return reason
        counters.wrenches += 1
        feet = self._feet
        feet[index] = ((fx, fy, fz), (tx, ty, tz), now)
        wrenches = []
        timeout = self._wrench_timeout
        for sensor, reading in zip(self._wrench_sensors, feet, strict=True):
            if reading is None or now - reading[2] > timeout:
                return None  # a foot without a fresh reading: its load, and the ZMP, unknown
            wrenches.append(FootWrench(reading[0], reading[1], sensor.position, sensor.height))
        self.feet_in_contact = sum(w.force[2] > self.min_normal_force for w in wrenches)
        try:
            x, y = combined_zmp(wrenches, self.min_normal_force)
        except NoContactError:
            counters.no_contact += 1
            if self.in_contact:
                self.in_contact = False
                for supervisor in self.planes:
                    supervisor.zmp_time = -math.inf  # no ZMP: stale from now on
            return None
        self.in_contact = True
        self.on_zmp(x, y, now)
        return None

    # -- the loop ----------------------------------------------------------------------------

    def stale(self, now: float) -> bool:
        return any(supervisor.stale(now) for supervisor in self.planes)

    def tick(self, now: float) -> list[float] | None:
        """Every plane's command, [θ̈1, θ̈2] plane by plane; None while any plane still waits
        for its first inputs."""
        planes = self.planes
        for supervisor in planes:
            if supervisor.mode is Mode.WAITING and not supervisor.has_inputs():
                return None
        stale = False
        for supervisor in planes:
            if supervisor.stale(now):
                stale = True
                break
        for supervisor in planes:
            supervisor.prepare(now, stale)
        outs = self._rest if stale else self.law.step(planes)
        command: list[float] = []
        for supervisor, out in zip(planes, outs, strict=True):
            command += supervisor.complete(now, out)
        return command
