"""The balance controller without ROS: what the controller node runs, as one object.

:class:`BalanceController` is built from a :class:`~zmp_balance.control.options.ControllerConfig`
and holds the whole controller: each plane's LQ design (eq. 10-12, discrete at the control
rate or continuous) and law, the support MPC (``balance_mode: mpc``), the
:class:`~zmp_balance.control.supervisor.Supervisor` (inputs, references, watchdog, safe mode,
bumpless resume), the :class:`~zmp_balance.control.command_output.CommandOutput` (setpoints,
joint groups) and the loop statistics. The node converts messages into its calls
(:meth:`on_joint_state`, :meth:`on_zmp`, :meth:`on_wrench`, :meth:`on_reference`), calls
:meth:`tick` every period and publishes what it returns; the offline closed loops
(``zmp_balance.analysis.loop``) call the same methods in simulated time.

Every input method returns a warning to log (one line, already rate-limited to one per
:data:`WARN_PERIOD` per kind) or None. Parameters: :meth:`validate` checks a new set (rules,
design) without applying it; :meth:`apply` applies the last validated one: new limits and
timeouts at once, a new gain in one assignment, a new MPC built in a worker thread while the
running law keeps commanding, swapped in by the next tick with the integrators carried over.
:meth:`diagnostics` gives the diagnostics' level, message and key/values.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from zmp_balance.control.command_output import CommandOutput
from zmp_balance.control.design import LqDesign, LqDesignError, LqWeights, two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import SAGITTAL
from zmp_balance.control.mpc import MpcCounters, MpcPlane, SupportMpc, support_mpc
from zmp_balance.control.options import ControllerConfig, PlaneConfig
from zmp_balance.control.supervisor import (
    LoopStats,
    Mode,
    PlaneLaws,
    PlaneSupervisor,
    Supervisor,
    Throttle,
)
from zmp_balance.errors import ParameterError

__all__ = ["OK", "WARN", "ERROR", "BalanceController", "build_mpc", "design_for", "plane_prefix"]

OK, WARN, ERROR = 0, 1, 2
"""Diagnostic levels (diagnostic_msgs/DiagnosticStatus's)."""

WARN_PERIOD = 2.0
"""Seconds between two warnings of the same kind (bad messages)."""

REDESIGN = ("robot.", "weights.", "design", "allow_l2_zero", "lateral.robot.",
            "lateral.weights.")
"""A change of a parameter starting with one of these re-designs K."""

REBUILD_MPC = (*REDESIGN, "balance_mode", "mpc.", "support_interval", "lateral.mpc.",
               "lateral.support_interval")
"""In balance_mode mpc, a change of one of these rebuilds the MPC (off the control path);
acceleration_limits only rescale its command rows (cheap, at once)."""


def plane_prefix(plane: str) -> str:
    """The prefix of a plane's own parameters and diagnostics: '' or 'lateral.'."""
    return "" if plane == SAGITTAL else plane + "."


def design_for(config: ControllerConfig, plane: PlaneConfig | None = None) -> LqDesign:
    """The LQ servo of ``plane`` (default: the sagittal one): discrete at control_rate_hz, or
    continuous. An LQ design error is a ParameterError that names the plane's weights, or
    its robot when the paper's weights fail on it too."""
    plane = plane or config.sagittal
    rate = config.control_rate_hz if config.design == "discrete" else None
    try:
        return two_mass_servo_design(plane.robot, plane.weights, rate)
    except ParameterError:
        raise
    except LqDesignError as error:
        prefix = plane_prefix(plane.name)
        try:
            two_mass_servo_design(plane.robot, LqWeights(), rate)
        except LqDesignError:
            robot = {k: getattr(plane.robot, k) for k in ("m1", "m2", "l1", "l2", "g")}
            raise ParameterError(f"{prefix}robot", robot, f"no LQ design ({config.design}) "
                                 f"for this robot, whatever the weights: {error}") from None
        text = str(error)
        # The rule that failed names the weight to change (eq. 11-12).
        name, value = ("weights.R_tilde", plane.weights.R_tilde) if "R = " in text or \
            text.startswith("R_tilde") else ("weights.Q_tilde", plane.weights.Q_tilde) \
            if "Q - S" in text or text.startswith("Q_tilde") else ("weights", None)
        shown = np.diag(value).tolist() if value is not None else {
            "W": plane.weights.W, "Q_tilde": np.diag(plane.weights.Q_tilde).tolist(),
            "R_tilde": np.diag(plane.weights.R_tilde).tolist()}
        raise ParameterError(f"{prefix}{name}", shown,
                             f"no LQ design ({config.design}): {error}") from None


def build_mpc(config: ControllerConfig, designs: Sequence[LqDesign],
              clock: Callable[[], float] = time.perf_counter) -> SupportMpc:
    """The support MPC of ``config`` over every plane on ``designs`` (one per plane): each
    plane's interval, or the support polygon; its errors as one-line ParameterErrors.
    ``clock``: the wall clock its time budget is measured on."""
    options = config.mpc
    planes = [MpcPlane(design, plane.acceleration_limits, plane.support_interval,
                       plane.mpc_joint_bounds, plane.robot, "xy"[plane.axis], plane.sign)
              for plane, design in zip(config.planes, designs, strict=True)]
    try:
        return support_mpc(planes, config.support_polygon, zmp_margin=options.zmp_margin,
                           horizon=options.horizon, blocks=options.blocks,
                           slack_weight=options.slack_weight, time_budget=options.time_budget,
                           inject_failure_every=options.inject_failure_every, clock=clock)
    except ImportError as error:
        raise ParameterError("balance_mode", "mpc", f"needs the daqp package ({error}); "
                                                    f"pip install daqp") from None
    except ValueError as error:
        raise ParameterError("balance_mode", "mpc", f"no MPC with these parameters: "
                                                    f"{error}") from None


class MpcLaws:
    """The support MPC as the supervisor's law over every plane: one constrained step of all
    planes per period (``SupportMpc.step_planes``); ``controllers``: its planes' views (their
    integrators, bumpless transfer and limits)."""

    __slots__ = ("controllers", "mpc")

    def __init__(self, mpc: SupportMpc) -> None:
        self.mpc = mpc
        self.controllers = list(mpc.planes)

    def step(self, planes: Sequence[PlaneSupervisor]) -> list:
        return self.mpc.step_planes([(s.theta1, s.theta2, s.dtheta1, s.dtheta2) for s in planes],
                                    [s.zmp for s in planes], [s.reference for s in planes],
                                    planes[0].dt)


def format_gain(design: LqDesign) -> str:
    return "[" + ", ".join("[" + ", ".join(f"{k:.9g}" for k in row) + "]"
                           for row in design.K) + "]"


def _num(value: float) -> str:
    return f"{value:.6g}" if math.isfinite(value) else "nan"


class BalanceController:
    """The controller core (module docstring). ``clock``: the monotonic clock [s] the MPC's
    time budget is measured on (the node's; a simulation passes one that never advances)."""

    def __init__(self, config: ControllerConfig,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.config = config
        self._clock = clock
        self.designs = [design_for(config, plane) for plane in config.planes]
        self.servos = [ServoController(design.K, plane.acceleration_limits)
                       for design, plane in zip(self.designs, config.planes, strict=True)]
        # balance_mode mpc: the MPC, built here before any timer runs (tens of ms).
        self.mpc = build_mpc(config, self.designs, clock) \
            if config.balance_mode == "mpc" else None
        self.supervisor = Supervisor(config, self._law())
        self.output = CommandOutput(config)
        self.stats = LoopStats()
        self._throttle = Throttle(WARN_PERIOD)
        # Each plane's MPC counters, kept across rebuilds (the diagnostics count on).
        self.mpc_counters = [plane.counters for plane in self.mpc.planes] \
            if self.mpc is not None else [MpcCounters() for _ in config.planes]
        self._mpc_generation = 0  # of the newest MPC requested; a worker's older one is dropped
        self._mpc_ready: tuple[int, SupportMpc, list[LqDesign]] | None = None
        self.mpc_rebuilds = 0
        self.mpc_build_error = ""
        self._fallbacks_seen = 0
        self._pending: tuple[ControllerConfig, list[LqDesign] | None, bool] | None = None
        self.gain_updates = 0
        self._log: list[tuple[int, str]] = []
        self._last_diag = math.nan
        self.zmp_input = (" and ".join(s.topic for s in config.wrench.sensors)
                          if config.zmp_source == "wrench" else "zmp/measured")
        self.active = True  # False between deactivate() and activate(): tick() returns None
        self._engaging = False  # activate(): the first command holds the measured posture

    def _law(self) -> PlaneLaws | MpcLaws:
        return PlaneLaws(self.servos) if self.mpc is None else MpcLaws(self.mpc)

    @property
    def topic(self) -> str:
        return self.output.topic

    def describe(self) -> str:
        """One line for the start-up log."""
        config = self.config
        law = "LQ servo + support MPC (balance_mode mpc)" if self.mpc is not None else "LQ servo"
        gains = f"K = {format_gain(self.designs[0])}" + "".join(
            f", {plane.name} K = {format_gain(design)}"
            for plane, design in zip(config.planes[1:], self.designs[1:], strict=True))
        return (f"{law} ({config.design}, {config.control_rate_hz:g} Hz, loop_mode "
                f"{config.loop_mode}) {gains}; command_interface {config.output.interface} on "
                f"{self.output.topic}; waiting for joint_states {list(config.joint_names)} and "
                f"{self.zmp_input}")

    def _warn(self, key: str, now: float, message: Callable[[], str]) -> str | None:
        return message() if self._throttle.due(key, now) else None

    # -- inputs ------------------------------------------------------------------------------

    def on_joint_state(self, names: Sequence[str], positions: Sequence[float],
                       velocities: Sequence[float], now: float) -> tuple[bool, str | None]:
        """(accepted by every plane, warning)."""
        rejected = self.supervisor.on_joint_state(names, positions, velocities, now)
        if rejected is None:
            return True, None
        sup, rejection = rejected
        return False, self._warn(f"joint_states.{rejection.value}", now, lambda: (
            f"ignored a joint_states message ({rejection.value}: {sup.reader.last_detail}); "
            f"{sup.counters.joint_state_rejected[rejection.value]} so far"))

    def on_zmp(self, x: float, y: float, now: float) -> str | None:
        """The measured ZMP (x, y) [m] in frame_id (y unused with one plane)."""
        rejected = self.supervisor.on_zmp(x, y, now)
        if rejected is None:
            return None
        sup = rejected[0]
        shown = f"x = {x}" if len(self.config.planes) == 1 else f"(x, y) = ({x}, {y})"
        return self._warn("zmp", now, lambda: (f"ignored a non-finite zmp/measured {shown}; "
                                               f"{sup.counters.zmp_rejected} so far"))

    def on_wrench(self, index: int, frame: str, force: Sequence[float],
                  torque: Sequence[float], now: float
                  ) -> tuple[str | None, tuple[float, float] | None]:
        """A foot sensor's wrench: (warning, the new ZMP estimate (x, y) or None)."""
        sup = self.supervisor
        measured = sup.sagittal.counters.zmp_measurements
        rejection = sup.on_wrench(index, frame, force, torque, now)
        if rejection is not None:
            sensor = self.config.wrench.sensors[index]
            return self._warn(f"wrench.{rejection.value}", now, lambda: (
                f"ignored a {sensor.topic} wrench ({rejection.value}: frame '{frame}' "
                f"(expected '{sensor.frame_id}'), force {list(force)} N, torque "
                f"{list(torque)} N*m); "
                f"{sup.wrench_counters.wrench_rejected[rejection.value]} so far")), None
        if sup.sagittal.counters.zmp_measurements != measured:
            return None, sup.zmp_xy
        if not sup.in_contact:
            return self._warn("no_contact", now, lambda: (
                f"no foot in contact (normal force <= "
                f"{self.config.wrench.min_normal_force:g} N): no ZMP, safe mode")), None
        return None, None

    def on_reference(self, x: float, y: float, now: float = 0.0) -> str | None:
        """The ZMP reference (x, y) [m] in frame_id (y unused with one plane)."""
        sup = self.supervisor
        clamped_before = [s.counters.reference_clamped for s in sup.planes]
        rejected = sup.on_reference(x, y)
        one = len(sup.planes) == 1
        if rejected is not None:
            shown = f"x = {x}" if one else f"(x, y) = ({x}, {y})"
            return self._warn("reference", now, lambda: (
                f"ignored a non-finite zmp/reference {shown}; "
                f"{rejected[0].counters.reference_rejected} so far"))
        if [s.counters.reference_clamped for s in sup.planes] == clamped_before:
            return None
        if one:
            low, high = sup.sagittal.reference_bounds
            return self._warn("reference_clamped", now, lambda: (
                f"zmp/reference x = {x:.4g} m clamped to [{low:.4g}, {high:.4g}] m "
                f"(support_interval less reference_margin)"))
        bounds = ", ".join(f"{'xy'[s.plane.axis]} in [{a:.4g}, {b:.4g}] m"
                           for s in sup.planes for a, b in [_floor_bounds(s)])
        return self._warn("reference_clamped", now, lambda: (
            f"zmp/reference (x, y) = ({x:.4g}, {y:.4g}) m clamped to {bounds} (support "
            f"intervals less reference_margin)"))

    # -- the loop (hot path: no logging, no allocation beyond the command) -----------------

    def tick(self, now: float, end_clock: Callable[[], float] | None = None
             ) -> list[float] | None:
        """This period's command data (robot joints, ControllerConfig.joint_names order), or
        None while waiting for the first inputs. ``end_clock`` measures the compute time."""
        if not self.active:
            return None
        if self._mpc_ready is not None:
            self._swap_mpc()
        if self._engaging:
            self._engage()
        command = self.supervisor.tick(now)
        if command is None:
            return None
        data = self.output.output(command, self.supervisor, now)
        self.stats.record(now, (end_clock() if end_clock is not None else now) - now)
        return data

    def waiting(self) -> bool:
        return self.supervisor.mode is Mode.WAITING

    # -- engaging and disengaging (the node's lifecycle: activate, deactivate) -------------

    def activate(self, now: float) -> None:
        """Engage at ``now`` [s] (the clock of the inputs): command again, starting from the
        measured posture without a bump.

        Every plane goes back to waiting (``Supervisor.restart``): inputs that arrived before
        this call are forgotten, so nothing is commanded until a joint state and a measured
        ZMP arrive after it; a reference nobody sent is taken again from the first measured
        ZMP. At the first command the integrators z, v of each plane are set by the bumpless
        transfer (``match_command``) so that the law gives u = [0, 0] rad/s² at the measured
        state, the command that holds a robot standing still where it stands, and the
        velocity or position setpoints restart from the measured joints
        (``CommandOutput.restart``). A core that was never deactivated may be activated too
        (the node's start-up does): the same."""
        self.supervisor.restart()
        self.output.restart()
        self.stats = LoopStats()
        self._last_diag = now
        self._engaging = True
        self.active = True

    def deactivate(self) -> None:
        """Disengage: :meth:`tick` returns None (nothing to publish) until :meth:`activate`.
        The inputs are still taken (counted, checked), the integrators stay as they are."""
        self.active = False
        self._engaging = False

    def _engage(self) -> None:
        """The first command after :meth:`activate`: once every plane has its inputs, each
        plane's integrators are set so that its law gives zero at the measured state (the
        supervisor's first period runs with dt = 0, so that command is exactly zero)."""
        planes = self.supervisor.planes
        if not all(sup.has_inputs() for sup in planes):
            return
        for sup in planes:
            sup.controller.match_command(sup.theta1, sup.theta2, sup.dtheta1, sup.dtheta2,
                                         0.0, 0.0)
        self._engaging = False

    def check_joints(self, names: Sequence[str] | None, positions: Sequence[float] = (),
                     velocities: Sequence[float] = ()) -> str | None:
        """Why the robot's newest joint state does not allow engaging (``names`` None: no
        joint state yet), or None: the node's configure transition.

        Every joint the controller reads or commands (each plane's groups, then
        ``posture.joint_names``) must be named, with one position [rad] and one velocity
        [rad/s] per name, finite; a group joint's model angle θ = s (q − q0) must lie inside
        its plane's ``joint_position_limits``. One line naming the joint, its value and the
        rule."""
        if names is None:
            return ("no joint_states received yet (the joints are checked against "
                    "joint_position_limits before configure succeeds; try again once the "
                    "robot publishes them)")
        names = list(names)
        count = len(names)
        if len(positions) != count or len(velocities) != count:
            return (f"joint_states has {count} names but {len(positions)} positions and "
                    f"{len(velocities)} velocities: the controller needs one of each per joint")
        index = {name: k for k, name in enumerate(names)}
        checks: list[tuple[str, str, tuple[float, float] | None, float, float, str]] = []
        for plane in self.config.planes:
            prefix = plane_prefix(plane.name)
            limits = plane.position_limits
            for j, group in enumerate(plane.joints.groups):
                for name, sign, offset in zip(group.names, group.signs, group.offsets,
                                              strict=True):
                    checks.append((name, f"{prefix}joint_position_limits",
                                   (limits[2 * j], limits[2 * j + 1]), sign, offset,
                                   f"theta{j + 1}"))
        for name in self.config.posture.joint_names:
            checks.append((name, "", None, 1.0, 0.0, ""))
        for name, rule, bounds, sign, offset, model in checks:
            k = index.get(name)
            if k is None:
                return f"joint '{name}' is not in joint_states (names {names})"
            q, w = float(positions[k]), float(velocities[k])
            if not (math.isfinite(q) and math.isfinite(w)):
                return (f"joint '{name}': position {q} rad, velocity {w} rad/s: must be "
                        f"finite")
            if bounds is None:
                continue
            theta = sign * (q - offset)
            low, high = bounds
            if not low <= theta <= high:
                shown = f"{q:.6g} rad" if (sign, offset) == (1.0, 0.0) else \
                    f"{q:.6g} rad, {model} = {theta:.6g} rad"
                return (f"joint '{name}' at {shown}: outside {rule} "
                        f"[{low:g}, {high:g}] rad ({model})")
        return None

    # -- parameters --------------------------------------------------------------------------

    def validate(self, config: ControllerConfig, changed: Sequence[str]) -> None:
        """Check that ``config`` (the parameters after a change of ``changed``) can run: the
        new designs where a design parameter changed. Raises ParameterError (the reason);
        remembers the result for :meth:`apply`."""
        if config.plane_names != self.config.plane_names:
            raise ParameterError("planes", list(config.plane_names), "cannot change at run time")
        designs = None
        if any(name.startswith(REDESIGN) for name in changed):
            designs = [design_for(config, plane) for plane in config.planes]
        self._pending = (config, designs, any(n.startswith(REBUILD_MPC) for n in changed))

    def apply(self, changed: Sequence[str]) -> list[str]:
        """Apply the last validated parameters; returns lines for the log."""
        if self._pending is None:
            return []
        config, designs, rebuild = self._pending
        self._pending = None
        self.config = config
        self.supervisor.configure(config)
        self.output.configure(config)
        names = list(changed)
        log: list[str] = []
        if config.balance_mode == "mpc":
            if rebuild:
                # The running law keeps commanding until the new MPC is built (worker thread).
                self._request_mpc(config, designs or list(self.designs), names, log)
            return log
        if self.mpc is not None:  # mpc -> lq: the servos take over the integrators at once
            self._request_mpc(None, None, names, log)
        if designs is not None:
            for servo, design in zip(self.servos, designs, strict=True):
                servo.set_gain(design.K)  # one assignment of the new gain tuple
            self.designs = list(designs)
            self.gain_updates += 1
            log.append(f"re-designed after {names}: K = {format_gain(designs[0])}")
        return log

    # -- the MPC, rebuilt off the control path --------------------------------------------

    def _request_mpc(self, config: ControllerConfig | None, designs: list[LqDesign] | None,
                     names: list[str], log: list[str]) -> None:
        """Build the MPC of ``config`` in a worker thread (None: back to the LQ servos now)."""
        self._mpc_generation += 1
        generation = self._mpc_generation
        if config is None or designs is None:
            self._mpc_ready = None
            for servo, sup, plane in zip(self.servos, self.supervisor.planes,
                                         self.config.planes, strict=True):
                current = sup.controller
                servo.reset(current.z, current.v)
                servo.set_limits(plane.acceleration_limits)
            self.mpc = None
            self.supervisor.set_law(self._law())
            log.append(f"balance_mode lq after {names}: the LQ servo commands")
            return

        def build() -> None:
            try:
                mpc = build_mpc(config, designs, self._clock)
            except ParameterError as error:
                self.mpc_build_error = str(error)
                self._log.append((ERROR, f"MPC not rebuilt after {names}: {error}; the running "
                                         f"controller stays"))
                return
            if generation == self._mpc_generation:  # else a newer request supersedes it
                self._mpc_ready = (generation, mpc, designs)

        threading.Thread(target=build, name="mpc_build", daemon=True).start()

    def _swap_mpc(self) -> None:
        """On the executor thread (the tick): the built MPC replaces the running law."""
        ready, self._mpc_ready = self._mpc_ready, None
        if ready is None or ready[0] != self._mpc_generation:
            return
        _, mpc, designs = ready
        for view, sup, plane, counters in zip(mpc.planes, self.supervisor.planes,
                                              self.config.planes, self.mpc_counters, strict=True):
            current = sup.controller
            view.reset(current.z, current.v)  # the integrators carry over: no bump
            view.set_limits(plane.acceleration_limits)
            view.counters = counters  # the diagnostics count on across rebuilds
        self.mpc = mpc
        self.supervisor.set_law(self._law())
        self.mpc_rebuilds += 1
        self.mpc_build_error = ""
        if any(new is not old for new, old in zip(designs, self.designs, strict=True)):
            for servo, design in zip(self.servos, designs, strict=True):
                servo.set_gain(design.K)
            self.designs = list(designs)
            self.gain_updates += 1
        self._log.append((OK, f"support MPC (re)built and running: K = "
                              f"{format_gain(designs[0])}"))

    def take_log(self) -> list[tuple[int, str]]:
        """(level, line) of what happened off the inputs since the last call (MPC swaps and
        build errors): the node logs them."""
        lines, self._log = self._log, []
        return lines

    def idle(self) -> None:
        """While waiting (no tick runs in loop_mode on_state), swap a built MPC in."""
        if self._mpc_ready is not None and self.supervisor.mode is Mode.WAITING:
            self._swap_mpc()

    # -- diagnostics -------------------------------------------------------------------------

    def _mpc_diagnostics(self, counters: MpcCounters) -> dict[str, str]:
        times, counters.solve_times = counters.solve_times, []  # this window's solves
        if times:
            window = np.asarray(times) * 1e6
            p50, p99, peak = (float(np.percentile(window, 50)), float(np.percentile(window, 99)),
                              float(window.max()))
            counters.max_solve_us = peak if not peak <= counters.max_solve_us else \
                counters.max_solve_us
        else:
            p50 = p99 = peak = math.nan
        budget = self.config.mpc.time_budget / self.config.control_rate_hz
        return {
            "mpc_periods": str(counters.periods),
            "mpc_active": str(counters.active),
            "mpc_solves": str(counters.solved),
            "mpc_fallbacks": str(counters.fallbacks),
            "mpc_failures": str(counters.failures),
            "mpc_overruns": str(counters.overruns),
            "mpc_slack_used": str(counters.slack_used),
            "mpc_last_status": counters.last_status,
            "mpc_last_fallback": counters.last_fallback,
            "mpc_solve_time_p50_us": _num(p50),
            "mpc_solve_time_p99_us": _num(p99),
            "mpc_solve_time_max_us": _num(peak),
            "mpc_solve_time_max_total_us": _num(counters.max_solve_us),
            "mpc_time_budget_us": _num(budget * 1e6),
        }

    def _fallbacks(self) -> int:
        return sum(counters.fallbacks for counters in self.mpc_counters)

    def _status(self) -> tuple[int, str]:
        sup = self.supervisor
        mode = sup.mode
        if mode is Mode.ACTIVE:
            if any(s.saturated for s in sup.planes):
                return WARN, "command saturated at acceleration_limits"
            fallbacks = self._fallbacks()
            if self.mpc is not None and fallbacks > self._fallbacks_seen:
                latest = ", ".join(c.last_fallback for c in self.mpc_counters if c.last_fallback)
                return (WARN, f"MPC fell back to the LQ law in "
                              f"{fallbacks - self._fallbacks_seen} period(s) of this window "
                              f"(latest: {latest})")
            if self.output.clipped:
                return WARN, "setpoint clipped at velocity_limits or joint_position_limits"
            return OK, "tracking the ZMP reference"
        if mode is Mode.RESUMING:
            return WARN, "inputs back: blending into the LQ command"
        if mode is Mode.SAFE and not sup.in_contact:
            return (ERROR, "safe mode: no foot in contact, no ZMP; damping the joints, "
                           "integrators frozen")
        if mode is Mode.SAFE and any(s.disagreeing for s in sup.planes):
            worst = max(sup.planes, key=lambda s: s.disagreement)
            return (ERROR, f"safe mode: the joints of a {worst.name} group disagree by "
                           f"{worst.disagreement:.3g} rad (joint_group_tolerance "
                           f"{worst.tolerance:g} rad); damping the joints, integrators frozen")
        if mode is Mode.SAFE:
            return (ERROR, f"safe mode: joint_states or {self.zmp_input} older than "
                           f"{sup.timeout:g} s; damping the joints, integrators frozen")
        return WARN, f"waiting for joint_states and {self.zmp_input}"

    def _plane_diagnostics(self, sup: PlaneSupervisor, design: LqDesign) -> dict[str, str]:
        """A plane's keys, in floor coordinates (the supervisor's p turned back)."""
        counters = sup.counters
        sign = sup.sign
        reference = sup.reference if sup.reference is not None else math.nan
        return {
            "gain_K": format_gain(design),
            "closed_loop_max_real_pole": f"{float(max(design.poles_s.real)):.6g}",
            "reference": _num(sign * reference),
            "zmp_measured": _num(sign * sup.zmp),
            "integrator_z": _num(sup.controller.z),
            "integrator_v": _num(sup.controller.v),
            "saturated": str(sup.saturated).lower(),
            "saturated_commands": str(counters.saturated),
            "unsafe_commands": str(counters.unsafe_commands),
            "rejected_joint_states": str(sum(counters.joint_state_rejected.values())),
            **{f"rejected_joint_states.{k}": str(v)
               for k, v in counters.joint_state_rejected.items()},
            "rejected_zmp": str(counters.zmp_rejected),
            "rejected_references": str(counters.reference_rejected),
            "references_clamped": str(counters.reference_clamped),
            "group_disagreement": _num(sup.disagreement),
            "group_disagreements": str(counters.group_disagreements),
        }

    def diagnostics(self, now: float) -> tuple[int, str, dict[str, str]]:
        """(level, message, key/values) of the window since the last call."""
        self.idle()
        config = self.config
        sup = self.supervisor
        counters = sup.sagittal.counters
        rate, mean, peak, ticks = self.stats.take()
        window = now - self._last_diag
        self._last_diag = now
        level, message = self._status()
        self._fallbacks_seen = self._fallbacks()
        values: dict[str, str] = {
            "watchdog": sup.mode.value,
            "planes": ",".join(config.plane_names),
            "loop_mode": config.loop_mode,
            "design": config.design,
            "control_rate_hz": f"{config.control_rate_hz:g}",
            "loop_rate_hz": _num(rate),
            "compute_time_mean_us": _num(mean * 1e6),
            "compute_time_max_us": _num(peak * 1e6),
            "commands_in_window": str(ticks),
            "window_s": f"{window:.3f}",
            "gain_updates": str(self.gain_updates),
            "commands": str(counters.commands),
            "safe_mode_entries": str(counters.safe_mode_entries),
            "resumes": str(counters.resumes),
            "rejected_messages": str(sum(s.counters.rejected for s in sup.planes)
                                     + sup.wrench_counters.rejected),
        }
        values["balance_mode"] = "mpc" if self.mpc is not None else "lq"
        values["mpc_rebuilds"] = str(self.mpc_rebuilds)
        values["mpc_build_error"] = self.mpc_build_error
        for plane_sup, design, counters in zip(sup.planes, self.designs, self.mpc_counters,
                                               strict=True):
            prefix = plane_prefix(plane_sup.name)
            values.update({prefix + k: v for k, v in {
                **self._plane_diagnostics(plane_sup, design),
                **self._mpc_diagnostics(counters)}.items()})
        values["zmp_source"] = config.zmp_source
        values["command_interface"] = self.output.interface
        values.update(self.output.diagnostics())
        if config.zmp_source == "wrench":
            wrench = sup.wrench_counters
            values.update({
                "zmp_measured_y": _num(sup.zmp_xy[1]),
                "in_contact": str(sup.in_contact).lower(),
                "feet_in_contact": str(sup.feet_in_contact),
                "wrenches": str(wrench.wrenches),
                "no_contact_wrenches": str(wrench.no_contact),
                "rejected_wrenches": str(wrench.rejected),
                **{f"rejected_wrenches.{k}": str(v) for k, v in wrench.wrench_rejected.items()},
            })
        return level, message, values


def _floor_bounds(sup: PlaneSupervisor) -> tuple[float, float]:
    """A plane's reference bounds on the floor (its supervisor's are in p)."""
    a, b = (sup.sign * v for v in sup.reference_bounds)
    return (a, b) if a <= b else (b, a)

