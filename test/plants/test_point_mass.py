"""The point-mass plant (physics point_mass x acceleration drive) without ROS: exact kinematics,
limits, command timeout, pushes, the ZMP it reports, noise, real-time catch-up, both planes and
joint groups."""

from __future__ import annotations

import math
import random
import statistics

import pytest

from zmp_balance.config import plant_config
from zmp_balance.plants.base import FOOT_POSE, HIP_PUSH
from zmp_balance.plants.plant import MAX_CATCH_UP, Plant, make_plant
from zmp_balance.plants.point_mass import PointMassPhysics, PointMassPlane

H = 1e-3
M1, M2, L1, L2, G = 30.0, 40.0, 1.0, 0.5, 9.81
TWO = {"planes": ["sagittal", "lateral"]}


def make(**overrides) -> Plant:
    return make_plant(plant_config(overrides), start_time=0.0)


def plane(plant: Plant, k: int = 0) -> PointMassPlane:
    """Plane k's point masses (their state, the acceleration in force, the ZMP)."""
    physics = plant.physics
    assert isinstance(physics, PointMassPhysics)
    return physics.planes[k]


def advance(plant: Plant, until: float, period: float = 1e-3) -> None:
    """Call advance_to like a timer at 1 kHz up to ``until`` (one call would be a stall)."""
    t = plant.time
    while t < until - 1e-12:
        t = min(until, t + period)
        plant.advance_to(t)


def run(plant: Plant, seconds: float, command=None) -> None:
    """Step the plant ``seconds``, re-sending ``command`` every step."""
    for _ in range(round(seconds / H)):
        if command is not None:
            plant.command(command, plant.time)
        plant.step()


def test_the_plant_is_point_masses_with_an_acceleration_drive_and_no_options():
    plant = make()
    assert isinstance(plant.physics, PointMassPhysics)
    assert plant.drive.interface == "acceleration"
    assert plant.joint_names == ("ankle_pitch", "waist_pitch")
    # A bolted foot has no free body to push and no pose.
    assert plant.capabilities == frozenset()
    assert HIP_PUSH not in plant.capabilities and FOOT_POSE not in plant.capabilities
    assert not plant.push_hip(0, 10.0) and plant.pushes == 0
    assert plant.foot_pose() is None


def test_a_held_command_is_integrated_exactly():
    plant = make(initial_state=[0.01, -0.02, 0.3, -0.1], command_timeout=10.0)
    plant.command([2.0, -5.0], 0.0)
    advance(plant, 0.25)
    t = plant.time
    p = plane(plant)
    assert t == pytest.approx(0.25)
    assert plant.steps == 250
    assert p.theta1 == pytest.approx(0.01 + 0.3 * t + 0.5 * 2.0 * t * t, abs=1e-12)
    assert p.theta2 == pytest.approx(-0.02 - 0.1 * t - 0.5 * 5.0 * t * t, abs=1e-12)
    assert p.dtheta1 == pytest.approx(0.3 + 2.0 * t, abs=1e-12)
    assert p.dtheta2 == pytest.approx(-0.1 - 5.0 * t, abs=1e-12)
    m = plant.measure()
    assert m.positions == (p.theta1, p.theta2) and m.velocities == (p.dtheta1, p.dtheta2)


def test_commands_are_clipped_to_the_acceleration_limits_and_nan_is_rejected():
    plant = make(acceleration_limits=[10.0, 30.0], command_timeout=10.0)
    drive = plant.drive
    assert plant.command([100.0, -100.0], 0.0)
    assert drive.commands_clipped == 1 and drive.commands == 1
    plant.step()
    assert (plane(plant).a1, plane(plant).a2) == (10.0, -30.0)
    assert not plant.command([math.nan, 0.0], plant.time)
    assert not plant.command([0.0, math.inf], plant.time)
    assert drive.commands_rejected == 2 and drive.commands == 1
    plant.step()
    assert (plane(plant).a1, plane(plant).a2) == (10.0, -30.0)  # the previous one in force


