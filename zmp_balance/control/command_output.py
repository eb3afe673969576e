"""The controller's last stage: the supervisor's acceleration command → the message's data.

``command_interface: acceleration`` passes the command through untouched (the node publishes
the same numbers as before the interfaces existed). ``velocity`` and ``position`` integrate it
with :class:`~zmp_balance.control.interfaces.SetpointIntegrator` into the setpoints a
``forward_command_controller`` takes, with the servo lead when ``servo.lead`` is set. The
rules around the :class:`~zmp_balance.control.supervisor.Supervisor` (docs/command_interfaces.md,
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
from typing import Any

from zmp_balance.control.interfaces import SetpointIntegrator
from zmp_balance.control.supervisor import Mode
from zmp_balance.params import ControllerConfig

__all__ = ["TOPICS", "CommandOutput"]

TOPICS = {"acceleration": "joint_acceleration_command",
          "velocity": "joint_velocity_command",
          "position": "joint_position_command"}
"""The command topic of each interface (std_msgs/Float64MultiArray, joint_names order)."""


class CommandOutput:
    """Acceleration command → the data of the command message (see the module docstring)."""

    def __init__(self, config: ControllerConfig) -> None:
        self.interface = config.command_interface
        self.topic = TOPICS[self.interface]
        self.integrator: SetpointIntegrator | None = None
        if self.interface != "acceleration":
            lead = config.servo_bandwidth_hz if config.servo_lead else None
            self.integrator = SetpointIntegrator(
                self.interface, config.interface_limits, config.setpoint_leak_time_constant,
                lead, config.servo_damping_ratio)
        self.clipped = False
        self.clipped_commands = 0
        self.resyncs = 0
        self.unsafe = 0
        self._mode = Mode.WAITING
        self._last = (0.0, 0.0)
        self.configure(config)

    def configure(self, config: ControllerConfig) -> None:
        """(New) limits and timeout; the interface and the integrator's state stay."""
        self.period = 1.0 / config.control_rate_hz
        self.timeout = config.state_timeout
        self.resync_error = config.setpoint_resync_error
        self.limits = config.interface_limits
        if self.integrator is not None:
            self.integrator.limits = config.interface_limits

    def output(self, command: tuple[float, float], supervisor: Any, now: float
               ) -> tuple[float, float]:
        """The values to publish for ``command``, the supervisor's output of this tick."""
        integrator = self.integrator
        if integrator is None:
            return command
        sup = supervisor
        mode = sup.mode
        joints = (sup.theta1, sup.theta2, sup.dtheta1, sup.dtheta2)
        fresh = now - sup.state_time <= sup.timeout
        if not integrator.initialised:
            integrator.reinitialise(*joints)
        elif self._mode is Mode.SAFE and mode is not Mode.SAFE and fresh and self._far(joints):
            integrator.reinitialise(*joints)
            self.resyncs += 1
        self._mode = mode
        setpoint = integrator.update(command[0], command[1], self.period,
                                     joints if fresh else None)
        values = self._checked(setpoint.values)
        self.clipped = setpoint.clipped
        if setpoint.clipped:
            self.clipped_commands += 1
        self._last = values
        return values

    def _far(self, joints: Sequence[float]) -> bool:
        r = self.integrator.position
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
