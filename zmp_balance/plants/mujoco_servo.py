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

Integration. The drive's gains are set by the hinge inertia I (~120 kg·m² at the ankle), but
the drive also acts between the links and the light foot (0.2 kg, ~0.2 kg·m² with the
rotor's armature): in that mode k_d/I_foot h is ~100 at the defaults (20 Hz, 1 kHz), and the
damping term applied explicitly, as a torque from the state at the start of the step, grows
by a factor ~2 each step (a period-2 chatter at the torque limits: the robot fell ~1 s after
start at the default parameters). So the damping term −k_d θ̇ is integrated implicitly: k_d
is written into MuJoCo's joint damping of the hinge and the rest of the law (k_p (r − θ), or
k_d w) is applied as a torque; the model's integrator is set to ``discrete``, which solves the
contacts and the implicit velocity update together in the metric M + h D (Euler's or
implicitfast's implicit damping comes after a contact solve that saw the explicit damping,
and chatters the same). The damping torque is then −k_d θ̇ at the END of the step, and
:attr:`tau` reports it that way. While the law exceeds the torque limit the drive gives the
limit, without damping, for that step. The stiffness k_p stays explicit: on the foot mode
(I_foot ≪ I) a semi-implicit step with implicit damping is stable for ω h < 4ζ; the plant
refuses a position drive beyond half that, h k_p > k_d (ω h > 2ζ; 223 Hz at ζ = 0.7 and
1 kHz), with a ParameterError naming ``servo.bandwidth_hz`` (or ``mujoco.servo_kp``).
Measured (docs/command_interfaces.md): 300 Hz balances, 350 Hz falls at ζ = 0.7.

The setpoint is interpolated between arrivals and the command timeout is handled as in
:class:`~zmp_balance.plants.servo.ServoJointPlant` (a position drive holds its last
setpoint, a velocity drive ramps its setpoint to 0).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from zmp_balance.errors import ParameterError
from zmp_balance.plants.mujoco import MujocoPlant
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.servo import DriveSetpoints, ServoConfig

__all__ = ["MujocoServoPlant"]


class MujocoServoPlant(DriveSetpoints, MujocoPlant):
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
        if servo.interface == "position":
            self._check_stiffness(config)
        # The damping term -k_d θ̇ is integrated implicitly: it goes into MuJoCo's joint
        # damping, and the ``discrete`` integrator solves the contacts and the implicit
        # velocity update together, in the metric M + h D (see the module docstring).
        self._dof_damping = m.dof_damping
        self._own_damping = (float(m.dof_damping[ix.ankle_v]), float(m.dof_damping[ix.waist_v]))
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
        damper_off = int(mujoco.mjtDisableBit.mjDSBL_DAMPER)
        if m.opt.disableflags & damper_off:  # a file that switched joint damping off
            m.dof_damping[:] = 0.0
            m.opt.disableflags &= ~damper_off
        self._drive = (0.0, 0.0)
        self._init_setpoints(*self.state()[:2])

    def _check_stiffness(self, config: PlantConfig) -> None:
        """A position drive's k_p is explicit: refuse h k_p > k_d (module docstring)."""
        h = self.h
        for j in range(2):
            if h * self.kp[j] <= self.kd[j] * (1.0 + 1e-12):
                continue
            if config.mujoco_servo_kp[j] or config.mujoco_servo_kd[j]:
                raise ParameterError(
                    "mujoco.servo_kp", list(config.mujoco_servo_kp),
                    f"a position drive on engine mujoco needs k_p <= k_d physics_rate_hz "
                    f"(joint {j}: k_p {self.kp[j]:.6g} N*m/rad, k_d {self.kd[j]:.6g} N*m*s/rad "
                    f"at {1.0 / h:g} Hz): the stiffness is integrated explicitly")
            zeta = self.servo.damping_ratio
            raise ParameterError(
                "servo.bandwidth_hz", list(self.servo.bandwidth_hz),
                f"a position drive on engine mujoco needs 2 pi bandwidth_hz <= 2 damping_ratio "
                f"physics_rate_hz (<= {zeta / (math.pi * h):.4g} Hz at damping_ratio {zeta:g} "
                f"and {1.0 / h:g} Hz): the stiffness is integrated explicitly")

    # -- inputs (as ServoJointPlant) -----------------------------------------------------

    def command(self, s1: float, s2: float, now: float) -> bool:
        """A setpoint [joint1, joint2] (rad | rad/s) arriving at ``now`` (DriveSetpoints)."""
        return self._take_setpoint(s1, s2, now)

    def _physics(self, a1: float, a2: float) -> None:
        """One mj_step with the drives' torques, their damping term implicit (see the module
        docstring): per joint, unless the law saturates, the damping k_d goes into MuJoCo's
        joint damping (integrated implicitly) and the rest of the law is applied."""
        if not hasattr(self, "servo"):  # the constructor's settling: joints held anyway
            super()._physics(a1, a2)
            return
        ix = self._ix
        qpos, qvel = self._qpos.tolist(), self._qvel.tolist()
        theta = (qpos[ix.ankle_q], qpos[ix.waist_q])
        rate = (qvel[ix.ankle_v], qvel[ix.waist_v])
        s = self.setpoint(self.time)
        position = self.servo.interface == "position"
        damping = self._dof_damping
        drive, implicit = [0.0, 0.0], [False, False]
        for j, dof in enumerate((ix.ankle_v, ix.waist_v)):
            kd, limit = self.kd[j], self._tau_limits[j]
            explicit = self.kp[j] * (s[j] - theta[j]) if position else kd * s[j]
            law = explicit - kd * rate[j]
            if -limit <= law <= limit:
                damping[dof] = self._own_damping[j] + kd
                drive[j], implicit[j] = explicit, True
            else:  # saturated: the torque limit, no velocity feedback in this step
                damping[dof] = self._own_damping[j]
                drive[j] = limit if law > limit else -limit
        self._drive = (drive[0], drive[1])
        super()._physics(a1, a2)
        after = self._qvel.tolist()
        rate = (after[ix.ankle_v], after[ix.waist_v])
        self.tau = tuple(drive[j] - self.kd[j] * rate[j] if implicit[j] else drive[j]
                         for j in range(2))  # type: ignore[assignment]

    def _limited_torques(self, a1: float, a2: float) -> tuple[float, float]:
        if not hasattr(self, "servo"):
            return super()._limited_torques(a1, a2)
        return self._drive
