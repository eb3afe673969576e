"""The point-mass engine's foot force/torque sensor: the ground reaction on the two masses,
checked against the model's nonlinear ZMP, statics, and Newton-Euler on finite differences
of the masses' positions (an independent derivation of the accelerations)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from zmp_balance.config import plant_config
from zmp_balance.control.model import RobotParameters, nonlinear_zmp
from zmp_balance.control.wrench import zmp_from_wrench
from zmp_balance.plants.plant import make_plant
from zmp_balance.plants.point_mass import ground_wrench

ROBOT = RobotParameters()  # the paper's m1 = 30, m2 = 40 kg, l1 = 1, l2 = 0.5 m


def states(n: int, seed: int = 3):
    rng = random.Random(seed)
    for _ in range(n):
        yield (rng.uniform(-0.4, 0.4), rng.uniform(-1.2, 1.2), rng.uniform(-2, 2),
               rng.uniform(-3, 3), rng.uniform(-10, 10), rng.uniform(-30, 30))


def test_the_zmp_of_the_wrench_is_the_models_nonlinear_zmp():
    standing = 0
    for state in states(500):
        fx, fz, ty = ground_wrench(ROBOT, *state)
        if fz <= 0.0:  # pulled off the floor (fast spin): no ZMP exists
            continue
        standing += 1
        px, py = zmp_from_wrench((fx, 0.0, fz), (0.0, ty, 0.0), height=0.0)
        assert px == pytest.approx(nonlinear_zmp(ROBOT, *state), abs=1e-12)
        assert py == 0.0
    assert standing > 400


def test_at_rest_the_floor_carries_the_weight_under_the_centre_of_mass():
    m1, m2, l1, l2, g = ROBOT.m1, ROBOT.m2, ROBOT.l1, ROBOT.l2, ROBOT.g
    fx, fz, ty = ground_wrench(ROBOT, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert (fx, ty) == (0.0, 0.0)
    assert fz == pytest.approx((m1 + m2) * g, rel=1e-15)  # 686.7 N
    t1, t2 = 0.1, -0.3  # leaning: the weight acts at the CoM's x
    x_com = (m1 * l1 * math.sin(t1) + m2 * (l1 * math.sin(t1) + l2 * math.sin(t1 + t2))) / (m1 + m2)
    fx, fz, ty = ground_wrench(ROBOT, t1, t2, 0.0, 0.0, 0.0, 0.0)
    assert fx == 0.0 and fz == pytest.approx((m1 + m2) * g, rel=1e-15)
    assert -ty / fz == pytest.approx(x_com, abs=1e-15)


def positions(theta1: float, theta2: float) -> np.ndarray:
    """[[x1, z1], [x2, z2]] of the masses from the ankle (forward kinematics)."""
    l1, l2 = ROBOT.l1, ROBOT.l2
    p1 = np.array([l1 * math.sin(theta1), l1 * math.cos(theta1)])
    p2 = p1 + np.array([l2 * math.sin(theta1 + theta2), l2 * math.cos(theta1 + theta2)])
    return np.array([p1, p2])


def test_the_wrench_is_newton_euler_on_finite_differences_of_the_positions():
    masses = np.array([ROBOT.m1, ROBOT.m2])
    delta = 1e-4
    for t1, t2, w1, w2, a1, a2 in states(50, seed=11):
        def at(t, t1=t1, t2=t2, w1=w1, w2=w2, a1=a1, a2=a2):  # under the held accelerations
            return positions(t1 + w1 * t + 0.5 * a1 * t * t, t2 + w2 * t + 0.5 * a2 * t * t)
        r = at(0.0)
        acc = (at(delta) - 2.0 * r + at(-delta)) / (delta * delta)
        f = masses[:, None] * (acc + np.array([0.0, ROBOT.g]))  # per mass: [fx, fz]
        tau_y = float(np.sum(r[:, 1] * f[:, 0] - r[:, 0] * f[:, 1]))  # (r × f)_y, r = (x, 0, z)
        fx, fz, ty = ground_wrench(ROBOT, t1, t2, w1, w2, a1, a2)
        scale = masses.sum() * ROBOT.g  # second differences are good to ~1e-6 of it here
        assert fx == pytest.approx(f[:, 0].sum(), abs=2e-6 * scale)
        assert fz == pytest.approx(f[:, 1].sum(), abs=2e-6 * scale)
        assert ty == pytest.approx(tau_y, abs=2e-6 * scale)


def test_the_sample_carries_the_wrench_in_the_sensor_frame_and_a_standing_foot():
    plant = make_plant(plant_config({
        "initial_state": [0.05, -0.1, 0.2, -0.4], "command_timeout": 10.0}))
    plant.command([3.0, -8.0], 0.0)
    plant.step()
    sample = plant.sample()
    p = plant.physics.planes[0]
    fx, fz, ty = ground_wrench(ROBOT, p.theta1, p.theta2, p.dtheta1, p.dtheta2, 3.0, -8.0)
    assert sample.force == (fx, 0.0, fz)
    assert sample.torque == (0.0, ty, 0.0)
    assert zmp_from_wrench(sample.force, sample.torque) == pytest.approx(sample.zmp, abs=1e-12)
    assert sample.foot.in_contact and not sample.foot.fallen
    assert sample.foot.tilt == 0.0 and sample.foot.slip == 0.0


def test_with_the_linear_zmp_model_the_wrench_stays_the_physical_one():
    config = {"initial_state": [0.1, 0.2, 0.0, 0.0], "zmp_model": "linear"}
    plant = make_plant(plant_config(config))
    sample = plant.sample()
    assert sample.force[2] == pytest.approx((ROBOT.m1 + ROBOT.m2) * ROBOT.g)
    nonlinear = nonlinear_zmp(ROBOT, 0.1, 0.2, 0.0, 0.0, 0.0, 0.0)
    assert -sample.torque[1] / sample.force[2] == pytest.approx(nonlinear, abs=1e-12)
    assert abs(sample.zmp[0] - nonlinear) > 1e-4  # eq. (7) linearises sin θ ≈ θ


def test_with_both_planes_the_wrench_is_the_sagittal_one_with_the_lateral_force_and_y():
    """f = (f_x, −f_p, f_z), τ = (y f_z, τ_y, 0): f_x, f_z, τ_y of the sagittal plane's
    ground wrench, f_p the lateral plane's horizontal force (p = −y), y = −p_lateral; its
    CoP is the ZMP (x, y) exactly."""
    plant = make_plant(plant_config({
        "planes": ["sagittal", "lateral"], "command_timeout": 10.0,
        "initial_state": [0.05, -0.1, 0.2, -0.4],
        "lateral.initial_state": [-0.03, 0.08, -0.1, 0.3]}))
    u = [3.0, -8.0, -2.0, 5.0]
    plant.command(u, 0.0)
    plant.step()
    sample = plant.sample()
    sag, lat = plant.physics.planes
    fx, fz, ty = ground_wrench(ROBOT, *sag.state, u[0], u[1])
    fp, fz_lateral, tp = ground_wrench(ROBOT, *lat.state, u[2], u[3])
    p = nonlinear_zmp(ROBOT, *lat.state, u[2], u[3])
    assert p == pytest.approx(-tp / fz_lateral, rel=1e-12)
    assert sample.force == (fx, -fp, fz)
    assert sample.torque == pytest.approx((-p * fz, ty, 0.0), rel=1e-12)
    assert sample.zmp == pytest.approx((-ty / fz, -p), rel=1e-12)
    assert zmp_from_wrench(sample.force, sample.torque) == pytest.approx(sample.zmp, abs=1e-12)
