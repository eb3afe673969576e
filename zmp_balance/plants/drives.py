"""The simulated robot's joint drives (ROS-free): what a command does to a joint.

A plant is physics × drive (plants/plant.py): the physics (point masses, a point-mass foot
that tips, MuJoCo rigid bodies) asks its :class:`Drive` for each model joint's law, whatever
the engine. Joints are the model joints of every plane, plane by plane: [θ1, θ2] of the
sagittal plane, then of the lateral plane; a plant turns the robot joints of a command into
them (control/joints.py). Per joint j (ω = 2π ``bandwidth_hz``, ζ = ``damping_ratio``, the
ankle's for θ1 and the waist's for θ2 of every plane):

* :class:`AccelerationDrive` (``command_interface: acceleration``): θ̈ = u, the ideal torque
  loop of the paper (eq. 7 assumes a feedback-linearised joint); u clipped to
  ``acceleration_limits``. After ``command_timeout`` without a command: θ̈ = −timeout_damping
  θ̇, the joints brought to rest. On MuJoCo the physics turns θ̈ into torques (computed
  torque).
* :class:`ServoDrive` (``velocity`` or ``position``): the drive has no model of the robot
  inside, it sees its setpoint and its own joint only: position θ̈ = ω² (r − θ) − 2ζω θ̇ (a PD
  on the joint, closed loop θ/r = ω²/(s² + 2ζωs + ω²)), velocity θ̈ = ω (w − θ̇) (closed loop
  θ̇/w = ω/(s + ω)); clipped to ``acceleration_limits`` (the drive's torque limit over the
  joint's inertia). The setpoint is interpolated between arrivals as a drive does
  (``interpolation: linear``): a setpoint s_k arriving at t_k starts a segment from the value
  in force at t_k to s_k, covered in the last arrival interval t_k − t_{k−1} (clamped to
  [h, ``max_interpolation_time``]) or in a fixed ``interpolation_period`` (the drive's own
  sync cycle), then held; ``hold`` applies each setpoint at once. After ``command_timeout``
  a position drive holds its last setpoint, a velocity drive decays its setpoint to 0 at
  ``timeout_damping``. Before the first setpoint a position drive holds the initial angle, a
  velocity drive commands 0. On MuJoCo the same law in torque (k_p = I ω², k_d = 2ζωI with I
  the hinge's inertia) acts on the rigid bodies (plants/mujoco.py).

A servo's law depends on the joint's state within a physics step: :attr:`Drive.midpoint` says
so, and the point-mass physics then integrates it by the midpoint rule in
:meth:`Drive.substeps` per step (ω h_sub ≤ 0.05).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from zmp_balance.plants.options import PlantConfig

__all__ = ["AccelerationDrive", "Drive", "ServoDrive", "make_drive", "servo_acceleration"]

SUBSTEP_OMEGA_H = 0.05
"""Largest ω h of a point-mass substep under a servo (the servo loop is stiff at 50 Hz)."""


def servo_acceleration(interface: str, omega: float, zeta: float, theta: float,
                       dtheta: float, setpoint: float) -> float:
    """The servo's joint acceleration before its limit (see the module docstring)."""
    if interface == "position":
        return omega * omega * (setpoint - theta) - 2.0 * zeta * omega * dtheta
    if interface == "velocity":
        return omega * (setpoint - dtheta)
    return setpoint


def _clip(value: float, limit: float) -> float:
    return limit if value > limit else (-limit if value < -limit else value)


class Drive:
    """What every drive has: its joints' limits, the command timeout and the counters.

    Declared interface (the physics calls these, never probes): :attr:`interface`,
    :attr:`midpoint`, :meth:`substeps`, :meth:`command`, :meth:`timed_out`,
    :meth:`acceleration`; servos also :meth:`setpoint`, :attr:`omega`, :attr:`zeta`.
    """

    interface = ""
    midpoint = False
    """True when the law depends on the joint's state within a step (a servo)."""

    def __init__(self, config: PlantConfig) -> None:
        self.config = config
        self.limits = tuple(limit for plane in config.planes
                            for limit in plane.acceleration_limits)
        """|θ̈| limit [rad/s²] per model joint."""
        self.size = len(self.limits)
        self.timeout = config.command_timeout
        self.timeout_damping = config.timeout_damping
        self.last_command = -math.inf
        self.commands = 0
        self.commands_clipped = 0
        self.commands_rejected = 0

    def substeps(self, h: float) -> int:
        """Substeps of a point-mass physics step of length ``h`` [s]."""
        return 1

    def timed_out(self, at: float) -> bool:
        """True when no command arrived within ``command_timeout`` before ``at`` [s]; true
        before the first command."""
        return at - self.last_command > self.timeout

    def command(self, values: Sequence[float], now: float) -> bool:
        """The model joints' command arriving at ``now`` [s]; a non-finite value rejects it
        (False, counted) and the previous one stays in force."""
        raise NotImplementedError

    def acceleration(self, j: int, t: float, theta: float, dtheta: float) -> float:
        """Joint j's θ̈ [rad/s²] at time ``t`` [s] and its state (θ, θ̇), within its limit."""
        raise NotImplementedError


