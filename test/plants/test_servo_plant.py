"""The servo-joint plant: each joint follows its own servo loop (analytic responses), the drive
interpolates setpoints, limits and timeouts, and the ZMP comes from the servo's acceleration."""

from __future__ import annotations

import math

import pytest

from zmp_balance.config import plant_config
from zmp_balance.control.model import RobotParameters, nonlinear_zmp
from zmp_balance.errors import ParameterError
from zmp_balance.plants.servo import ServoConfig, ServoJointPlant


def make(interface: str, f: float = 10.0, zeta: float = 0.7, interpolation: str = "hold",
         **overrides) -> ServoJointPlant:
    params = {"acceleration_limits": [1000.0, 1000.0], "physics_rate_hz": 1000.0,
              "command_timeout": 10.0, **overrides}
    return ServoJointPlant(plant_config(params),
                           ServoConfig(interface, (f, f), zeta, interpolation))


def run(plant: ServoJointPlant, seconds: float) -> list[tuple[float, float, float]]:
    out = []
    for _ in range(round(seconds / plant.h)):
        plant.step()
        out.append((plant.time, plant.theta1, plant.dtheta1))
    return out


@pytest.mark.parametrize("f, zeta", [(5.0, 0.7), (20.0, 0.7), (50.0, 1.2)])
def test_a_position_servo_follows_a_setpoint_step_as_its_second_order_loop(f, zeta):
    plant = make("position", f, zeta)
    r = 0.01
    plant.command(r, 0.0, 0.0)
    w = 2 * math.pi * f
    worst = 0.0
    for t, theta, _ in run(plant, 0.5):
        # Step response of w²/(s² + 2ζw s + w²) (textbook, under- or over-damped).
        if zeta < 1:
            wd = w * math.sqrt(1 - zeta * zeta)
            expected = r * (1 - math.exp(-zeta * w * t) * (math.cos(wd * t) + zeta
                                                           / math.sqrt(1 - zeta * zeta)
                                                           * math.sin(wd * t)))
        else:
            s1 = -w * (zeta - math.sqrt(zeta * zeta - 1))
            s2 = -w * (zeta + math.sqrt(zeta * zeta - 1))
            expected = r * (1 + (s2 * math.exp(s1 * t) - s1 * math.exp(s2 * t)) / (s1 - s2))
        worst = max(worst, abs(theta - expected))
    # Midpoint substeps with w·h_sub ≤ 0.05: measured error 0.014-0.039 % of the step.
    assert worst < 1e-3 * r


def test_a_velocity_servo_follows_a_velocity_step_as_its_first_order_loop():
    plant = make("velocity", 5.0)
    plant.command(0.2, 0.0, 0.0)
    w = 2 * math.pi * 5.0
    for t, _, dtheta in run(plant, 0.3):
        assert dtheta == pytest.approx(0.2 * (1 - math.exp(-w * t)), abs=2e-4 * 0.2)


def test_the_servo_sets_the_acceleration_and_the_zmp_follows_from_it():
    """No hidden acceleration input: θ̈ is the servo law at the state, the ZMP the two-mass
    ZMP with that θ̈ (hand-computed here)."""
    plant = make("position", 10.0, 0.7, initial_state=[0.02, -0.05, 0.1, 0.2])
    plant.command(0.025, -0.04, 0.0)
    th1, th2, dth1, dth2 = plant.theta1, plant.theta2, plant.dtheta1, plant.dtheta2
    plant.substeps = 1  # one substep: θ̈ of the step is the law at its midpoint state
    plant.step()
    w = 2 * math.pi * 10.0
    h = plant.h

    def law(theta, dtheta, r):
        return w * w * (r - theta) - 2 * 0.7 * w * dtheta

    b1, b2 = law(th1, dth1, 0.025), law(th2, dth2, -0.04)
    a1 = law(th1 + h / 2 * dth1, dth1 + h / 2 * b1, 0.025)
    a2 = law(th2 + h / 2 * dth2, dth2 + h / 2 * b2, -0.04)
    assert (plant.a1, plant.a2) == pytest.approx((a1, a2), rel=1e-12)
    assert plant.theta1 == pytest.approx(th1 + h * dth1 + 0.5 * h * h * a1, rel=1e-12)
    robot = RobotParameters()
    expected = nonlinear_zmp(robot, plant.theta1, plant.theta2, plant.dtheta1, plant.dtheta2,
                             a1, a2)
    assert plant.sample().zmp_true == pytest.approx(expected, rel=1e-12)


