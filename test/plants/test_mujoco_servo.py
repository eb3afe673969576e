"""engine mujoco with position / velocity drives (MujocoPhysics x ServoDrive): the gains from
the bandwidth and the hinge inertias worked out by hand, and the hinge torques are the drive's
law (no computed torque, no model inside)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

pytest.importorskip("mujoco")

from zmp_balance.config import plant_config
from zmp_balance.errors import ParameterError
from zmp_balance.plants.drives import ServoDrive, make_drive
from zmp_balance.plants.mujoco import MujocoPhysics, mujoco_physics, robot_mjcf
from zmp_balance.plants.plant import Plant

# The generated robot (robot.* defaults): m1 = 30 kg at l1 = 1 m, m2 = 40 kg at 0.5 m above it,
# solid spheres of radii 0.1 and 0.15 m, rotor armature 0.2 and 0.1 kg m² (plants/mujoco.py).
ANKLE_INERTIA = 30 * 1.0**2 + 0.4 * 30 * 0.1**2 + 40 * 1.5**2 + 0.4 * 40 * 0.15**2 + 0.2
WAIST_INERTIA = 40 * 0.5**2 + 0.4 * 40 * 0.15**2 + 0.1


def make(interface: str, bandwidth: float = 2.0, heavy_foot: bool = False,
         **extra) -> Plant:
    config = plant_config({"engine": "mujoco", "command_interface": interface,
                                          "servo.bandwidth_hz": [bandwidth, bandwidth],
                                          "command_timeout": 10.0, **extra})
    mjcf = None
    if heavy_foot:  # 5000 times the foot's mass and inertia: the foot does not move
        mjcf = robot_mjcf(config)
        head, tail = mjcf.split('mass="0.2"', 1)
        inertia = tail.split('diaginertia="', 1)[1].split('"', 1)[0]
        heavy = " ".join(repr(5000 * float(x)) for x in inertia.split())
        mjcf = head + 'mass="1000.0"' + tail.replace(inertia, heavy, 1)
    physics = mujoco_physics(config, mjcf=mjcf)  # as make_plant, with the MJCF text
    drive = make_drive(config, physics.measure().positions)
    assert isinstance(drive, ServoDrive)
    physics.attach(drive)
    return Plant(config, physics, drive)


def physics(plant: Plant) -> MujocoPhysics:
    assert isinstance(plant.physics, MujocoPhysics)
    return plant.physics


def state(plant: Plant) -> tuple[float, float, float, float]:
    m = plant.measure()
    return (*m.positions, *m.velocities)  # type: ignore[return-value]


def test_gains_come_from_the_bandwidth_and_the_hinge_inertia():
    plant = physics(make("position", 2.0))
    omega = 2.0 * math.pi * 2.0
    assert plant.inertia == pytest.approx((ANKLE_INERTIA, WAIST_INERTIA), rel=1e-9)
    assert plant.kp == pytest.approx((ANKLE_INERTIA * omega**2, WAIST_INERTIA * omega**2))
    assert plant.kd == pytest.approx((1.4 * omega * ANKLE_INERTIA, 1.4 * omega * WAIST_INERTIA))
    velocity = physics(make("velocity", 10.0))
    assert velocity.kd == pytest.approx((ANKLE_INERTIA * 20 * math.pi,
                                         WAIST_INERTIA * 20 * math.pi))
    given = physics(make("position", 2.0, **{"mujoco.servo_kp": [1000.0, 0.0],
                                             "mujoco.servo_kd": [0.0, 50.0]}))
    assert given.kp[0] == 1000.0 and given.kd[1] == 50.0
    assert given.kp[1] == pytest.approx(WAIST_INERTIA * omega**2)


@pytest.mark.parametrize("interface", ["position", "velocity"])
def test_hinge_torques_are_the_drive_law(interface):
    """The drive's law with its damping term implicit: −k_d θ̇ at the END of each step (the
    start decides saturation, then the limit without damping)."""
    plant = make(interface)
    engine = physics(plant)
    target = (0.01, -0.02) if interface == "position" else (0.05, -0.1)
    plant.command(target, plant.time)  # the first arrival: no interpolation
    saturated = 0
    for _ in range(20):
        theta1, theta2, dtheta1, dtheta2 = state(plant)
        plant.step()
        theta, rate, after = (theta1, theta2), (dtheta1, dtheta2), state(plant)[2:]
        for j in range(2):
            spring = engine.kp[j] * (target[j] - theta[j]) if interface == "position" \
                else engine.kd[j] * target[j]
            limit = plant.config.mujoco.torque_limits[j]
            start = spring - engine.kd[j] * rate[j]
            if abs(start) > limit:
                saturated += 1
                want = math.copysign(limit, start)
            else:
                want = spring - engine.kd[j] * after[j]
            assert engine.tau[j] == pytest.approx(want, rel=1e-9, abs=1e-9)
            assert abs(engine.tau[j]) <= limit * (1 + 1e-9) + engine.kd[j] * 1e-6
    assert saturated < 40
    assert plant.drive.commands == 1 and not plant.command([math.nan, 0.0], plant.time)


# The two-link robot's mass matrix at θ = 0 worked out by hand (foot held by the floor):
# M_aw = m2 l2 (l1 + l2) + I_sphere2; the hinge diagonals as above. Gravity's linearised
# (destabilising) stiffness about upright: G = g [[m1 l1 + m2 (l1 + l2), m2 l2], [m2 l2, m2 l2]].
MASS = np.array([[ANKLE_INERTIA, 40 * 0.5 * 1.5 + 0.4 * 40 * 0.15**2],
                 [40 * 0.5 * 1.5 + 0.4 * 40 * 0.15**2, WAIST_INERTIA]])
GRAVITY = 9.81 * np.array([[30 * 1.0 + 40 * 1.5, 40 * 0.5], [40 * 0.5, 40 * 0.5]])


def _gains(interface: str, omega: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    diag = np.diag(np.diag(MASS))
    if interface == "position":
        return diag * omega**2, diag * 2 * zeta * omega
    return np.zeros((2, 2)), diag * omega


def linear_response(interface: str, omega: float, zeta: float, step: np.ndarray,
                    times: np.ndarray) -> np.ndarray:
    """θ(t) (position) or θ̇(t) (velocity) of the linearised two-link robot (foot held) under
    the two drives (gains I_j ω², 2ζωI_j or I_j ω on the hand-computed diagonal) after a
    setpoint step at t = 0 from rest: the continuous ODE M θ̈ = k_p (r − θ) + k_d (w − θ̇)
    + G θ (w = 0 for position, r = θ for velocity), solved exactly (matrix exponential)."""
    kp, kd = _gains(interface, omega, zeta)
    inv = np.linalg.inv(MASS)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [inv @ (GRAVITY - kp), -inv @ kd]])
    b = np.vstack([np.zeros((2, 2)), inv @ (kp if interface == "position" else kd)])
    aug = np.zeros((6, 6))
    aug[:4, :4], aug[:4, 4:] = a, b
    out = slice(0, 2) if interface == "position" else slice(2, 4)
    return np.array([(scipy.linalg.expm(aug * t) @ np.concatenate([np.zeros(4), step]))[out]
                     for t in times])


def stepped_response(interface: str, omega: float, zeta: float, step: np.ndarray, h: float,
                     n: int) -> np.ndarray:
    """The same ODE stepped as the plant claims to: semi-implicit Euler with the damping
    implicit, (M + h k_d) Δθ̇ = h [k_p (r − θ_n) + k_d (w − θ̇_n) + G θ_n], θ += h θ̇_{n+1}."""
    kp, kd = _gains(interface, omega, zeta)
    lhs = MASS + h * kd
    theta, rate, out = np.zeros(2), np.zeros(2), []
    for _ in range(n):
        r, w = (step, 0.0) if interface == "position" else (theta, step)
        rate = rate + np.linalg.solve(lhs, h * (kp @ (r - theta) + kd @ (w - rate)
                                                 + GRAVITY @ theta))
        theta = theta + h * rate
        out.append(theta.copy() if interface == "position" else rate.copy())
    return np.array(out)


@pytest.mark.parametrize(("interface", "bandwidth"), [("position", 20.0), ("velocity", 20.0),
                                                      ("position", 100.0),
                                                      ("velocity", 100.0)])
def test_a_setpoint_step_follows_the_drive_bandwidth(interface, bandwidth):
    """A small setpoint step on both hinges of the standing robot follows the linear two-link
    response of drives at that bandwidth: stepped as the plant says (damping implicit) within
    0.5 %, the continuous one within the discretisation's error (backward Euler on ω h). The
    foot is 5000 times heavier here so that the floor's compliance (its stiffness scales with
    the foot's mass) does not move the ankle's reference."""
    plant = make(interface, bandwidth, heavy_foot=True, **{"servo.interpolation": "hold"})
    # Small enough that the drive torques stay far from the limits (k_p Δr, k_d Δw < 200 N m).
    scale = 20.0 / bandwidth
    step = np.array([5e-5, -8e-5]) * scale**2 if interface == "position" \
        else np.array([5e-3, -8e-3]) * scale
    start = np.array(state(plant)[:2] if interface == "position" else state(plant)[2:])
    plant.command(list(start + step), plant.time)
    omega, zeta = 2 * math.pi * bandwidth, plant.config.drive.damping_ratio
    n = round(6 / omega / plant.h)  # six time constants
    got = []
    for _ in range(n):
        plant.step()
        now = np.array(state(plant))
        got.append((now[:2] if interface == "position" else now[2:]) - start)
        assert max(abs(t) for t in physics(plant).tau) < 200.0  # far from the limits: linear
    got = np.array(got)
    stepped = stepped_response(interface, omega, zeta, step, plant.h, n)
    assert np.max(np.abs(got - stepped), axis=0) / np.abs(step) == pytest.approx(
        [0.0, 0.0], abs=0.005)
    exact = linear_response(interface, omega, zeta, step, plant.h * np.arange(1, n + 1))
    # Backward-Euler damping at ω h = 0.13 (20 Hz) or 0.63 (100 Hz) vs the continuous ODE.
    error = np.max(np.abs(got - exact), axis=0) / np.abs(step)
    assert error == pytest.approx([0.0, 0.0], abs=0.2 if bandwidth == 20.0 else 0.3)


def test_the_drives_hold_the_light_foot_flat():
    """The default robot (0.2 kg foot) at the default 20 Hz drives, a small setpoint step:
    no chatter (explicit damping grew x2 a step against the foot and fell within 1 s)."""
    for interface, step in (("position", (1e-4, -1e-4)), ("velocity", (5e-3, -5e-3))):
        plant = make(interface, 20.0)
        engine = physics(plant)
        tilt0 = engine.foot_state().tilt
        start = state(plant)
        if interface == "position":
            plant.command([start[0] + step[0], start[1] + step[1]], plant.time)
        else:
            plant.command(list(step), plant.time)
        rates = []
        for _ in range(1000):
            plant.step()
            rates.append(state(plant)[2:])
            assert max(abs(t) for t in engine.tau) < 0.5 * min(plant.config.mujoco.torque_limits)
        assert abs(engine.foot_state().tilt - tilt0) < 1e-5  # rad
        assert not plant.fallen
        # No period-2 chatter: the rate never reverses by more than the step from one physics
        # step to the next.
        jumps = np.abs(np.diff(np.array(rates), axis=0))
        assert np.max(jumps) < 0.5 * max(abs(x) for x in step) * (1 if interface ==
                                                                  "velocity" else 125.0)


def test_a_position_drive_too_stiff_for_the_step_is_refused():
    """Explicit stiffness on the light foot: h k_p ≤ k_d, i.e. ω h ≤ 2ζ (223 Hz at ζ 0.7 and
    1 kHz physics); the velocity drive has no such bound."""
    limit = 0.7 / (math.pi * 1e-3)
    make("position", 0.99 * limit)
    with pytest.raises(ParameterError, match=r"'servo.bandwidth_hz' = \[225.0, 225.0\].*"
                                             r"<= 222.8 Hz"):
        make("position", 225.0)
    make("velocity", 1000.0)
    with pytest.raises(ParameterError, match=r"'mujoco.servo_kp'.*k_p <= k_d"):
        make("position", 2.0, **{"mujoco.servo_kp": [1000.0, 0.0],
                                 "mujoco.servo_kd": [0.5, 0.0]})
