"""The tipping foot (point_mass.tipping): the foot rotates about its edge when the ZMP reaches it,
and the robot falls; with the acceleration drive and with servo drives, in either plane."""

from __future__ import annotations

import math

import pytest

from zmp_balance.config import plant_config
from zmp_balance.plants.base import FOOT_POSE, HIP_PUSH
from zmp_balance.plants.plant import Plant, make_plant
from zmp_balance.plants.point_mass import PointMassPhysics
from zmp_balance.plants.tipping import TippingPlane

M1, M2, L1, L2, G = 30.0, 40.0, 1.0, 0.5, 9.81
HEEL, TOE = -0.05, 0.2
TWO = {"planes": ["sagittal", "lateral"]}


def make(**overrides) -> Plant:
    return make_plant(plant_config({"point_mass.tipping": True, **overrides}))


def foot(plant: Plant, k: int = 0) -> TippingPlane:
    """Plane k of the plant: its joints and its tipping foot."""
    physics = plant.physics
    assert isinstance(physics, PointMassPhysics)
    plane = physics.planes[k]
    assert isinstance(plane, TippingPlane)
    return plane


def rigid_tilt_acceleration(theta1: float, theta2: float, pivot: float) -> float:
    """Joints held at rest: the robot is a rigid body pinned at the edge P, so
    φ̈ = g Σ m (x − x_P) / Σ m |r − P|² (point masses)."""
    x1, z1 = L1 * math.sin(theta1), L1 * math.cos(theta1)
    x2, z2 = x1 + L2 * math.sin(theta1 + theta2), z1 + L2 * math.cos(theta1 + theta2)
    torque = G * (M1 * (x1 - pivot) + M2 * (x2 - pivot))
    inertia = M1 * ((x1 - pivot) ** 2 + z1**2) + M2 * ((x2 - pivot) ** 2 + z2**2)
    return torque / inertia


def static_zmp(theta1: float, theta2: float) -> float:
    x1 = L1 * math.sin(theta1)
    x2 = x1 + L2 * math.sin(theta1 + theta2)
    return (M1 * x1 + M2 * x2) / (M1 + M2)