def test_a_joint_stops_at_its_position_limit_and_can_leave_it():
    plant = make(joint_position_limits=[-0.1, 0.1, -1.5, 1.5], command_timeout=10.0)
    run(plant, 1.0, command=[5.0, 0.0])  # reaches 0.1 rad after 0.2 s
    p = plane(plant)
    assert p.theta1 == 0.1 and p.dtheta1 == 0.0 and p.a1 == 0.0
    run(plant, 0.1, command=[-5.0, 0.0])
    assert p.theta1 == pytest.approx(0.1 - 0.5 * 5.0 * 0.1**2, abs=1e-9)
    assert p.dtheta1 == pytest.approx(-0.5, abs=1e-9)


def test_without_commands_the_joints_are_brought_to_rest_after_the_timeout():
    plant = make(initial_state=[0.0, 0.0, 0.0, 0.0], command_timeout=0.2, timeout_damping=4.0)
    p = plane(plant)
    plant.command([1.0, -2.0], 0.0)
    advance(plant, 0.2)  # still within the timeout: the command acts
    assert p.dtheta1 == pytest.approx(0.2, abs=1e-9)
    assert p.dtheta2 == pytest.approx(-0.4, abs=1e-9)
    assert not plant.timed_out(0.199)
    plant.advance_to(0.2 + 1e-3)
    assert plant.timed_out()
    v1, v2, t0 = p.dtheta1, p.dtheta2, plant.time
    advance(plant, 1.2)
    # θ̈ = −4 θ̇ held over each 1 ms step: θ̇ is multiplied by (1 − 4 h) per step, which is
    # exp(−4 t) to within 1 % over this second.
    n = round((plant.time - t0) / H)
    assert p.dtheta1 == pytest.approx(v1 * (1.0 - 4.0 * H) ** n, rel=1e-9)
    assert p.dtheta2 == pytest.approx(v2 * (1.0 - 4.0 * H) ** n, rel=1e-9)
    assert p.dtheta1 == pytest.approx(v1 * math.exp(-4.0 * n * H), rel=1e-2)
    assert plant.sample().commanded is False


def test_before_the_first_command_the_plant_holds_still():
    plant = make(initial_state=[0.05, 0.0, 0.0, 0.0])
    advance(plant, 0.5)
    assert plane(plant).theta1 == 0.05 and plane(plant).dtheta1 == 0.0
    assert plant.sample().commanded is False


def test_a_push_is_a_velocity_impulse():
    plant = make(command_timeout=10.0)
    plant.command([0.0, 0.0], 0.0)
    assert plant.push_joints(0, (0.2, -0.1))
    p = plane(plant)
    assert (p.dtheta1, p.dtheta2) == (0.2, -0.1)
    assert not plant.push_joints(0, (math.nan, 0.0))
    assert plant.pushes == 1
    advance(plant, 0.5)
    assert p.theta1 == pytest.approx(0.1) and p.theta2 == pytest.approx(-0.05)


def test_a_push_into_a_limit_is_stopped_there():
    plant = make(initial_state=[0.5, 0.0, 0.0, 0.0])  # at theta1_max
    plant.push_joints(0, (1.0, 0.0))
    assert plane(plant).dtheta1 == 0.0


def static_zmp(theta1: float, theta2: float) -> float:
    """At rest the ZMP is under the centre of mass (no inertial forces)."""
    x1 = L1 * math.sin(theta1)
    x2 = x1 + L2 * math.sin(theta1 + theta2)
    return (M1 * x1 + M2 * x2) / (M1 + M2)


@pytest.mark.parametrize("model", ["nonlinear", "linear"])
def test_the_measured_zmp_at_rest_is_under_the_centre_of_mass(model):
    plant = make(initial_state=[0.02, -0.03, 0.0, 0.0], zmp_model=model)
    expected = static_zmp(0.02, -0.03)
    tolerance = 1e-15 if model == "nonlinear" else 2e-4  # linear: sin θ ≈ θ
    x, y = plant.sample().zmp
    assert x == pytest.approx(expected, abs=tolerance)
    assert y == 0.0  # one plane: nothing moves the ZMP sideways


