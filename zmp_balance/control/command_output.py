"""The controller's last stage: the supervisor's acceleration command → the message's data.

``command_interface: acceleration`` passes the command through untouched (the node publishes
the same numbers as before the interfaces existed). ``velocity`` and ``position`` integrate it,
plane by plane, with a :class:`~zmp_balance.control.interfaces.SetpointIntegrator` into the
setpoints a ``forward_command_controller`` takes, with the servo lead when ``servo.lead`` is
set. Last, each model joint's value goes to the robot joints of its group
(``PlaneJoints.fan_out``: s v, or q0 + s r for a position; the value itself for one joint of
sign +1 and offset 0). The rules around each plane's
:class:`~zmp_balance.control.supervisor.PlaneSupervisor` (docs/command_interfaces.md,
"Using it"):

* **Start.** The first tick that returns a command (waiting → active) re-initialises the
  integrator from the measured joints: the first position setpoint is θ_m + dt θ̇_m + dt²/2 a,
  no jump from where the robot stands. A restarted controller is a new process: the same.
* **Safe mode.** The integrator keeps integrating what the supervisor returns (the rest
  command), without the leak while the joint states are stale (``measured=None``): the
  setpoint goes on smoothly and the drives bring the joints to rest with it.
* **Resume.** The integrator is *not* re-initialised: the first setpoint after safe mode
  continues from the last one (bumpless; the supervisor's blend keeps u continuous), unless a
  joint is farther than ``setpoint_resync_error`` from its position setpoint, which a drive
  tracking its setpoint cannot be: the robot restarted underneath (back at its initial state)
  and the setpoints restart from the measured joints (``resyncs``).
* **dt** is the control period, not the time since the previous tick: setpoint k belongs to
  period k, as the discrete design assumes. After a late tick (a starved process) the
  setpoint goes on from where it was, where the drive held the joint, instead of jumping by
  w·(delay), which a drive turns into an acceleration spike ω·Δw or ω²·Δr (seen over DDS on a
  loaded machine: 0.1 m ZMP spikes on a 10 Hz velocity servo with elapsed-time integration).
* **Last check.** Every value returned is finite and within its limits (position range, or
  |w| ≤ velocity limit); the integrator guarantees it, and if it ever did not, the previous
  value is held instead (``unsafe``). Every tick a limit changed is counted (``clipped``).
"""

from __future__ import annotations

from collections.abc import Sequence

from zmp_balance.control.interfaces import InterfaceLimits, SetpointIntegrator
from zmp_balance.control.model import SAGITTAL
from zmp_balance.control.options import ControllerConfig, PlaneConfig
from zmp_balance.control.supervisor import Mode, PlaneSupervisor, Supervisor

__all__ = ["TOPICS", "CommandOutput", "PlaneOutput"]

TOPICS = {"acceleration": "joint_acceleration_command",
          "velocity": "joint_velocity_command",
          "position": "joint_position_command"}
"""The command topic of each interface (std_msgs/Float64MultiArray, joint_names order)."""


def interface_limits(plane: PlaneConfig) -> InterfaceLimits:
    return InterfaceLimits(position=plane.position_limits, velocity=plane.velocity_limits,
                           acceleration=plane.acceleration_limits)


