"""The simulated robot (ROS-free): physics × drive, behind one interface for every engine.

:class:`Plant` composes a :class:`~zmp_balance.plants.base.Physics` (point masses, a
point-mass foot that tips, MuJoCo rigid bodies) with a
:class:`~zmp_balance.plants.drives.Drive` (acceleration, velocity servo, position servo);
:func:`make_plant` builds the pair a :class:`~zmp_balance.plants.options.PlantConfig` names.
Every combination of physics, drive and planes is the same object; the optional features of
a physics (a hip push, a foot pose) are its declared ``capabilities``.

The plant speaks robot joints: a command and the joint states are in
``PlantConfig.joint_names`` order (every plane's joint groups, control/joints.py); inside,
the physics and the drive work on the model joints, [θ1, θ2] per plane. A command of a group
is its joints' mean in the model's coordinate (they agree when the controller sent them).

Time: :meth:`Plant.advance_to` runs the fixed physics steps h = 1/physics_rate_hz that fit
before the wall-clock ``now``, catching up at most :data:`MAX_CATCH_UP` (a late timer skips
the rest, counted). Sensor noise (seeded Gaussian; plane k draws from ``noise.seed`` + k, in
the order θ1, θ2, θ̇1, θ̇2, ZMP) goes on the published sample only, never on the state.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from typing import Any

from zmp_balance.errors import ParameterError
from zmp_balance.plants.base import FOOT_POSE, HIP_PUSH, Measurement, Physics, PlantSample
from zmp_balance.plants.drives import Drive, make_drive
from zmp_balance.plants.options import PlantConfig

__all__ = ["MAX_CATCH_UP", "Plant", "make_plant"]

MAX_CATCH_UP = 0.1
"""Longest wall-time lag [s] made up in one :meth:`Plant.advance_to` call."""


class Plant:
    """``physics`` × ``drive`` (module docstring); ``start_time`` [s] is the plant's clock at
    construction."""

    def __init__(self, config: PlantConfig, physics: Physics, drive: Drive,
                 start_time: float = 0.0) -> None:
        self.config = config
        self.physics = physics
        self.drive = drive
        self.capabilities = physics.capabilities
        self.h = 1.0 / config.physics_rate_hz
        self.time = float(start_time)
        self.steps = 0
        self.dropped_steps = 0
        self.pushes = 0
        self.joint_names = config.joint_names
        self._joints = [plane.joints for plane in config.planes]
        self._position = config.drive.interface == "position"
        # One joint per model joint, sign +1, offset 0: the robot joints are the model joints.
        # A single joint with a sign or an offset still needs the mapping.
        self._single = all(joints.sizes == (1, 1) and joints.signs == (1.0, 1.0)
                           and joints.offsets == (0.0, 0.0) for joints in self._joints)
        noise = config.noise
        self._noise = noise
        self._rngs = [random.Random(noise.seed + k) for k in range(len(config.planes))]

    # -- inputs ------------------------------------------------------------------------------

    def command(self, values: Sequence[float], now: float) -> bool:
        """A command over the robot joints (rad/s² | rad/s | rad by the drive's interface)
        arriving at ``now``; False (counted by the drive) for a non-finite value."""
        if self._single:
            return self.drive.command(values, now)
        model: list[float] = []
        k = 0
        for joints in self._joints:
            n = len(joints.names)
            model.extend(joints.model_values(values[k:k + n], self._position))
            k += n
        return self.drive.command(model, now)

    def push_joints(self, plane: int, deltas: tuple[float, float]) -> bool:
        """A velocity impulse [Δθ̇1, Δθ̇2] [rad/s] on a plane's model joints."""
        done = self.physics.push_joints(plane, deltas)
        self.pushes += done
        return done

    def push_hip(self, axis: int, impulse: float) -> bool:
        """A horizontal impulse [N·s] at the hip along x (0) or y (1); False without the
        :data:`HIP_PUSH` capability, or not finite, or fallen."""
        if HIP_PUSH not in self.capabilities:
            return False
        done = self.physics.push_hip(axis, impulse)
        self.pushes += done
        return done

    def foot_pose(self) -> tuple[float, float, float, float, float, float, float] | None:
        """The sole frame's pose in the floor frame, or None without :data:`FOOT_POSE`."""
        return self.physics.foot_pose() if FOOT_POSE in self.capabilities else None

    # -- time --------------------------------------------------------------------------------

    def timed_out(self, at: float | None = None) -> bool:
        return self.drive.timed_out(self.time if at is None else at)

    def advance_to(self, now: float) -> int:
        """Run the physics steps that fit before ``now`` [s]; returns how many ran."""
        lag = now - self.time
        if lag > MAX_CATCH_UP:
            skipped = int((lag - MAX_CATCH_UP) / self.h)
            self.time += skipped * self.h
            self.dropped_steps += skipped
        count = 0
        while self.time + self.h <= now + 1e-12:
            self.step()
            count += 1
        return count

    def step(self) -> None:
        """One physics step of length h (after a fall only the time advances)."""
        t = self.time
        if not self.physics.fallen:
            self.physics.step(t, self.h, self.drive)
        self.time = t + self.h
        self.steps += 1

    # -- outputs -----------------------------------------------------------------------------

    @property
    def fallen(self) -> bool:
        return self.physics.fallen

    @property
    def fall_reason(self) -> str:
        return self.physics.fall_reason

    def measure(self) -> Measurement:
        """The true state now."""
        return self.physics.measure()

    def sample(self) -> PlantSample:
        """What the sensors report now (seeded noise on angles, rates and ZMP)."""
        m = self.physics.measure()
        positions, velocities, (x, y) = m.positions, m.velocities, m.zmp
        noise = self._noise
        if noise.any:
            positions, velocities = list(positions), list(velocities)
            sp, sv, sz = noise.joint_position_std, noise.joint_velocity_std, noise.zmp_std
            zmp = [x, y]
            for k, rng in enumerate(self._rngs):
                gauss = rng.gauss
                j = 2 * k
                positions[j] += gauss(0.0, sp) if sp else 0.0
                positions[j + 1] += gauss(0.0, sp) if sp else 0.0
                velocities[j] += gauss(0.0, sv) if sv else 0.0
                velocities[j + 1] += gauss(0.0, sv) if sv else 0.0
                plane = self.config.planes[k]
                if sz:  # the plane's coordinate p = sign * (x, y)[axis] gets the noise
                    zmp[plane.axis] += plane.sign * gauss(0.0, sz)
            positions, velocities, (x, y) = tuple(positions), tuple(velocities), tuple(zmp)
        return PlantSample(positions, velocities, (x, y), m.zmp, m.at_support_edge,
                           not self.drive.timed_out(self.time), m.force, m.torque, m.foot)

    def joint_states(self, sample: PlantSample) -> tuple[list[float], list[float]]:
        """(positions, velocities) of the robot joints (``joint_names``) for ``sample``."""
        if self._single:
            return list(sample.positions), list(sample.velocities)
        positions: list[float] = []
        velocities: list[float] = []
        for k, joints in enumerate(self._joints):
            j = 2 * k
            positions.extend(joints.fan_out(sample.positions[j:j + 2], True))
            velocities.extend(joints.fan_out(sample.velocities[j:j + 2], False))
        return positions, velocities


def make_plant(config: PlantConfig, start_time: float = 0.0,
               warn: Callable[[str], Any] | None = None, *, mjcf: str | None = None) -> Plant:
    """The plant ``config`` names: its engine's physics with its drive. MuJoCo is imported only
    for engine mujoco; ``warn``: where MuJoCo's own warnings go (one string each) instead of
    MUJOCO_LOG.TXT in the working directory; ``mjcf``: MJCF text instead of the model file or
    the generated model (robustness studies). ParameterError (one line) when MuJoCo is
    missing or its model is invalid; PlantDivergedError when it blows up while settling."""
    initial = [q for plane in config.planes for q in plane.initial_state[:2]]
    if config.engine == "point_mass":
        from zmp_balance.plants.point_mass import PointMassPhysics

        return Plant(config, PointMassPhysics(config), make_drive(config, initial, start_time),
                     start_time)
    try:
        from zmp_balance.plants.mujoco import mujoco_physics
    except ImportError as error:
        raise ParameterError("engine", config.engine,
                             f"needs the mujoco Python package ({error}); pip install mujoco"
                             ) from None
    physics = mujoco_physics(config, warn, mjcf)
    drive = make_drive(config, physics.measure().positions, start_time)
    physics.attach(drive)
    return Plant(config, physics, drive, start_time)

