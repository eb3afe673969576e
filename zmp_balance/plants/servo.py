"""A point-mass plant whose joints are position or velocity servos (ROS-free).

The robot of eq. (7) (two point masses, foot bolted down), but each joint is driven by its own
servo loop, not by the controller's acceleration. The servo has no model of the robot inside:
it sees its setpoint and its own joint only. Per joint (ω = 2π ``bandwidth_hz``, ζ =
``damping_ratio``):

* position: θ̈ = ω² (r − θ) − 2ζ ω θ̇, a PD on the joint: the closed loop
  θ/r = ω² / (s² + 2ζ ω s + ω²) (the drive takes positions only, no velocity feedforward);
* velocity: θ̈ = ω (w − θ̇), a P velocity loop: θ̇/w = ω / (s + ω);
* acceleration: θ̈ = u (the ideal torque loop of the paper, for comparison).

θ̈ is then clipped to ``acceleration_limits`` (the drive's torque limit over the joint's
inertia, rotor inertia through the gearbox included). The setpoint r(t) (or w(t)) the loop
tracks is interpolated between arrivals as a drive does (``interpolation: linear``): a new
setpoint s_k arriving at t_k starts a segment from the value in force at t_k to s_k, covered
in the last arrival interval t_k − t_{k−1} (clamped to [h, ``max_interpolation_time``]), or
in a fixed ``interpolation_period`` (a drive's own sync cycle), then held; the drive is thus
one period behind, and irregular arrival turns into a wavy setpoint.
``hold`` applies each setpoint at once.

Each physics step h = 1/physics_rate_hz is split into ``substeps`` so that ω h_sub ≤ 0.05
(the loop is stiff at 50 Hz); in each, θ̈ is the servo law at the midpoint state (predicted
half a substep ahead), held (θ += h θ̇ + h²/2 θ̈, θ̇ += h θ̈): second order. A joint
at a ``joint_position_limits`` end stops there. The ZMP, the foot F/T wrench, pushes and noise
are the point-mass engine's (:class:`~zmp_balance.plants.point_mass.PlantSimulator`), with the
acceleration the servo produced. Command timeout: after
``command_timeout`` without a setpoint a position drive holds its last setpoint, a velocity
drive ramps its setpoint to 0 (timeout_damping), an acceleration joint gets the base class's
damping. Before the first setpoint a position drive holds the initial angle, a velocity drive
commands 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from zmp_balance.errors import ParameterError
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.point_mass import PlantSimulator

__all__ = [
    "SERVO_INTERFACES", "DriveSetpoints", "ServoConfig", "ServoJointPlant", "servo_acceleration",
]

SERVO_INTERFACES = ("acceleration", "velocity", "position")


@dataclass(frozen=True)
class ServoConfig:
    """The drives: ``interface``; ``bandwidth_hz`` [f1, f2] (ω = 2π f); ``damping_ratio`` ζ
    of the position loop; ``interpolation`` linear | hold; ``max_interpolation_time`` [s];
    ``interpolation_period`` [s]: a fixed segment length (the drive's own sync cycle), 0: the
    last arrival interval."""

    interface: str = "position"
    bandwidth_hz: tuple[float, float] = (20.0, 20.0)
    damping_ratio: float = 0.7
    interpolation: str = "linear"
    max_interpolation_time: float = 0.05
    interpolation_period: float = 0.0

    def __post_init__(self) -> None:
        if self.interface not in SERVO_INTERFACES:
            raise ParameterError("command_interface", self.interface,
                                 f"must be one of {', '.join(SERVO_INTERFACES)}")
        bw = self.bandwidth_hz
        if isinstance(bw, int | float):
            bw = (bw, bw)
        try:
            f1, f2 = (float(x) for x in bw)
        except (TypeError, ValueError):
            raise ParameterError("servo.bandwidth_hz", self.bandwidth_hz,
                                 "must be two numbers [joint1, joint2] in Hz") from None
        if not all(math.isfinite(f) and f > 0.0 for f in (f1, f2)):
            raise ParameterError("servo.bandwidth_hz", self.bandwidth_hz,
                                 "every bandwidth must be finite and > 0 Hz")
        object.__setattr__(self, "bandwidth_hz", (f1, f2))
        zeta = float(self.damping_ratio)
        if not (math.isfinite(zeta) and zeta > 0.0):
            raise ParameterError("servo.damping_ratio", self.damping_ratio, "must be > 0")
        object.__setattr__(self, "damping_ratio", zeta)
        if self.interpolation not in ("linear", "hold"):
            raise ParameterError("servo.interpolation", self.interpolation,
                                 "must be linear or hold")
        t_max = float(self.max_interpolation_time)
        if not (math.isfinite(t_max) and t_max > 0.0):
            raise ParameterError("servo.max_interpolation_time", self.max_interpolation_time,
                                 "must be > 0 s")
        object.__setattr__(self, "max_interpolation_time", t_max)
        period = float(self.interpolation_period)
        if not (math.isfinite(period) and 0.0 <= period <= t_max):
            raise ParameterError("servo.interpolation_period", self.interpolation_period,
                                 "must be in [0, max_interpolation_time] s (0: measured)")
        object.__setattr__(self, "interpolation_period", period)

    @property
    def omega(self) -> tuple[float, float]:
        return tuple(2.0 * math.pi * f for f in self.bandwidth_hz)  # type: ignore[return-value]


def servo_acceleration(interface: str, omega: float, zeta: float, theta: float,
                       dtheta: float, setpoint: float) -> float:
    """The servo's joint acceleration before its limit (see the module docstring)."""
    if interface == "position":
        return omega * omega * (setpoint - theta) - 2.0 * zeta * omega * dtheta
    if interface == "velocity":
        return omega * (setpoint - dtheta)
    return setpoint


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


class DriveSetpoints:
    """The two drives' setpoints between arrivals: linear interpolation over the last arrival
    interval (or ``servo.interpolation_period``), or held; a velocity drive whose commands
    stopped decays its setpoint to 0 after ``command_timeout``. Shared by the point-mass
    (:class:`ServoJointPlant`) and MuJoCo (``mujoco_servo.MujocoServoPlant``) servo plants,
    which provide ``servo``, ``config``, ``h``, ``time``, ``timed_out``, ``commands``,
    ``commands_rejected`` and ``_last_command``."""

    servo: ServoConfig

    def _init_setpoints(self, theta1: float, theta2: float) -> None:
        hold = self.servo.interface == "position"
        self._setpoints = [_Interpolator(theta1 if hold else 0.0, self.time),
                           _Interpolator(theta2 if hold else 0.0, self.time)]
        self._last_arrival = -math.inf

    def _take_setpoint(self, s1: float, s2: float, now: float) -> bool:
        """A setpoint [joint1, joint2] (rad | rad/s) arriving at ``now``; a non-finite one is
        rejected (False, counted), the previous stays."""
        if not (math.isfinite(s1) and math.isfinite(s2)):
            self.commands_rejected += 1
            return False
        cfg = self.servo
        interval = now - self._last_arrival
        if cfg.interpolation == "hold" or not math.isfinite(interval):
            duration = 0.0
        elif cfg.interpolation_period > 0.0:
            duration = cfg.interpolation_period
        else:
            duration = min(max(interval, self.h), cfg.max_interpolation_time)
        for interp, value in zip(self._setpoints, (s1, s2), strict=True):
            interp.retarget(float(value), now, duration)
        self._last_arrival = now
        self._last_command = now
        self.commands += 1
        return True

    def setpoint(self, at: float | None = None) -> tuple[float, float]:
        """The setpoints the drives track at ``at`` (default now), timeout included."""
        at = self.time if at is None else at
        values = (self._setpoints[0].value(at), self._setpoints[1].value(at))
        if self.servo.interface == "velocity" and self.timed_out(at):
            # A velocity drive whose commands stopped brings its setpoint to 0.
            decay = math.exp(-self.config.timeout_damping
                             * max(0.0, at - self._last_command - self.config.command_timeout))
            values = (values[0] * decay, values[1] * decay) if math.isfinite(
                self._last_command) else (0.0, 0.0)
        return values


class ServoJointPlant(DriveSetpoints, PlantSimulator):
    """The two-mass robot of eq. (7) with servo joints; :meth:`command` takes setpoints."""

    def __init__(self, config: PlantConfig, servo: ServoConfig | None = None,
                 start_time: float = 0.0) -> None:
        super().__init__(config, start_time)
        self.servo = servo or ServoConfig()
        self._init_setpoints(self.theta1, self.theta2)
        omega_max = max(self.servo.omega)
        self.substeps = max(1, math.ceil(omega_max * self.h / 0.05))

    # -- inputs --------------------------------------------------------------------------

    def command(self, s1: float, s2: float, now: float) -> bool:
        """A setpoint [joint1, joint2] (rad | rad/s | rad/s², by ``servo.interface``) arriving
        at ``now``; a non-finite one is rejected (False, counted), the previous stays."""
        if self.servo.interface == "acceleration" and math.isfinite(s1) and math.isfinite(s2):
            return PlantSimulator.command(self, s1, s2, now)
        return self._take_setpoint(s1, s2, now)

    def joint_accelerations(self, theta1: float, theta2: float, dtheta1: float,
                            dtheta2: float, s1: float, s2: float) -> tuple[float, float]:
        """What the servos do at this state and setpoint: clipped θ̈ [rad/s²]."""
        cfg = self.servo
        w1, w2 = cfg.omega
        lim1, lim2 = self.config.acceleration_limits
        a1 = servo_acceleration(cfg.interface, w1, cfg.damping_ratio, theta1, dtheta1, s1)
        a2 = servo_acceleration(cfg.interface, w2, cfg.damping_ratio, theta2, dtheta2, s2)
        return max(-lim1, min(lim1, a1)), max(-lim2, min(lim2, a2))

    def step(self) -> None:
        """One physics step of length h, in ``substeps`` with θ̈ held in each."""
        cfg = self.config
        n = self.substeps
        hs = self.h / n
        lo1, hi1, lo2, hi2 = cfg.joint_position_limits
        for i in range(n):
            t = self.time + i * hs
            if self.servo.interface == "acceleration":
                a1, a2 = self.acceleration(self.dtheta1, self.dtheta2)
            else:
                # Midpoint rule: the law at the state half a substep ahead, then held over
                # the substep (second order in ω h_sub; θ̈ stays one number for the ZMP).
                th1, th2, dth1, dth2 = self.theta1, self.theta2, self.dtheta1, self.dtheta2
                s1, s2 = self.setpoint(t)
                b1, b2 = self.joint_accelerations(th1, th2, dth1, dth2, s1, s2)
                half = 0.5 * hs
                s1, s2 = self.setpoint(t + half)
                a1, a2 = self.joint_accelerations(th1 + half * dth1, th2 + half * dth2,
                                                  dth1 + half * b1, dth2 + half * b2, s1, s2)
            if (self.theta1 >= hi1 and a1 > 0.0) or (self.theta1 <= lo1 and a1 < 0.0):
                a1 = 0.0
            if (self.theta2 >= hi2 and a2 > 0.0) or (self.theta2 <= lo2 and a2 < 0.0):
                a2 = 0.0
            self.theta1 += hs * self.dtheta1 + 0.5 * hs * hs * a1
            self.theta2 += hs * self.dtheta2 + 0.5 * hs * hs * a2
            self.dtheta1 += hs * a1
            self.dtheta2 += hs * a2
            self.a1, self.a2 = a1, a2
            self._stop_at_limits()
        self.time += self.h
        self.steps += 1