def test_the_zmp_moves_against_an_ankle_acceleration():
    # Accelerating the body forward pushes the ZMP back (the moment of the inertial force):
    # at the upright rest p = -(m1 l1² + m2 (l1 + l2)²) u1 / ((m1 + m2) g) for θ̈1 = u1.
    plant = make(command_timeout=10.0)
    plant.command([1.0, 0.0], 0.0)
    plant.step()
    expected_slope = -(M1 * L1**2 + M2 * (L1 + L2) ** 2) / ((M1 + M2) * G)
    assert plane(plant).zmp() == pytest.approx(expected_slope, rel=1e-3)
    assert plant.measure().zmp[0] == plane(plant).zmp()


# p = C1 θ + D θ̈ of eq. (7) by hand: with x1 = l1 θ1, x2 = (l1 + l2) θ1 + l2 θ2, z1 = l1,
# z2 = l1 + l2 and M = m1 + m2, p = Σ m_i (x_i g − z_i ẍ_i) / (M g) gives
# C1 = [(m1 l1 + m2 (l1 + l2)) / M, m2 l2 / M],
# D = −[m1 l1² + m2 (l1 + l2)², m2 (l1 + l2) l2] / (M g).
LINEAR_CASES = [
    # robot.* overrides, C1, D (the paper's robot: 30 kg, 40 kg, 1 m, 0.5 m)
    ({}, (90.0 / 70.0, 20.0 / 70.0), (-120.0 / (70.0 * 9.81), -30.0 / (70.0 * 9.81))),
    # 20 kg, 50 kg, 0.8 m, 0.6 m: l1 ≠ 1 and m1 ≠ m2 ratio so that swapped terms show
    ({"robot.m1": 20.0, "robot.m2": 50.0, "robot.l1": 0.8, "robot.l2": 0.6},
     (86.0 / 70.0, 30.0 / 70.0), (-110.8 / (70.0 * 9.81), -42.0 / (70.0 * 9.81))),
]


@pytest.mark.parametrize(("robot", "c1", "d"), LINEAR_CASES)
def test_the_linear_zmp_model_includes_the_acceleration_term(robot, c1, d):
    plant = make(zmp_model="linear", initial_state=[0.02, -0.03, 0.1, -0.2], command_timeout=10.0,
                 **robot)
    u = (3.0, 7.0)
    plant.command(u, 0.0)
    plant.step()
    p = plane(plant)
    assert (p.a1, p.a2) == u
    expected = c1[0] * p.theta1 + c1[1] * p.theta2 + d[0] * u[0] + d[1] * u[1]
    assert p.zmp() == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert plant.sample().zmp[0] == p.zmp()  # noise off: the sensor reads the same value
    # D u is no rounding error here: about −0.8 m against C1 θ ≈ 0.02 m.
    assert abs(d[0] * u[0] + d[1] * u[1]) > 5 * abs(c1[0] * p.theta1 + c1[1] * p.theta2)


def test_the_edge_flag_is_raised_at_the_ends_of_the_support_interval():
    plant = make(support_interval=[-0.05, 0.2])
    assert plant.sample().at_support_edge is False
    # Lean so that the static ZMP sits past the toe.
    theta = 0.2 / ((M1 * L1 + M2 * (L1 + L2)) / (M1 + M2)) * 1.2
    leaning = make(initial_state=[theta, 0.0, 0.0, 0.0], support_interval=[-0.05, 0.2])
    assert leaning.sample().at_support_edge is True
    back = make(initial_state=[-0.1, 0.0, 0.0, 0.0], support_interval=[-0.05, 0.2])
    assert back.sample().at_support_edge is True