def test_the_tipping_physics_has_a_hip_to_push_and_a_foot_pose():
    plant = make()
    assert plant.capabilities == frozenset({HIP_PUSH, FOOT_POSE})
    assert plant.foot_pose() == (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


def test_tilt_acceleration_is_the_gravity_moment_over_the_inertia_about_the_edge():
    theta1, theta2 = 0.3, -0.2
    plant = make(initial_state=[theta1, theta2, 0.0, 0.0])
    assert foot(plant).tilt_acceleration(TOE, 0.0, 0.0) == pytest.approx(
        rigid_tilt_acceleration(theta1, theta2, TOE), rel=1e-12)
    # About the heel, leaning back: negative (the toe lifts).
    back = make(initial_state=[-0.3, 0.0, 0.0, 0.0])
    assert foot(back).tilt_acceleration(HEEL, 0.0, 0.0) < 0.0


def test_leaning_past_the_toe_without_control_tips_about_it_and_falls():
    plant = make(initial_state=[0.3, 0.0, 0.0, 0.0])
    f = foot(plant)
    plant.step()
    assert f.pivot == TOE and f.phi > 0.0
    assert f.zmp() == TOE  # clamped at the edge while the foot rotates
    sample = plant.sample()
    assert sample.zmp == (TOE, 0.0)
    assert sample.at_support_edge and sample.foot.tilt == f.phi and not sample.foot.fallen
    # The floor pushes at the edge: the sensor's moment gives that CoP.
    assert -sample.torque[1] / sample.force[2] == pytest.approx(TOE, rel=1e-15)
    for _ in range(1000):  # φ̈ ≈ 1.1 rad/s² and growing: 0.2 rad within about 0.6 s
        plant.step()
    assert plant.fallen and f.max_tilt > f.fall_tilt
    assert plant.fall_reason == "the foot tipped about its toe past 0.2 rad"
    sample = plant.sample()
    assert sample.foot.fallen
    frozen = (f.theta1, f.phi)
    steps = plant.steps
    for _ in range(100):  # the state is frozen once fallen, the time goes on
        plant.step()
    assert (f.theta1, f.phi) == frozen and plant.steps == steps + 100
    assert not plant.push_joints(0, (1.0, 0.0)) and not plant.push_hip(0, 1.0)


def test_inside_the_foot_it_is_the_bolted_engine_step_for_step():
    params = {"initial_state": [0.02, -0.01, 0.05, -0.1]}
    tipping, bolted = make(**params), make_plant(plant_config(params))
    for k in range(400):
        u = [0.2 * math.sin(0.03 * k), -0.5 * math.cos(0.05 * k)]
        for plant in (tipping, bolted):
            plant.command(u, plant.time)
            plant.step()
        b = bolted.physics.planes[0]
        assert HEEL < b.zmp() < TOE
        assert foot(tipping).state == b.state
        # Two formulas for one ZMP: nonlinear_zmp and the ground wrench's.
        assert foot(tipping).zmp() == pytest.approx(b.zmp(), rel=1e-12, abs=1e-15)
    assert foot(tipping).tips == 0 and foot(tipping).phi == 0.0


def test_a_brief_tip_lands_flat_and_keeps_the_joint_rates():
    # Upright at rest, one period of a large forward-leaning acceleration: the flat-foot ZMP
    # goes behind the heel (−d1 u1 < −0.05), the toe lifts, then the foot falls back flat.
    plant = make()
    f = foot(plant)
    plant.command([-1.0, 0.0], 0.0)  # ZMP = −d1 u1 ... = +0.17 m: inside
    plant.step()
    assert f.pivot is None
    plant.command([1.0, 0.0], plant.time)  # ZMP = −0.17 m: past the heel
    plant.step()
    assert f.pivot == HEEL and f.phi < 0.0 and f.tips == 1
    plant.command([0.0, 0.0], plant.time)
    for _ in range(2000):
        plant.step()
        if f.pivot is None:
            break
    assert f.pivot is None and f.phi == 0.0 and f.dphi == 0.0 and not plant.fallen


def test_fall_tilt_is_checked():
    with pytest.raises(ValueError, match="fall_tilt"):
        TippingPlane(plant_config({}).sagittal, 0, fall_tilt=0.0)


def test_a_hip_push_gives_m1_the_impulse_over_m1_and_leaves_m2_at_rest():
    # Hand (upright): Δθ̇1 = J / (m1 l1) = 12 / 30, Δθ̇2 = −(l1 + l2)/l2 Δθ̇1 = −3 Δθ̇1.
    plant = make()
    assert plant.push_hip(0, 12.0)
    f = foot(plant)
    assert (f.dtheta1, f.dtheta2) == pytest.approx((0.4, -1.2), rel=1e-12)
    assert not plant.push_hip(0, math.nan) and plant.pushes == 1
    # Leaning (θ1 = 0.1, θ2 = 0.2), from rest; physics, not the mass matrix: (a) the ankle's
    # reaction has no moment about the ankle, so the masses' angular momentum about it grows by
    # the impulse's moment, Σ m (z Δẋ − x Δż) = J z1; (b) m2 hangs on a massless link pinned at
    # m1, which passes only a force along the link: m2's velocity normal to it stays 0.
    t1, t2, impulse = 0.1, 0.2, 12.0
    leaning = make(initial_state=[t1, t2, 0.0, 0.0])
    assert leaning.push_hip(0, impulse)
    w1, w2 = foot(leaning).dtheta1, foot(leaning).dtheta2
    a2 = t1 + t2
    x1, z1 = L1 * math.sin(t1), L1 * math.cos(t1)
    x2, z2 = x1 + L2 * math.sin(a2), z1 + L2 * math.cos(a2)
    dx1, dz1 = L1 * math.cos(t1) * w1, -L1 * math.sin(t1) * w1
    dx2, dz2 = dx1 + L2 * math.cos(a2) * (w1 + w2), dz1 - L2 * math.sin(a2) * (w1 + w2)
    momentum = M1 * (z1 * dx1 - x1 * dz1) + M2 * (z2 * dx2 - x2 * dz2)
    assert momentum == pytest.approx(impulse * z1, rel=1e-12)
    assert dx2 * math.cos(a2) - dz2 * math.sin(a2) == pytest.approx(0.0, abs=1e-12)
    # One plane: nothing to push sideways.
    assert not plant.push_hip(1, 12.0) and plant.pushes == 1


def test_foot_pose_rotates_the_sole_about_the_edge():
    plant = make(initial_state=[0.3, 0.0, 0.0, 0.0])
    assert plant.foot_pose() == (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)  # flat
    for _ in range(200):
        plant.step()
    f = foot(plant)
    phi = f.phi
    assert f.pivot == TOE and 0.0 < phi < f.fall_tilt
    x, y, z, w, qx, qy, qz = plant.foot_pose()
    # The sole origin (under the ankle) stays 0.2 m from the toe, on the line pitched by φ.
    assert math.hypot(TOE - x, z) == pytest.approx(TOE, rel=1e-12)
    assert math.atan2(z, TOE - x) == pytest.approx(phi, rel=1e-12)
    # Rotation by φ about +y (REP 103: pitch forward positive).
    assert (w, qx, qy, qz) == pytest.approx((math.cos(phi / 2), 0.0, math.sin(phi / 2), 0.0))
    assert y == 0.0


# -- servo drives on the tipping foot ----------------------------------------------------------


@pytest.mark.parametrize("bandwidth", [5.0, 20.0])  # one midpoint substep per step, three
@pytest.mark.parametrize("interface", ["position", "velocity"])
def test_inside_the_foot_a_servo_moves_it_as_the_bolted_engine_step_for_step(interface,
                                                                               bandwidth):
    """A servo's law depends on time (the setpoint is interpolated between arrivals every
    2 ms) and state; on a flat foot the tipping plane integrates it as the bolted one."""
    params = {"command_interface": interface, "servo.bandwidth_hz": [bandwidth, bandwidth],
              "initial_state": [0.02, -0.01, 0.0, 0.0], "command_timeout": 10.0}
    tipping, bolted = make(**params), make_plant(plant_config(params))
    # θ = θ0 + A (1 − cos ωt): starts at rest; the ZMP swings by a few cm, inside the foot.
    amplitude, omega = (0.01, 0.02), (math.pi, 2 * math.pi)
    for k in range(600):
        if k % 2 == 0:  # setpoints at 500 Hz, the drive interpolates between them
            t = k * 1e-3
            if interface == "position":
                s = [q0 + a * (1.0 - math.cos(w * t))
                     for q0, a, w in zip((0.02, -0.01), amplitude, omega, strict=True)]
            else:
                s = [a * w * math.sin(w * t) for a, w in zip(amplitude, omega, strict=True)]
            for plant in (tipping, bolted):
                plant.command(s, t)
        for plant in (tipping, bolted):
            plant.step()
        assert foot(tipping).state == bolted.physics.planes[0].state
        assert foot(tipping).zmp() == pytest.approx(bolted.physics.planes[0].zmp(), rel=1e-12,
                                                    abs=1e-15)
    assert foot(tipping).tips == 0
    assert abs(foot(tipping).dtheta1) > 1e-3  # it moved


def test_a_position_drive_leans_the_robot_within_the_foot_and_holds_it_there():
    """The drive leans the robot slowly (setpoints every 2 ms along a 2 s cosine ramp, the
    drive interpolating) to θ = (0.1, −0.1) and holds it: the foot stays flat and, at rest,
    the ZMP is under the point masses' centre of mass (0.0998 m, inside [−0.05, 0.2])."""
    target = (0.1, -0.1)
    plant = make(command_interface="position", command_timeout=10.0)
    f = foot(plant)
    for k in range(1500):  # 3 s: 2 s ramp, 1 s hold
        t = k * 2e-3
        ramp = 0.5 * (1.0 - math.cos(math.pi * min(t / 2.0, 1.0)))
        plant.command([ramp * target[0], ramp * target[1]], t)
        plant.advance_to(t + 2e-3)
    assert f.tips == 0 and f.phi == 0.0 and not plant.fallen
    assert (f.theta1, f.theta2) == pytest.approx(target, abs=1e-9)
    expected = static_zmp(*target)
    assert expected == pytest.approx(0.0998, abs=1e-4)
    s = plant.sample()
    assert s.zmp[0] == pytest.approx(expected, abs=1e-9)
    assert s.force[2] == pytest.approx((M1 + M2) * G, rel=1e-9)
    assert not s.at_support_edge and s.foot.tilt == 0.0


def test_a_position_drive_holding_a_lean_past_the_toe_tips_as_a_rigid_body():
    """The joints held at their initial angles by the drive (no setpoint yet: it holds them):
    the robot tips about the toe as one rigid body, the joints unmoved relative to the foot."""
    # 5 Hz: one midpoint substep per physics step, so φ̈ is the first substep's, at φ = 0.
    plant = make(command_interface="position", initial_state=[0.3, -0.2, 0.0, 0.0],
                 **{"servo.bandwidth_hz": [5.0, 5.0]})
    f = foot(plant)
    plant.step()
    assert f.pivot == TOE and f.tips == 1
    assert f.ddphi == pytest.approx(rigid_tilt_acceleration(0.3, -0.2, TOE), rel=1e-12)
    while not plant.fallen and plant.time < 2.0:
        plant.step()
    assert plant.fallen and "toe" in plant.fall_reason
    # The drive sees only its joint: it held θ (relative to the foot) while the foot tipped.
    assert (f.theta1, f.theta2) == pytest.approx((0.3, -0.2), abs=1e-12)


# -- the lateral foot ------------------------------------------------------------------------


def test_the_lateral_foot_tips_about_its_outer_edge_and_the_zmp_is_there_in_y():
    """Rolled past the lateral edge p = 0.05 (y = −0.05: a positive roll leans to −y), joints
    at rest: the foot tips about that edge with the rigid body's φ̈, the sagittal plane stays
    flat, the ZMP is (sagittal, −0.05) and the robot falls sideways."""
    plant = make(**TWO, **{"lateral.initial_state": [0.1, 0.0, 0.0, 0.0]})
    lateral = foot(plant, 1)
    plant.step()
    assert lateral.pivot == 0.05 and foot(plant).pivot is None
    assert lateral.ddphi == pytest.approx(rigid_tilt_acceleration(0.1, 0.0, 0.05), rel=1e-12)
    s = plant.sample()
    assert s.zmp == (0.0, -0.05) and s.at_support_edge
    assert s.foot.tilt == pytest.approx(lateral.phi, rel=1e-15) and s.foot.tilt > 0.0
    # The sensor's wrench: τ_x / f_z is the ZMP y.
    assert s.torque[0] / s.force[2] == pytest.approx(-0.05, rel=1e-15)
    while not plant.fallen and plant.time < 3.0:
        plant.step()
    assert plant.fallen and plant.sample().foot.fallen
    assert plant.fall_reason == "the foot tipped about its inner or outer edge past 0.2 rad"
    assert foot(plant).phi == 0.0


def test_a_hip_push_along_y_rolls_the_lateral_plane():
    """+y at the hip: p = −y, so the lateral plane gets the hip push of −J (upright:
    Δφ̇1 = −J / (m1 l1), Δφ̇2 = −3 Δφ̇1); the sagittal plane is untouched."""
    plant = make(**TWO)
    assert plant.push_hip(1, 12.0)
    lateral = foot(plant, 1)
    assert (lateral.dtheta1, lateral.dtheta2) == pytest.approx((-0.4, 1.2), rel=1e-12)
    assert (foot(plant).dtheta1, foot(plant).dtheta2) == (0.0, 0.0)
    assert plant.pushes == 1
