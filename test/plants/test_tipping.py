"""TippingPlant: the foot rotates about its edge when the ZMP reaches it, and the robot falls."""

from __future__ import annotations

import math

import pytest

from zmp_balance.config import plant_config
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.point_mass import PlantSimulator
from zmp_balance.plants.tipping import TippingPlant


def _config(**overrides) -> PlantConfig:
    return plant_config(overrides)


def test_tilt_acceleration_is_the_gravity_moment_over_the_inertia_about_the_edge():
    # At rest, joints held (u = 0), leaning past the toe: the robot is a rigid body pinned at the
    # toe P, so φ̈ = g Σ m (x − x_P) / Σ m |r − P|² (hand formula, point masses).
    theta1, theta2 = 0.3, -0.2
    plant = TippingPlant(_config(initial_state=[theta1, theta2, 0.0, 0.0]))
    m1, m2, l1, l2, g, xp = 30.0, 40.0, 1.0, 0.5, 9.81, 0.2
    x1, z1 = l1 * math.sin(theta1), l1 * math.cos(theta1)
    x2, z2 = x1 + l2 * math.sin(theta1 + theta2), z1 + l2 * math.cos(theta1 + theta2)
    torque = g * (m1 * (x1 - xp) + m2 * (x2 - xp))
    inertia = m1 * ((x1 - xp) ** 2 + z1**2) + m2 * ((x2 - xp) ** 2 + z2**2)
    assert plant.tilt_acceleration(xp, 0.0, 0.0) == pytest.approx(torque / inertia, rel=1e-12)
    # About the heel, leaning back: negative (the toe lifts).
    back = TippingPlant(_config(initial_state=[-0.3, 0.0, 0.0, 0.0]))
    assert back.tilt_acceleration(-0.05, 0.0, 0.0) < 0.0


def test_leaning_past_the_toe_without_control_tips_about_it_and_falls():
    plant = TippingPlant(_config(initial_state=[0.3, 0.0, 0.0, 0.0]))
    plant.step()
    assert plant.pivot == 0.2 and plant.phi > 0.0
    assert plant.zmp() == 0.2  # clamped at the edge while the foot rotates
    sample = plant.sample()
    assert sample.at_support_edge and sample.foot.tilt == plant.phi and not sample.foot.fallen
    for _ in range(1000):  # φ̈ ≈ 1.1 rad/s² and growing: 0.2 rad within about 0.6 s
        plant.step()
    assert plant.fallen and plant.max_tilt > plant.fall_tilt
    sample = plant.sample()
    assert sample.foot.fallen
    frozen = (plant.theta1, plant.phi)
    for _ in range(100):  # the state is frozen once fallen
        plant.step()
    assert (plant.theta1, plant.phi) == frozen and not plant.push(1.0, 0.0)


def test_inside_the_foot_it_is_the_bolted_engine_step_for_step():
    config = _config(initial_state=[0.02, -0.01, 0.05, -0.1])
    tipping, bolted = TippingPlant(config), PlantSimulator(config)
    for k in range(400):
        u = (0.2 * math.sin(0.03 * k), -0.5 * math.cos(0.05 * k))
        for plant in (tipping, bolted):
            plant.command(*u, plant.time)
            plant.step()
        assert -0.05 < bolted.zmp() < 0.2
        assert (tipping.theta1, tipping.theta2, tipping.dtheta1, tipping.dtheta2) == (
            bolted.theta1, bolted.theta2, bolted.dtheta1, bolted.dtheta2)
        assert tipping.zmp() == pytest.approx(bolted.zmp(), rel=1e-12, abs=1e-15)  # two formulas
    assert tipping.tips == 0 and tipping.phi == 0.0