class PlaneOutput:
    """One plane's setpoints (see the module docstring); None integrator: acceleration."""

    def __init__(self, plane: PlaneConfig, config: ControllerConfig) -> None:
        options = config.output
        self.interface = options.interface
        self.integrator: SetpointIntegrator | None = None
        if self.interface != "acceleration":
            lead = options.bandwidth_hz if options.servo_lead else None
            self.integrator = SetpointIntegrator(
                self.interface, interface_limits(plane), options.leak_time_constant,
                lead, options.damping_ratio)
        self.clipped = False
        self.clipped_commands = 0
        self.resyncs = 0
        self.unsafe = 0
        self._mode = Mode.WAITING
        self._last = (0.0, 0.0)
        self.configure(plane, config)

    def configure(self, plane: PlaneConfig, config: ControllerConfig) -> None:
        """(New) limits and timeout; the interface and the integrator's state stay."""
        self.period = 1.0 / config.control_rate_hz
        self.resync_error = config.output.resync_error
        self.limits = interface_limits(plane)
        if self.integrator is not None:
            self.integrator.limits = self.limits

    def restart(self) -> None:
        """The next :meth:`output` starts the setpoints from the measured joints, as the first
        one after start does (the controller engaged again)."""
        if self.integrator is not None:
            self.integrator.initialised = False
        self._mode = Mode.WAITING
        self.clipped = False

    def output(self, u1: float, u2: float, sup: PlaneSupervisor, now: float
               ) -> tuple[float, float]:
        """The plane's values to publish for its command (u1, u2) of this tick."""
        integrator = self.integrator
        if integrator is None:
            return u1, u2
        mode = sup.mode
        joints = (sup.theta1, sup.theta2, sup.dtheta1, sup.dtheta2)
        fresh = now - sup.state_time <= sup.timeout
        if not integrator.initialised:
            integrator.reinitialise(*joints)
        elif self._mode is Mode.SAFE and mode is not Mode.SAFE and fresh and self._far(joints):
            integrator.reinitialise(*joints)
            self.resyncs += 1
        self._mode = mode
        setpoint = integrator.update(u1, u2, self.period, joints if fresh else None)
        values = self._checked(setpoint.values)
        self.clipped = setpoint.clipped
        if setpoint.clipped:
            self.clipped_commands += 1
        self._last = values
        return values

    def _far(self, joints: Sequence[float]) -> bool:
        r = self.integrator.position  # type: ignore[union-attr]
        return max(abs(r[0] - joints[0]), abs(r[1] - joints[1])) > self.resync_error

    def _range(self, j: int) -> tuple[float, float]:
        if self.interface == "position":
            return self.limits.position_range(j)
        return -self.limits.velocity[j], self.limits.velocity[j]

    def _checked(self, values: tuple[float, float]) -> tuple[float, float]:
        ranges = (self._range(0), self._range(1))
        if all(low <= x <= high for x, (low, high) in zip(values, ranges, strict=True)):
            return values  # (False for NaN as well)
        self.unsafe += 1
        # The previous value, itself brought inside the (possibly changed) limits.
        return tuple(min(max(x, low), high)  # type: ignore[return-value]
                     for x, (low, high) in zip(self._last, ranges, strict=True))

    def diagnostics(self) -> dict[str, str]:
        """Keys for the controller's diagnostics (empty for the acceleration interface)."""
        integrator = self.integrator
        if integrator is None:
            return {}
        counters = integrator.counters
        return {
            "setpoint_clipped": str(self.clipped).lower(),
            "setpoint_clipped_commands": str(self.clipped_commands),
            "setpoint_velocity_clipped": str(counters.velocity_clipped),
            "setpoint_position_clipped": str(counters.position_clipped),
            "setpoint_acceleration_clipped": str(counters.acceleration_clipped),
            "setpoint_reinitialised": str(counters.reinitialised),
            "setpoint_resyncs": str(self.resyncs),
            "setpoint_unsafe": str(self.unsafe),
            "setpoint_position": "[" + ", ".join(f"{x:.6g}" for x in integrator.position) + "]",
            "setpoint_velocity": "[" + ", ".join(f"{x:.6g}" for x in integrator.velocity) + "]",
            "servo_lead": str(integrator.servo_lead_hz is not None).lower(),
        }


class CommandOutput:
    """The supervisor's command of every plane → the data of the command message, in the
    robot joints' order (ControllerConfig.joint_names)."""

    def __init__(self, config: ControllerConfig) -> None:
        self.interface = config.output.interface
        self.topic = TOPICS[self.interface]
        self.planes = [PlaneOutput(plane, config) for plane in config.planes]
        self._joints = [plane.joints for plane in config.planes]
        self._names = config.plane_names
        self._position = self.interface == "position"
        # A position command also holds the posture joints where they stand; a zero
        # acceleration or velocity would not hold them (they stay with the robot's own drives).
        self._posture = list(config.posture.positions) if self._position else []
        self._identity = [joints.identity for joints in self._joints]
        # An acceleration command on joints that are the model's own goes out as it is.
        self._passthrough = self.interface == "acceleration" and all(self._identity)
        self.size = len(config.joint_names)

    @property
    def clipped(self) -> bool:
        return any(plane.clipped for plane in self.planes)

    def configure(self, config: ControllerConfig) -> None:
        for output, plane in zip(self.planes, config.planes, strict=True):
            output.configure(plane, config)

    def restart(self) -> None:
        """Every plane's setpoints restart from the measured joints at the next output."""
        for output in self.planes:
            output.restart()

    def output(self, command: Sequence[float], supervisor: Supervisor, now: float
               ) -> list[float]:
        """The values to publish for ``command`` ([θ̈1, θ̈2] plane by plane), the supervisor's
        output of this tick."""
        if self._passthrough:
            return list(command)
        data: list[float] = []
        for k, (output, sup) in enumerate(zip(self.planes, supervisor.planes, strict=True)):
            values = output.output(command[2 * k], command[2 * k + 1], sup, now)
            if self._identity[k]:
                data += values
            else:
                data += self._joints[k].fan_out(values, self._position)
        if self._posture:
            data += self._posture
        return data

    def diagnostics(self) -> dict[str, str]:
        """Each plane's keys, the lateral plane's under ``lateral.``."""
        out: dict[str, str] = {}
        for output, name in zip(self.planes, self._names, strict=True):
            prefix = "" if name == SAGITTAL else name + "."
            out.update({prefix + k: v for k, v in output.diagnostics().items()})
        return out
