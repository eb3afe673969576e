"""The plant simulator's stepping logic without ROS: exact kinematics, limits, command
timeout, pushes, the ZMP it reports, noise and real-time catch-up."""

from __future__ import annotations

import math
import statistics

import pytest

from zmp_balance.config import plant_config
from zmp_balance.plants.point_mass import MAX_CATCH_UP, PlantSimulator

H = 1e-3
M1, M2, L1, L2, G = 30.0, 40.0, 1.0, 0.5, 9.81


def make(**overrides) -> PlantSimulator:
    return PlantSimulator(plant_config(overrides), start_time=0.0)


def advance(plant: PlantSimulator, until: float, period: float = 1e-3) -> None:
    """Call advance_to like a timer at 1 kHz up to ``until`` (one call would be a stall)."""
    t = plant.time
    while t < until - 1e-12:
        t = min(until, t + period)
        plant.advance_to(t)


def run(plant: PlantSimulator, seconds: float, command=None) -> None:
    """Step the plant ``seconds``, re-sending ``command`` every 2 ms like a 500 Hz controller."""
    steps = round(seconds / H)
    for _ in range(steps):
        if command is not None:
            plant.command(*command, plant.time)
        plant.step()


def test_a_held_command_is_integrated_exactly():
    plant = make(initial_state=[0.01, -0.02, 0.3, -0.1], command_timeout=10.0)
    plant.command(2.0, -5.0, 0.0)
    advance(plant, 0.25)
    t = plant.time
    assert t == pytest.approx(0.25)
    assert plant.theta1 == pytest.approx(0.01 + 0.3 * t + 0.5 * 2.0 * t * t, abs=1e-12)
    assert plant.theta2 == pytest.approx(-0.02 - 0.1 * t - 0.5 * 5.0 * t * t, abs=1e-12)
    assert plant.dtheta1 == pytest.approx(0.3 + 2.0 * t, abs=1e-12)
    assert plant.dtheta2 == pytest.approx(-0.1 - 5.0 * t, abs=1e-12)


def test_commands_are_clipped_to_the_acceleration_limits_and_nan_is_rejected():
    plant = make(acceleration_limits=[10.0, 30.0], command_timeout=10.0)
    assert plant.command(100.0, -100.0, 0.0)
    assert plant.commands_clipped == 1
    plant.step()
    assert (plant.a1, plant.a2) == (10.0, -30.0)
    assert not plant.command(math.nan, 0.0, plant.time)
    assert not plant.command(0.0, math.inf, plant.time)
    assert plant.commands_rejected == 2
    plant.step()
    assert (plant.a1, plant.a2) == (10.0, -30.0)  # the previous command stays in force


def test_a_joint_stops_at_its_position_limit_and_can_leave_it():
    plant = make(joint_position_limits=[-0.1, 0.1, -1.5, 1.5], command_timeout=10.0)
    run(plant, 1.0, command=(5.0, 0.0))  # reaches 0.1 rad after 0.2 s
    assert plant.theta1 == 0.1 and plant.dtheta1 == 0.0 and plant.a1 == 0.0
    run(plant, 0.1, command=(-5.0, 0.0))
    assert plant.theta1 == pytest.approx(0.1 - 0.5 * 5.0 * 0.1**2, abs=1e-9)
    assert plant.dtheta1 == pytest.approx(-0.5, abs=1e-9)