class AccelerationDrive(Drive):
    """θ̈ = u, clipped; damping after the timeout (module docstring)."""

    interface = "acceleration"

    def __init__(self, config: PlantConfig) -> None:
        super().__init__(config)
        self.u = [0.0] * self.size

    def command(self, values: Sequence[float], now: float) -> bool:
        if not all(math.isfinite(x) for x in values):
            self.commands_rejected += 1
            return False
        limits = self.limits
        for k in range(0, self.size, 2):  # one count per plane whose command a limit clipped
            u1, u2 = values[k], values[k + 1]
            c1, c2 = _clip(u1, limits[k]), _clip(u2, limits[k + 1])
            if c1 != u1 or c2 != u2:
                self.commands_clipped += 1
            self.u[k], self.u[k + 1] = c1, c2
        self.last_command = now
        self.commands += 1
        return True

    def acceleration(self, j: int, t: float, theta: float, dtheta: float) -> float:
        if self.timed_out(t):
            return _clip(-self.timeout_damping * dtheta, self.limits[j])
        return self.u[j]


class _Interpolator:
    """Setpoint in force: a linear segment from ``start`` to ``target`` over [t0, t0 + T]."""

    __slots__ = ("duration", "start", "t0", "target")

    def __init__(self, value: float, now: float) -> None:
        self.start = self.target = value
        self.t0 = now
        self.duration = 0.0

    def value(self, now: float) -> float:
        if self.duration <= 0.0 or now >= self.t0 + self.duration:
            return self.target
        frac = max(0.0, (now - self.t0) / self.duration)
        return self.start + frac * (self.target - self.start)

    def retarget(self, target: float, now: float, duration: float) -> None:
        self.start = self.value(now)
        self.target = target
        self.t0 = now
        self.duration = duration


class ServoDrive(Drive):
    """A position or velocity servo per joint with interpolated setpoints (module docstring).
    ``initial``: the model joints' angles at the start (a position drive holds them)."""

    midpoint = True

    def __init__(self, config: PlantConfig, initial: Sequence[float],
                 start_time: float = 0.0) -> None:
        super().__init__(config)
        options = config.drive
        if options.interface not in ("position", "velocity"):
            raise ValueError(f"a servo drive is position or velocity, not {options.interface!r}")
        self.options = options
        self.interface = options.interface
        self.zeta = options.damping_ratio
        self.omega = tuple(options.omega[j % 2] for j in range(self.size))
        """ω [rad/s] per model joint: the ankle's for every θ1, the waist's for every θ2."""
        hold = self.interface == "position"
        self._setpoints = [_Interpolator(float(initial[j]) if hold else 0.0, start_time)
                           for j in range(self.size)]
        self._last_arrival = -math.inf
        self._h = 1.0 / config.physics_rate_hz

    def substeps(self, h: float) -> int:
        return max(1, math.ceil(max(self.omega) * h / SUBSTEP_OMEGA_H))

    def command(self, values: Sequence[float], now: float) -> bool:
        """Setpoints [rad | rad/s] arriving at ``now``; a non-finite one is rejected."""
        if not all(math.isfinite(x) for x in values):
            self.commands_rejected += 1
            return False
        options = self.options
        interval = now - self._last_arrival
        if options.interpolation == "hold" or not math.isfinite(interval):
            duration = 0.0
        elif options.interpolation_period > 0.0:
            duration = options.interpolation_period
        else:
            duration = min(max(interval, self._h), options.max_interpolation_time)
        for interp, value in zip(self._setpoints, values, strict=True):
            interp.retarget(float(value), now, duration)
        self._last_arrival = now
        self.last_command = now
        self.commands += 1
        return True

    def setpoint(self, j: int, at: float) -> float:
        """The setpoint joint j's drive tracks at ``at`` [s], its timeout included."""
        value = self._setpoints[j].value(at)
        if self.interface == "velocity" and self.timed_out(at):
            # A velocity drive whose commands stopped brings its setpoint to 0.
            if not math.isfinite(self.last_command):
                return 0.0
            decay = math.exp(-self.timeout_damping
                             * max(0.0, at - self.last_command - self.timeout))
            value *= decay
        return value

    def acceleration(self, j: int, t: float, theta: float, dtheta: float) -> float:
        omega = self.omega[j]
        a = servo_acceleration(self.interface, omega, self.zeta, theta, dtheta,
                               self.setpoint(j, t))
        limit = self.limits[j]
        return max(-limit, min(limit, a))


def make_drive(config: PlantConfig, initial: Sequence[float], start_time: float = 0.0
               ) -> Drive:
    """The drive of ``config.drive.interface``."""
    if config.drive.interface == "acceleration":
        return AccelerationDrive(config)
    return ServoDrive(config, initial, start_time)
