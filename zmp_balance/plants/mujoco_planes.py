"""The MuJoCo engine with both planes (ROS-free): 2-DOF ankle and waist, the foot free.

:class:`MujocoPlanesPlant` is :class:`~zmp_balance.plants.mujoco.MujocoPlant` on the generated
robot with a roll hinge at the ankle and at the waist (``robot_mjcf(..., lateral=...)``): in
each link body the roll hinge (``lateral.joint_names``, axis +x, armature as the pitch hinge's)
is listed before the pitch hinge (``joint_names``, axis +y), so the roll is next to the foot
and the lower link's orientation is R1 = R_x(φ1) R_y(θ1), the upper link's
R2 = R1 R_x(φ2) R_y(θ2) (as ``analysis.planes``). The sole spans ``support_interval`` in x and
``lateral.support_interval`` in y. One robot, one set of bodies: the lateral robot parameters
must equal the sagittal ones (``params``: ``lateral.robot.*`` names the mismatch).

Control: exact computed torque on the four hinges. The sagittal engine's torque assumes the
foot does not accelerate (τ = [M q̈_des + c]_hinges with the foot's rows zero); on a foot that
rocks on its soft contact that gives a hinge acceleration other than the command, and with the
narrow default foot in y (±5 cm) the roll hinges' first-step acceleration is 85x the command
(8.5 rad/s² for 0.1; the pitch hinges' 15x), a fast foot-rocking mode the 500 Hz servo's rate
feedback drives unstable within 30 ms (docs/planes.md, "MuJoCo engine"). Here the torque
solves the contact dynamics: with the hinge torques τ0 of the foot-fixed guess and τ0 + e_i,
MuJoCo's forward dynamics (contacts included) give the hinge accelerations q̈(τ), affine in τ
while the contact set holds; one Newton step τ = τ0 + B⁻¹(q̈_des − q̈(τ0)) then makes the
hinges accelerate as commanded (to 1e-12 rad/s² with the contacts settled), as a stiff joint
servo would. Torques clipped to ``mujoco.torque_limits`` (the roll hinges take the pitch
hinges' limits). Each plane's command timeout damps its own joints.

Sensors: the ZMP is the sole's centre of pressure in x and y (the sole contact sensors' net
wrench: x = −(τ + c × F)_y / F_z, y = (τ + c × F)_x / F_z, in the frame of the initial sole
origin); the F/T sensor at the ankle gives the full wrench in the foot's axes (its CoP has
both coordinates). ``push_hip`` (+x) and ``push_hip_lateral`` (+y) apply a horizontal force
impulse at the hip; the torque solve includes it (stiff joints hold: the robot moves on its
foot, the hinges as commanded). Every hinge has the rotor inertia ``ARMATURE_PLANES``
(2.0, 1.0 kg·m²): MuJoCo scales the soft contact's stiffness with the foot's effective inertia
(foot plus rotors), and with the hinges held rigid the robot rocks on it; with the sagittal
engine's 0.2 the roll rocking (~3 Hz) sat in the lateral servo's band (docs/planes.md).
Presents the interface of
:class:`~zmp_balance.plants.planes.PlanesPlant` the node uses (``command_planes``,
``push_lateral``, ``lateral_sample``, ``zmp_y``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np

from zmp_balance.control.model import LATERAL_ZMP_SIGN
from zmp_balance.plants.base import PlantDivergedError, PlantSample
from zmp_balance.plants.mujoco import (
    _DIVERGENCE_WARNINGS,
    CONTACT_FORCE,
    MujocoPlant,
    _with_noise,
    robot_mjcf,
)
from zmp_balance.plants.options import PlantConfig

__all__ = ["MujocoPlanesPlant"]

_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
SETTLE_DAMPING = 40.0
"""Velocity damping [1/s] while the foot settles: the robot's rocking on the contact decays at
20 /s."""
SETTLE_TIME_PLANES = 0.5
"""Seconds the foot settles (10 time constants of the damped rocking)."""


def _clip(value: float, limit: float) -> float:
    return limit if value > limit else (-limit if value < -limit else value)


class MujocoPlanesPlant(MujocoPlant):
    """Both planes on MuJoCo rigid bodies: 2-DOF ankle and waist, the foot free."""

    def __init__(self, config: PlantConfig, start_time: float = 0.0) -> None:
        lateral = config.lateral
        if lateral is None:
            raise ValueError("MujocoPlanesPlant needs planes [sagittal, lateral]")
        self._lateral_config = lateral
        self._lu1 = self._lu2 = 0.0
        self._lateral_force = 0.0
        self.lateral_sample: PlantSample | None = None
        self.zmp_y = self.zmp_y_true = 0.0
        self._cop_y = 0.0
        self._holding = False
        super().__init__(config, start_time, mjcf=robot_mjcf(config, lateral=lateral))

    # -- set-up --------------------------------------------------------------------------

    def _settle(self) -> None:
        """The foot sinks into the floor with every hinge held, every velocity damped at
        :data:`SETTLE_DAMPING` (the robot held rigid rocks on the soft contact, barely damped
        by it: undamped, ±6 mm in CoP y after the drop)."""
        m, d = self.model, self.data
        name2id, joint = mujoco.mj_name2id, mujoco.mjtObj.mjOBJ_JOINT
        ix = self._ix
        ids = [name2id(m, joint, n) for n in self._lateral_config.joint_names]
        self._lat = (int(m.jnt_qposadr[ids[0]]), int(m.jnt_qposadr[ids[1]]),
                     int(m.jnt_dofadr[ids[0]]), int(m.jnt_dofadr[ids[1]]))
        self._dofs = [ix.ankle_v, ix.waist_v, self._lat[2], self._lat[3]]
        self._full = np.zeros((m.nv, m.nv))
        self._tau_limits4 = np.array([*self._tau_limits, *self._tau_limits])
        aq, wq, _, _ = self._lat
        held = (float(d.qpos[ix.ankle_q]), float(d.qpos[ix.waist_q]),
                *self._lateral_config.initial_state[:2])
        d.qpos[aq], d.qpos[wq] = held[2], held[3]
        mujoco.mj_forward(m, d)
        self._holding = True
        decay = math.exp(-SETTLE_DAMPING * m.opt.timestep)
        for _ in range(round(SETTLE_TIME_PLANES / m.opt.timestep)):
            self._physics(0.0, 0.0)
            if d.warning.number[list(_DIVERGENCE_WARNINGS)].any():
                raise PlantDivergedError("mujoco diverged while the foot settled on the floor "
                                         "at start (check the model's masses and contacts)")
            self._check_fall()
            if self.fallen:
                break
            d.qpos[[ix.ankle_q, ix.waist_q, aq, wq]] = held
            d.qvel[:] *= decay
            d.qvel[self._dofs] = 0.0
        self._holding = False
        dphi1, dphi2 = self._lateral_config.initial_state[2:]
        d.qvel[self._lat[2]], d.qvel[self._lat[3]] = dphi1, dphi2
        d.time = 0.0
        mujoco.mj_forward(m, d)

    # -- inputs --------------------------------------------------------------------------

    def command_planes(self, u: tuple[float, float, float, float], now: float) -> bool:
        """[θ̈1, θ̈2 pitch, φ̈1, φ̈2 roll], each clipped to its plane's limits; a non-finite
        value rejects all four (counted)."""
        if not all(math.isfinite(x) for x in u):
            self.commands_rejected += 1
            return False
        lim1, lim2 = self._lateral_config.acceleration_limits
        c1, c2 = _clip(u[2], lim1), _clip(u[3], lim2)
        if c1 != u[2] or c2 != u[3]:
            self.commands_clipped += 1
        self._lu1, self._lu2 = c1, c2
        return self.command(u[0], u[1], now)

    def push_lateral(self, delta_dphi1: float, delta_dphi2: float) -> bool:
        """Velocity impulse [rad/s] on the roll hinges; False if not finite or fallen."""
        if not (math.isfinite(delta_dphi1) and math.isfinite(delta_dphi2)) or self.fallen:
            return False
        _, _, av, wv = self._lat
        self.data.qvel[av] += delta_dphi1
        self.data.qvel[wv] += delta_dphi2
        self.pushes += 1
        return True

    def push_hip_lateral(self, impulse_y: float) -> bool:
        """Horizontal impulse [N·s] (+y, left) at the hip, as :meth:`push_hip` in x."""
        if not math.isfinite(impulse_y) or self.fallen:
            return False
        self._lateral_force += impulse_y / self.h
        self.pushes += 1
        return True

    # -- physics -------------------------------------------------------------------------

    def _roll_accelerations(self) -> tuple[float, float]:
        d = self.data
        _, _, av, wv = self._lat
        if self._holding:
            return 0.0, 0.0
        if self.timed_out(self.time):
            damping = self._lateral_config.timeout_damping
            lim1, lim2 = self._lateral_config.acceleration_limits
            return (_clip(-damping * float(d.qvel[av]), lim1),
                    _clip(-damping * float(d.qvel[wv]), lim2))
        return self._lu1, self._lu2

    def _physics(self, a1: float, a2: float) -> None:
        """One mj_step with the hinge torques that give accelerations [a1, a2, roll] under the
        contacts and a hip push's force, if any (module doc): the stiff joints hold, the push
        moves the robot on its foot."""
        m, d, dofs = self.model, self.data, self._dofs
        b1, b2 = self._roll_accelerations()
        mujoco.mj_step1(m, d)
        want = np.array([a1, a2, b1, b2])
        mujoco.mj_fullM(m, d, self._full)
        tau = self._full[np.ix_(dofs, dofs)] @ want + d.qfrc_bias[dofs] - d.qfrc_passive[dofs]
        push = self._push
        push[:] = 0.0
        if self._push_force or self._lateral_force:
            waist_joint = m.dof_jntid[dofs[1]]
            mujoco.mj_applyFT(m, d, np.array([self._push_force, self._lateral_force, 0.0]),
                              np.zeros(3), np.array(d.xanchor[waist_joint]),
                              int(m.jnt_bodyid[waist_joint]), push)
            self._push_force = self._lateral_force = 0.0
        applied = self._applied

        def accelerations(torques: np.ndarray) -> np.ndarray:
            applied[:] = push
            applied[dofs] += torques
            mujoco.mj_forwardSkip(m, d, _VEL, 1)
            return d.qacc[dofs].copy()

        base = accelerations(tau)
        gain = np.empty((4, 4))
        for i in range(4):
            probe = tau.copy()
            probe[i] += 1.0
            gain[:, i] = accelerations(probe) - base
        try:
            tau = tau + np.linalg.solve(gain, want - base)
        except np.linalg.LinAlgError:  # singular only if a hinge had no effect: keep the guess
            pass
        tau = np.clip(tau, -self._tau_limits4, self._tau_limits4)
        applied[:] = push
        applied[dofs] += tau
        self._pushed = False
        self.tau = (float(tau[0]), float(tau[1]))
        self.tau_lateral = (float(tau[2]), float(tau[3]))
        mujoco.mj_step2(m, d)

    # -- outputs -------------------------------------------------------------------------

    def _measure(self) -> None:
        fresh = self._fresh
        super()._measure()
        if fresh:
            return
        sensor = self._sensordata.tolist()
        total = moment = 0.0
        # Contact sensor slots: found, F (3), τ (3), c (3), world axes. The moment about the
        # floor origin's x axis is (τ + c × F)_x = τ_x + c_y F_z − c_z F_y, and the CoP
        # y = Σ (y_i F_z,i − z_i F_y,i) / Σ F_z,i = (τ + c × F)_x / F_z.
        for adr in self._sole_net:
            if sensor[adr]:
                fy, fz = sensor[adr + 2], sensor[adr + 3]
                total += fz
                moment += sensor[adr + 4] + sensor[adr + 8] * fz - sensor[adr + 9] * fy
        if total > CONTACT_FORCE:
            self._cop_y = moment / total - self._origin_y

    def cop_y(self) -> float:
        """True centre of pressure y [m] in the floor frame (the last one while airborne)."""
        self._measure()
        return self._cop_y

    def lateral_state(self) -> tuple[float, float, float, float]:
        """[φ1, φ2, φ̇1, φ̇2] of the roll hinges now."""
        aq, wq, av, wv = self._lat
        return (float(self._qpos[aq]), float(self._qpos[wq]), float(self._qvel[av]),
                float(self._qvel[wv]))

    def sample(self) -> PlantSample:
        """The sagittal sample (its force/torque the full F/T wrench, whose CoP has both
        coordinates) with the lateral support edge; the lateral one in :attr:`lateral_sample`
        (ZMP in p = −y), the ZMP y in :attr:`zmp_y`."""
        sample = super().sample()
        phi1, phi2, dphi1, dphi2 = self.lateral_state()
        y = self._cop_y
        lateral = self._lateral_config
        phi1, phi2, dphi1, dphi2, self.zmp_y = (
            _with_noise(self._rng.gauss, lateral, phi1, phi2, dphi1, dphi2, y)
            if self._noisy else (phi1, phi2, dphi1, dphi2, y))
        self.zmp_y_true = y
        low, high = -lateral.support_interval[1], -lateral.support_interval[0]
        shift = self._foot_xpos.item(1) - self._origin_y
        edge = not (sample.foot.in_contact and low < y - shift < high)
        sign = LATERAL_ZMP_SIGN
        self.lateral_sample = PlantSample(phi1, phi2, dphi1, dphi2, sign * self.zmp_y, sign * y,
                                          edge, sample.commanded)
        return replace(sample, at_support_edge=sample.at_support_edge or edge)