def test_without_commands_the_joints_are_brought_to_rest_after_the_timeout():
    plant = make(initial_state=[0.0, 0.0, 0.0, 0.0], command_timeout=0.2, timeout_damping=4.0)
    plant.command(1.0, -2.0, 0.0)
    advance(plant, 0.2)  # still within the timeout: the command acts
    assert plant.dtheta1 == pytest.approx(0.2, abs=1e-9)
    assert plant.dtheta2 == pytest.approx(-0.4, abs=1e-9)
    assert not plant.timed_out(0.199)
    plant.advance_to(0.2 + 1e-3)
    assert plant.timed_out()
    v1, v2, t0 = plant.dtheta1, plant.dtheta2, plant.time
    advance(plant, 1.2)
    # θ̈ = −4 θ̇ held over each 1 ms step: θ̇ is multiplied by (1 − 4 h) per step, which is
    # exp(−4 t) to within 1 % over this second.
    n = round((plant.time - t0) / H)
    assert plant.dtheta1 == pytest.approx(v1 * (1.0 - 4.0 * H) ** n, rel=1e-9)
    assert plant.dtheta2 == pytest.approx(v2 * (1.0 - 4.0 * H) ** n, rel=1e-9)
    assert plant.dtheta1 == pytest.approx(v1 * math.exp(-4.0 * n * H), rel=1e-2)
    assert plant.sample().commanded is False


def test_before_the_first_command_the_plant_holds_still():
    plant = make(initial_state=[0.05, 0.0, 0.0, 0.0])
    advance(plant, 0.5)
    assert plant.theta1 == 0.05 and plant.dtheta1 == 0.0


def test_a_push_is_a_velocity_impulse():
    plant = make(command_timeout=10.0)
    plant.command(0.0, 0.0, 0.0)
    assert plant.push(0.2, -0.1)
    assert (plant.dtheta1, plant.dtheta2) == (0.2, -0.1)
    assert not plant.push(math.nan, 0.0)
    assert plant.pushes == 1
    advance(plant, 0.5)
    assert plant.theta1 == pytest.approx(0.1) and plant.theta2 == pytest.approx(-0.05)


def test_a_push_into_a_limit_is_stopped_there():
    plant = make(initial_state=[0.5, 0.0, 0.0, 0.0])  # at theta1_max
    plant.push(1.0, 0.0)
    assert plant.dtheta1 == 0.0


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
    assert plant.sample().zmp == pytest.approx(expected, abs=tolerance)


def test_the_zmp_moves_against_an_ankle_acceleration():
    # Accelerating the body forward pushes the ZMP back (the moment of the inertial force):
    # at the upright rest p = -(m1 l1² + m2 (l1 + l2)²) u1 / ((m1 + m2) g) for θ̈1 = u1.
    plant = make(command_timeout=10.0)
    plant.command(1.0, 0.0, 0.0)
    plant.step()
    expected_slope = -(M1 * L1**2 + M2 * (L1 + L2) ** 2) / ((M1 + M2) * G)
    assert plant.zmp() == pytest.approx(expected_slope, rel=1e-3)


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
    plant.command(*u, 0.0)
    plant.step()
    assert (plant.a1, plant.a2) == u
    expected = c1[0] * plant.theta1 + c1[1] * plant.theta2 + d[0] * u[0] + d[1] * u[1]
    assert plant.zmp() == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert plant.sample().zmp == plant.zmp()  # noise off: the sensor reads the same value
    # D u is no rounding error here: about −0.8 m against C1 θ ≈ 0.02 m.
    assert abs(d[0] * u[0] + d[1] * u[1]) > 5 * abs(c1[0] * plant.theta1 + c1[1] * plant.theta2)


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
    assert statistics.pstdev(s.zmp for s in samples_a) == pytest.approx(0.01, rel=0.08)
    assert statistics.pstdev(s.theta1 for s in samples_a) == pytest.approx(0.001, rel=0.08)
    assert all(s.dtheta1 == 0.0 for s in samples_a)
    assert all(s.zmp_true == 0.0 for s in samples_a)
    assert a.theta1 == 0.0  # the noise never enters the state


def test_a_late_timer_catches_up_at_most_a_bounded_interval():
    plant = make()
    assert plant.advance_to(0.01) == 10
    ran = plant.advance_to(5.0)  # the process stalled for ~5 s
    assert ran == pytest.approx(MAX_CATCH_UP / H, abs=1)
    assert plant.time == pytest.approx(5.0, abs=H)
    assert plant.dropped_steps == pytest.approx((5.0 - 0.01 - MAX_CATCH_UP) / H, abs=1)
    assert plant.advance_to(5.0) == 0  # no time passed, no step