def test_sensor_noise_is_seeded_and_has_the_configured_spread():
    kw = {"noise.seed": 7, "noise.zmp_std": 0.01, "noise.joint_position_std": 0.001,
          "noise.joint_velocity_std": 0.0}
    a, b = make(**kw), make(**kw)
    other = make(**{**kw, "noise.seed": 8})
    samples_a = [a.sample() for _ in range(2000)]
    samples_b = [b.sample() for _ in range(2000)]
    assert samples_a == samples_b
    assert [s.zmp for s in samples_a[:10]] != [other.sample().zmp for _ in range(10)]
    assert statistics.pstdev(s.zmp[0] for s in samples_a) == pytest.approx(0.01, rel=0.08)
    assert statistics.pstdev(s.positions[0] for s in samples_a) == pytest.approx(0.001,
                                                                                rel=0.08)
    assert all(s.velocities == (0.0, 0.0) for s in samples_a)
    assert all(s.zmp_true == (0.0, 0.0) and s.zmp[1] == 0.0 for s in samples_a)
    assert plane(a).theta1 == 0.0  # the noise never enters the state
    assert a.measure().zmp == (0.0, 0.0)


def test_a_late_timer_catches_up_at_most_a_bounded_interval():
    plant = make()
    assert plant.advance_to(0.01) == 10
    ran = plant.advance_to(5.0)  # the process stalled for ~5 s
    assert ran == pytest.approx(MAX_CATCH_UP / H, abs=1)
    assert plant.time == pytest.approx(5.0, abs=H)
    assert plant.dropped_steps == pytest.approx((5.0 - 0.01 - MAX_CATCH_UP) / H, abs=1)
    assert plant.advance_to(5.0) == 0  # no time passed, no step


# -- both planes ------------------------------------------------------------------------------


def test_two_planes_are_two_decoupled_two_mass_robots():
    """[θ̈1, θ̈2] per plane, each integrated exactly with its own limits; the lateral
    plane's ZMP p is −y (REP 103: a positive roll leans the body to −y)."""
    plant = make(**TWO, command_timeout=10.0, initial_state=[0.01, 0.0, 0.0, 0.0],
                 **{"lateral.initial_state": [0.02, -0.03, 0.0, 0.0],
                    "lateral.acceleration_limits": [1.0, 2.0]})
    assert plant.joint_names == ("ankle_pitch", "waist_pitch", "ankle_roll", "waist_roll")
    # At rest each plane's ZMP is under its own centre of mass.
    x, y = plant.sample().zmp
    assert x == pytest.approx(static_zmp(0.01, 0.0), abs=1e-15)
    assert y == pytest.approx(-static_zmp(0.02, -0.03), abs=1e-15)
    assert plant.command([0.5, -0.5, 3.0, -3.0], 0.0)  # the lateral one clipped to [1, -2]
    assert plant.drive.commands_clipped == 1  # one count per plane a limit clipped
    run(plant, 0.2)
    t = plant.time
    lateral = plane(plant, 1)
    assert (lateral.a1, lateral.a2) == (1.0, -2.0)
    assert lateral.theta1 == pytest.approx(0.02 + 0.5 * t * t, abs=1e-12)
    assert lateral.theta2 == pytest.approx(-0.03 - t * t, abs=1e-12)
    assert plane(plant).theta1 == pytest.approx(0.01 + 0.25 * t * t, abs=1e-12)
    m = plant.measure()
    assert m.positions == (plane(plant).theta1, plane(plant).theta2, lateral.theta1,
                           lateral.theta2)
    assert m.zmp == (plane(plant).zmp(), -lateral.zmp())
    assert plant.push_joints(1, (0.1, 0.0)) and lateral.dtheta1 == pytest.approx(1.0 * t + 0.1)
    assert not plant.command([0.0, 0.0, math.nan, 0.0], t)  # one bad value rejects all four
    assert plant.drive.commands_rejected == 1 and plant.drive.commands == 1


