"""The MuJoCo engine with position or velocity drives on its hinges (ROS-free).

:class:`MujocoServoPlant` is :class:`~zmp_balance.plants.mujoco.MujocoPlant` (rigid bodies,
the foot free on the floor) whose hinge torques come from each joint's own drive instead of
the computed torque: MuJoCo's ``position`` and ``velocity`` actuators, written out (they see
their setpoint and their own joint only, no model of the robot, no gravity compensation):

* position: τ = k_p (r − θ) − k_d θ̇;
* velocity: τ = k_d (w − θ̇);

clipped to ``mujoco.torque_limits``. Gains: ``mujoco.servo_kp`` [N·m/rad] and
``mujoco.servo_kd`` [N·m·s/rad] per joint; a 0 entry is derived from ``servo.bandwidth_hz``
(ω = 2π f), ``servo.damping_ratio`` ζ and the joint's inertia I (the hinge's diagonal entry
of MuJoCo's mass matrix at the start, the rotor's armature included): k_p = I ω²,
k_d = 2ζωI (position), k_d = I ω (velocity), so that each joint alone, without gravity,
has the closed loop of the point-mass engine's servo (``plants/servo.py``). Under gravity a
position drive stands off its setpoint by the load over k_p, a velocity drive by the load
over k_d in rate; the controller's loop around the measured joints takes that up.

The setpoint is interpolated between arrivals and the command timeout is handled as in
:class:`~zmp_balance.plants.servo.ServoJointPlant` (a position drive holds its last
setpoint, a velocity drive ramps its setpoint to 0).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from zmp_balance.params import PlantConfig
from zmp_balance.plants.mujoco import MujocoPlant
from zmp_balance.plants.servo import ServoConfig, _Interpolator

__all__ = ["MujocoServoPlant"]


class MujocoServoPlant(MujocoPlant):
    """MujocoPlant with position or velocity drives; :meth:`command` takes setpoints."""

    def __init__(self, config: PlantConfig, servo: ServoConfig, start_time: float = 0.0, *,
                 mjcf: str | None = None) -> None:
        super().__init__(config, start_time, mjcf=mjcf)
        self.servo = servo
        m, d, ix = self.model, self.data, self._ix
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        self.inertia = (float(full[ix.ankle_v, ix.ankle_v]), float(full[ix.waist_v, ix.waist_v]))
        """Hinge inertias [kg·m²] at the start (diagonal of the mass matrix)."""
        kp, kd = [], []
        zeta = servo.damping_ratio
        for j, (inertia, omega) in enumerate(zip(self.inertia, servo.omega, strict=True)):
            if servo.interface == "position":
                kp.append(config.mujoco_servo_kp[j] or inertia * omega * omega)
                kd.append(config.mujoco_servo_kd[j] or 2.0 * zeta * omega * inertia)
            else:
                kp.append(0.0)
                kd.append(config.mujoco_servo_kd[j] or inertia * omega)
        self.kp, self.kd = tuple(kp), tuple(kd)
        hold = servo.interface == "position"
        theta1, theta2 = self.state()[:2]
        self._setpoints = [_Interpolator(theta1 if hold else 0.0, self.time),
                           _Interpolator(theta2 if hold else 0.0, self.time)]
        self._last_arrival = -math.inf

    # -- inputs (as ServoJointPlant) -----------------------------------------------------

    def command(self, s1: float, s2: float, now: float) -> bool:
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
            decay = math.exp(-self.config.timeout_damping
                             * max(0.0, at - self._last_command - self.config.command_timeout))
            values = (values[0] * decay, values[1] * decay) if math.isfinite(
                self._last_command) else (0.0, 0.0)
        return values

    # -- the drives ----------------------------------------------------------------------

    def _hinge_torques(self, a1: float, a2: float) -> tuple[float, float]:
        if not hasattr(self, "servo"):  # the constructor's settling: joints held anyway
            return super()._hinge_torques(a1, a2)
        ix = self._ix
        qpos, qvel = self._qpos.tolist(), self._qvel.tolist()
        theta = (qpos[ix.ankle_q], qpos[ix.waist_q])
        rate = (qvel[ix.ankle_v], qvel[ix.waist_v])
        s = self.setpoint(self.time)
        if self.servo.interface == "position":
            return tuple(self.kp[j] * (s[j] - theta[j]) - self.kd[j] * rate[j]
                         for j in range(2))  # type: ignore[return-value]
        return tuple(self.kd[j] * (s[j] - rate[j]) for j in range(2))  # type: ignore[return-value]