def test_the_drive_interpolates_linearly_over_the_last_arrival_interval():
    plant = make("position", 10.0, interpolation="linear")
    plant.command(0.0, 0.0, 0.0)
    plant.advance_to(0.004)
    plant.command(0.0, 0.0, 0.004)       # arrivals every 4 ms
    plant.command(0.01, -0.02, 0.004)    # a second one at once: segment of h (floor)
    assert plant.setpoint(0.004) == (0.0, 0.0)
    plant2 = make("position", 10.0, interpolation="linear")
    plant2.command(0.0, 0.0, 0.0)
    plant2.advance_to(0.004)
    plant2.command(0.01, -0.02, 0.004)
    # Half-way through the 4 ms segment the setpoint is half-way; then it is held.
    assert plant2.setpoint(0.006) == pytest.approx((0.005, -0.01), abs=1e-15)
    assert plant2.setpoint(0.008) == pytest.approx((0.01, -0.02), abs=1e-15)
    assert plant2.setpoint(0.5) == pytest.approx((0.01, -0.02), abs=1e-15)


def test_the_servo_acceleration_is_clipped_to_the_drive_limit():
    plant = make("position", 50.0, acceleration_limits=[20.0, 5.0])
    plant.command(0.3, -0.3, 0.0)
    plant.step()
    assert (plant.a1, plant.a2) == (20.0, -5.0)
    assert plant.dtheta1 == pytest.approx(20.0 * plant.h, rel=1e-12)


def test_non_finite_setpoints_are_rejected_and_the_previous_one_stays():
    plant = make("position", 10.0)
    assert plant.command(0.01, 0.0, 0.0)
    assert not plant.command(math.nan, 0.0, 0.001)
    assert not plant.command(0.0, math.inf, 0.001)
    assert plant.commands_rejected == 2
    assert plant.setpoint() == (0.01, 0.0)


def test_timeout_a_position_drive_holds_a_velocity_drive_stops():
    pos = make("position", 10.0, command_timeout=0.1)
    pos.command(0.02, 0.0, 0.0)
    run(pos, 1.0)
    assert pos.timed_out() and pos.theta1 == pytest.approx(0.02, abs=1e-6)
    vel = make("velocity", 10.0, command_timeout=0.1, timeout_damping=4.0)
    vel.command(0.2, 0.0, 0.0)
    run(vel, 0.1)
    assert vel.dtheta1 == pytest.approx(0.2 * (1 - math.exp(-2 * math.pi)), rel=1e-3)
    run(vel, 2.0)
    # Setpoint 0.2 e^(−4 (t − 0.1)) after the timeout: at t = 2.1 s, 0.2 e^-8 = 6.7e-5.
    assert abs(vel.dtheta1) < 2e-3 * 0.2
    assert vel.setpoint()[0] == pytest.approx(0.2 * math.exp(-4.0 * 2.0), rel=1e-3)


def test_a_position_drive_holds_its_initial_angle_before_any_setpoint():
    plant = make("position", 10.0, initial_state=[0.1, -0.2, 0.0, 0.0])
    run(plant, 0.5)
    assert (plant.theta1, plant.theta2) == (0.1, -0.2)


def test_joints_stop_at_their_position_limits():
    plant = make("velocity", 20.0, joint_position_limits=[-0.1, 0.1, -1.0, 1.0])
    plant.command(1.0, 0.0, 0.0)
    run(plant, 0.5)
    assert plant.theta1 == 0.1 and plant.dtheta1 == 0.0


def test_bad_servo_configuration_is_one_parameter_error():
    with pytest.raises(ParameterError, match=r"servo\.bandwidth_hz"):
        ServoConfig("position", (0.0, 10.0))
    with pytest.raises(ParameterError, match="command_interface"):
        ServoConfig("effort")
    with pytest.raises(ParameterError, match=r"servo\.damping_ratio"):
        ServoConfig("position", 10.0, math.nan)
    with pytest.raises(ParameterError, match=r"servo\.interpolation"):
        ServoConfig("position", 10.0, 0.7, "cubic")