def test_with_two_planes_noise_plane_k_draws_from_seed_plus_k():
    """Sagittal from Random(seed), lateral from Random(seed + 1), each in the order θ1, θ2,
    θ̇1, θ̇2, ZMP (p: the lateral noise enters y with p = −y)."""
    stds = {"noise.joint_position_std": 1e-3, "noise.joint_velocity_std": 2e-3,
            "noise.zmp_std": 5e-3}
    plant = make(**TWO, **stds, **{"noise.seed": 11, "initial_state": [0.01, 0.0, 0.0, 0.0]})
    true = plant.measure()
    s = plant.sample()
    expected_positions, expected_velocities, expected_zmp = [], [], []
    for k, rng in enumerate((random.Random(11), random.Random(12))):
        draws = [rng.gauss(0.0, 1e-3), rng.gauss(0.0, 1e-3), rng.gauss(0.0, 2e-3),
                 rng.gauss(0.0, 2e-3), rng.gauss(0.0, 5e-3)]
        expected_positions += [true.positions[2 * k] + draws[0],
                               true.positions[2 * k + 1] + draws[1]]
        expected_velocities += [true.velocities[2 * k] + draws[2],
                                true.velocities[2 * k + 1] + draws[3]]
        expected_zmp.append(true.zmp[k] + (1.0 if k == 0 else -1.0) * draws[4])
    assert s.positions == tuple(expected_positions)
    assert s.velocities == tuple(expected_velocities)
    assert s.zmp == tuple(expected_zmp)
    assert s.zmp_true == true.zmp


# -- joint groups -----------------------------------------------------------------------------

GROUPS = {"joint_names": ["l_ankle", "r_ankle", "waist"], "joint_groups": [2, 1],
          "joint_signs": [-1, -1, 1], "joint_offsets": [0.1, -0.05, 0.2],
          "command_timeout": 10.0}


def test_a_joint_group_reads_q0_plus_s_theta_on_each_joint():
    plant = make(**GROUPS, initial_state=[0.03, -0.02, 0.4, 0.5])
    assert plant.joint_names == ("l_ankle", "r_ankle", "waist")
    positions, velocities = plant.joint_states(plant.sample())
    # q = q0 + s θ, q̇ = s θ̇ for each joint of its group.
    assert positions == pytest.approx([0.1 - 0.03, -0.05 - 0.03, 0.2 - 0.02], abs=1e-15)
    assert velocities == pytest.approx([-0.4, -0.4, 0.5], abs=1e-15)


def test_an_acceleration_command_of_a_group_is_its_mean_in_model_coordinates():
    plant = make(**GROUPS)
    # θ̈1 = mean(s a) = (2 + 4) / 2 = 3; the joints need not agree.
    assert plant.command([-2.0, -4.0, 1.0], 0.0)
    plant.step()
    p = plane(plant)
    assert (p.a1, p.a2) == (3.0, 1.0)
    assert p.theta1 == pytest.approx(0.5 * 3.0 * H * H, abs=1e-18)


def test_a_position_command_of_a_group_is_its_mean_and_the_joints_follow_it():
    plant = make(**GROUPS, command_interface="position", **{"servo.interpolation": "hold"})
    # r1 = mean(s (q − q0)) = (0.04 + 0.06) / 2 = 0.05, r2 = 0.3 − 0.2 = 0.1.
    assert plant.command([0.06, -0.11, 0.3], 0.0)
    assert (plant.drive.setpoint(0, 0.0), plant.drive.setpoint(1, 0.0)) == pytest.approx(
        (0.05, 0.1), abs=1e-15)
    run(plant, 1.0)  # 20 Hz, ζ 0.7: settled to far below 1e-9 within 1 s
    positions, velocities = plant.joint_states(plant.sample())
    assert positions == pytest.approx([0.1 - 0.05, -0.05 - 0.05, 0.2 + 0.1], abs=1e-9)
    assert velocities == pytest.approx([0.0, 0.0, 0.0], abs=1e-8)


def test_a_single_joint_with_a_sign_and_an_offset_is_mapped_too():
    """One joint per model joint, but sign −1 and an offset (a pelvis-rooted tree's ankle):
    q = q0 + s θ both ways, not θ."""
    plant = make(**{"joint_signs": [-1, 1], "joint_offsets": [0.1, -0.2],
                    "initial_state": [0.03, 0.04, 0.5, 0.0], "command_timeout": 10.0})
    positions, velocities = plant.joint_states(plant.sample())
    assert positions == pytest.approx([0.1 - 0.03, -0.2 + 0.04], abs=1e-15)
    assert velocities == pytest.approx([-0.5, 0.0], abs=1e-15)
    plant.command([2.0, 1.0], 0.0)  # θ̈1 = s a1 = −2
    plant.step()
    assert (plane(plant).a1, plane(plant).a2) == (-2.0, 1.0)