def test_a_brief_tip_lands_flat_and_keeps_the_joint_rates():
    # Upright at rest, one period of a large forward-leaning acceleration: the flat-foot ZMP
    # goes behind the heel (−d1 u1 < −0.05), the toe lifts, then the foot falls back flat.
    plant = TippingPlant(_config())
    plant.command(-1.0, 0.0, 0.0)  # ZMP = −d1 u1 ... = +0.17 m: inside
    plant.step()
    assert plant.pivot is None
    plant.command(1.0, 0.0, plant.time)  # ZMP = −0.17 m: past the heel
    plant.step()
    assert plant.pivot == -0.05 and plant.phi < 0.0 and plant.tips == 1
    plant.command(0.0, 0.0, plant.time)
    for _ in range(2000):
        plant.step()
        if plant.pivot is None:
            break
    assert plant.pivot is None and plant.phi == 0.0 and plant.dphi == 0.0 and not plant.fallen


def test_fall_tilt_is_checked():
    with pytest.raises(ValueError, match="fall_tilt"):
        TippingPlant(_config(), fall_tilt=0.0)


def test_a_hip_push_gives_m1_the_impulse_over_m1_and_leaves_m2_at_rest():
    # Hand (upright): Δθ̇1 = J / (m1 l1) = 12 / 30, Δθ̇2 = −(l1 + l2)/l2 Δθ̇1 = −3 Δθ̇1.
    plant = TippingPlant(_config())
    assert plant.push_hip(12.0)
    assert (plant.dtheta1, plant.dtheta2) == pytest.approx((0.4, -1.2), rel=1e-12)
    assert not plant.push_hip(math.nan) and plant.pushes == 1
    # Leaning (θ1 = 0.1, θ2 = 0.2), from rest; physics, not the mass matrix: (a) the ankle's
    # reaction has no moment about the ankle, so the masses' angular momentum about it grows by
    # the impulse's moment, Σ m (z Δẋ − x Δż) = J z1; (b) m2 hangs on a massless link pinned at
    # m1, which passes only a force along the link: m2's velocity normal to it stays 0.
    t1, t2, m1, m2, l1, l2, impulse = 0.1, 0.2, 30.0, 40.0, 1.0, 0.5, 12.0
    leaning = TippingPlant(_config(initial_state=[t1, t2, 0.0, 0.0]))
    assert leaning.push_hip(impulse)
    w1, w2 = leaning.dtheta1, leaning.dtheta2
    a2 = t1 + t2
    x1, z1 = l1 * math.sin(t1), l1 * math.cos(t1)
    x2, z2 = x1 + l2 * math.sin(a2), z1 + l2 * math.cos(a2)
    dx1, dz1 = l1 * math.cos(t1) * w1, -l1 * math.sin(t1) * w1
    dx2, dz2 = dx1 + l2 * math.cos(a2) * (w1 + w2), dz1 - l2 * math.sin(a2) * (w1 + w2)
    momentum = m1 * (z1 * dx1 - x1 * dz1) + m2 * (z2 * dx2 - x2 * dz2)
    assert momentum == pytest.approx(impulse * z1, rel=1e-12)
    assert dx2 * math.cos(a2) - dz2 * math.sin(a2) == pytest.approx(0.0, abs=1e-12)


def test_foot_pose_rotates_the_sole_about_the_edge():
    plant = TippingPlant(_config(initial_state=[0.3, 0.0, 0.0, 0.0]))
    assert plant.foot_pose() == (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)  # flat
    for _ in range(200):
        plant.step()
    phi = plant.phi
    assert plant.pivot == 0.2 and 0.0 < phi < plant.fall_tilt
    x, y, z, w, qx, qy, qz = plant.foot_pose()
    # The sole origin (under the ankle) stays 0.2 m from the toe, on the line pitched by φ.
    assert math.hypot(0.2 - x, z) == pytest.approx(0.2, rel=1e-12)
    assert math.atan2(z, 0.2 - x) == pytest.approx(phi, rel=1e-12)
    # Rotation by φ about +y (REP 103: pitch forward positive).
    assert (w, qx, qy, qz) == pytest.approx((math.cos(phi / 2), 0.0, math.sin(phi / 2), 0.0))
    assert y == 0.0
