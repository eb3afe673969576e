"""The servo drives on the point masses (command_interface position | velocity): each joint
follows its own servo loop (analytic responses), the drive interpolates setpoints, limits and
timeouts, and the ZMP comes from the servo's acceleration; both planes."""

from __future__ import annotations

import math

import pytest

from zmp_balance.config import plant_config
from zmp_balance.control.model import RobotParameters, nonlinear_zmp
from zmp_balance.errors import ParameterError
from zmp_balance.plants.drives import (
    AccelerationDrive,
    ServoDrive,
    make_drive,
    servo_acceleration,
)
from zmp_balance.plants.plant import Plant, make_plant
from zmp_balance.plants.point_mass import PointMassPlane

TWO = {"planes": ["sagittal", "lateral"]}


def make(interface: str, f: float = 10.0, zeta: float = 0.7, interpolation: str = "hold",
         **overrides) -> Plant:
    params = {"acceleration_limits": [1000.0, 1000.0],
              "lateral.acceleration_limits": [1000.0, 1000.0], "physics_rate_hz": 1000.0,
              "command_timeout": 10.0, "command_interface": interface,
              "servo.bandwidth_hz": [f, f], "servo.damping_ratio": zeta,
              "servo.interpolation": interpolation, **overrides}
    plant = make_plant(plant_config(params))
    assert isinstance(plant.drive, ServoDrive)
    return plant


def plane(plant: Plant, k: int = 0) -> PointMassPlane:
    return plant.physics.planes[k]  # type: ignore[attr-defined]


def setpoints(plant: Plant, at: float | None = None) -> tuple[float, ...]:
    at = plant.time if at is None else at
    return tuple(plant.drive.setpoint(j, at) for j in range(plant.drive.size))


def run(plant: Plant, seconds: float, k: int = 0) -> list[tuple[float, float, float]]:
    out = []
    for _ in range(round(seconds / plant.h)):
        plant.step()
        p = plane(plant, k)
        out.append((plant.time, p.theta1, p.dtheta1))
    return out


def step_response(r: float, f: float, zeta: float, t: float) -> float:
    """Step response of w²/(s² + 2ζw s + w²) (textbook, under- or over-damped)."""
    w = 2 * math.pi * f
    if zeta < 1:
        wd = w * math.sqrt(1 - zeta * zeta)
        return r * (1 - math.exp(-zeta * w * t) * (math.cos(wd * t) + zeta
                                                   / math.sqrt(1 - zeta * zeta)
                                                   * math.sin(wd * t)))
    s1 = -w * (zeta - math.sqrt(zeta * zeta - 1))
    s2 = -w * (zeta + math.sqrt(zeta * zeta - 1))
    return r * (1 + (s2 * math.exp(s1 * t) - s1 * math.exp(s2 * t)) / (s1 - s2))


def test_the_interface_picks_the_drive():
    assert isinstance(make_plant(plant_config({})).drive, AccelerationDrive)
    for interface in ("position", "velocity"):
        drive = make(interface).drive
        assert drive.interface == interface and drive.midpoint
    config = plant_config({})
    with pytest.raises(ValueError, match="position or velocity"):
        ServoDrive(config, [0.0, 0.0])
    assert isinstance(make_drive(config, [0.0, 0.0]), AccelerationDrive)


def test_the_servo_law_by_hand():
    w, zeta = 2 * math.pi * 10.0, 0.7
    assert servo_acceleration("position", w, zeta, 0.1, 0.2, 0.3) == pytest.approx(
        w * w * 0.2 - 2 * zeta * w * 0.2, rel=1e-15)
    assert servo_acceleration("velocity", w, zeta, 0.1, 0.2, 0.3) == pytest.approx(
        w * 0.1, rel=1e-15)
    assert servo_acceleration("acceleration", w, zeta, 0.1, 0.2, 0.3) == 0.3


@pytest.mark.parametrize("f, zeta", [(5.0, 0.7), (20.0, 0.7), (50.0, 1.2)])
def test_a_position_servo_follows_a_setpoint_step_as_its_second_order_loop(f, zeta):
    plant = make("position", f, zeta)
    r = 0.01
    plant.command([r, 0.0], 0.0)
    worst = max(abs(theta - step_response(r, f, zeta, t)) for t, theta, _ in run(plant, 0.5))
    # Midpoint substeps with w·h_sub ≤ 0.05: measured error 0.014-0.039 % of the step.
    assert worst < 1e-3 * r


def test_a_velocity_servo_follows_a_velocity_step_as_its_first_order_loop():
    plant = make("velocity", 5.0)
    plant.command([0.2, 0.0], 0.0)
    w = 2 * math.pi * 5.0
    for t, _, dtheta in run(plant, 0.3):
        assert dtheta == pytest.approx(0.2 * (1 - math.exp(-w * t)), abs=2e-4 * 0.2)


def test_the_servo_sets_the_acceleration_and_the_zmp_follows_from_it():
    """No hidden acceleration input: θ̈ is the servo law at the state, the ZMP the two-mass
    ZMP with that θ̈ (hand-computed here)."""
    plant = make("position", 10.0, 0.7, initial_state=[0.02, -0.05, 0.1, 0.2])
    plant.command([0.025, -0.04], 0.0)
    p = plane(plant)
    th1, th2, dth1, dth2 = p.state
    plant.drive.substeps = lambda h: 1  # one substep: θ̈ of the step is its midpoint law
    plant.step()
    w = 2 * math.pi * 10.0
    h = plant.h

    def law(theta, dtheta, r):
        return w * w * (r - theta) - 2 * 0.7 * w * dtheta

    b1, b2 = law(th1, dth1, 0.025), law(th2, dth2, -0.04)
    a1 = law(th1 + h / 2 * dth1, dth1 + h / 2 * b1, 0.025)
    a2 = law(th2 + h / 2 * dth2, dth2 + h / 2 * b2, -0.04)
    assert (p.a1, p.a2) == pytest.approx((a1, a2), rel=1e-12)
    assert p.theta1 == pytest.approx(th1 + h * dth1 + 0.5 * h * h * a1, rel=1e-12)
    robot = RobotParameters()
    expected = nonlinear_zmp(robot, p.theta1, p.theta2, p.dtheta1, p.dtheta2, a1, a2)
    assert plant.sample().zmp_true[0] == pytest.approx(expected, rel=1e-12)


def test_the_drive_interpolates_linearly_over_the_last_arrival_interval():
    plant = make("position", 10.0, interpolation="linear")
    plant.command([0.0, 0.0], 0.0)
    plant.advance_to(0.004)
    plant.command([0.0, 0.0], 0.004)       # arrivals every 4 ms
    plant.command([0.01, -0.02], 0.004)    # a second one at once: segment of h (floor)
    assert setpoints(plant, 0.004) == (0.0, 0.0)
    plant2 = make("position", 10.0, interpolation="linear")
    plant2.command([0.0, 0.0], 0.0)
    plant2.advance_to(0.004)
    plant2.command([0.01, -0.02], 0.004)
    # Half-way through the 4 ms segment the setpoint is half-way; then it is held.
    assert setpoints(plant2, 0.006) == pytest.approx((0.005, -0.01), abs=1e-15)
    assert setpoints(plant2, 0.008) == pytest.approx((0.01, -0.02), abs=1e-15)
    assert setpoints(plant2, 0.5) == pytest.approx((0.01, -0.02), abs=1e-15)


def test_a_fixed_interpolation_period_and_the_longest_segment():
    # servo.interpolation_period: every segment that long, whatever the arrivals.
    plant = make("position", 10.0, interpolation="linear",
                 **{"servo.interpolation_period": 0.002})
    plant.command([0.0, 0.0], 0.0)
    plant.command([0.01, 0.0], 0.010)  # 10 ms after the last one, covered in 2 ms
    assert setpoints(plant, 0.011)[0] == pytest.approx(0.005, abs=1e-15)
    assert setpoints(plant, 0.012)[0] == pytest.approx(0.01, abs=1e-15)
    # Measured intervals are clamped to max_interpolation_time (0.05 s).
    slow = make("position", 10.0, interpolation="linear")
    slow.command([0.0, 0.0], 0.0)
    slow.command([0.01, 0.0], 1.0)  # 1 s later: a 50 ms segment
    assert setpoints(slow, 1.025)[0] == pytest.approx(0.005, abs=1e-15)
    assert setpoints(slow, 1.05)[0] == pytest.approx(0.01, abs=1e-15)


def test_the_servo_acceleration_is_clipped_to_the_drive_limit():
    plant = make("position", 50.0, acceleration_limits=[20.0, 5.0])
    plant.command([0.3, -0.3], 0.0)
    plant.step()
    p = plane(plant)
    assert (p.a1, p.a2) == (20.0, -5.0)
    assert p.dtheta1 == pytest.approx(20.0 * plant.h, rel=1e-12)


def test_non_finite_setpoints_are_rejected_and_the_previous_one_stays():
    plant = make("position", 10.0)
    assert plant.command([0.01, 0.0], 0.0)
    assert not plant.command([math.nan, 0.0], 0.001)
    assert not plant.command([0.0, math.inf], 0.001)
    assert plant.drive.commands_rejected == 2 and plant.drive.commands == 1
    assert setpoints(plant) == (0.01, 0.0)


def test_timeout_a_position_drive_holds_a_velocity_drive_stops():
    pos = make("position", 10.0, command_timeout=0.1)
    pos.command([0.02, 0.0], 0.0)
    run(pos, 1.0)
    assert pos.timed_out() and plane(pos).theta1 == pytest.approx(0.02, abs=1e-6)
    assert not pos.sample().commanded
    vel = make("velocity", 10.0, command_timeout=0.1, timeout_damping=4.0)
    vel.command([0.2, 0.0], 0.0)
    run(vel, 0.1)
    assert plane(vel).dtheta1 == pytest.approx(0.2 * (1 - math.exp(-2 * math.pi)), rel=1e-3)
    run(vel, 2.0)
    # Setpoint 0.2 e^(−4 (t − 0.1)) after the timeout: at t = 2.1 s, 0.2 e^-8 = 6.7e-5.
    assert abs(plane(vel).dtheta1) < 2e-3 * 0.2
    assert setpoints(vel)[0] == pytest.approx(0.2 * math.exp(-4.0 * 2.0), rel=1e-3)


def test_before_any_setpoint_a_position_drive_holds_the_initial_angle_a_velocity_drive_0():
    plant = make("position", 10.0, initial_state=[0.1, -0.2, 0.0, 0.0])
    run(plant, 0.5)
    assert (plane(plant).theta1, plane(plant).theta2) == (0.1, -0.2)
    vel = make("velocity", 10.0, initial_state=[0.1, -0.2, 0.3, 0.0])
    assert setpoints(vel) == (0.0, 0.0)
    run(vel, 0.5)  # θ̇ = 0.3 e^(−ω t): 0.3 e^(−10 π) ≈ 0
    assert abs(plane(vel).dtheta1) < 1e-12


def test_joints_stop_at_their_position_limits():
    plant = make("velocity", 20.0, joint_position_limits=[-0.1, 0.1, -1.0, 1.0])
    plant.command([1.0, 0.0], 0.0)
    run(plant, 0.5)
    assert plane(plant).theta1 == 0.1 and plane(plant).dtheta1 == 0.0


def test_bad_servo_configuration_is_one_parameter_error():
    with pytest.raises(ParameterError, match=r"servo\.bandwidth_hz"):
        plant_config({"servo.bandwidth_hz": [0.0, 10.0]})
    with pytest.raises(ParameterError, match="command_interface"):
        plant_config({"command_interface": "effort"})
    with pytest.raises(ParameterError, match=r"servo\.damping_ratio"):
        plant_config({"servo.damping_ratio": math.nan})
    with pytest.raises(ParameterError, match=r"servo\.interpolation"):
        plant_config({"servo.interpolation": "cubic"})


# -- both planes -------------------------------------------------------------------------------


def test_two_planes_of_position_drives_follow_their_own_steps():
    """Four position drives, the ankle's bandwidth on both θ1, the waist's on both θ2: each
    joint follows the textbook step response of its own loop, whatever the other plane."""
    f = (5.0, 20.0)
    plant = make("position", **TWO, **{"servo.bandwidth_hz": list(f)})
    assert plant.drive.omega == pytest.approx([2 * math.pi * x for x in (*f, *f)])
    r = (0.01, -0.02, 0.015, 0.03)
    plant.command(list(r), 0.0)
    worst = 0.0
    for _ in range(300):
        plant.step()
        t = plant.time
        m = plant.measure()
        for j, q in enumerate(m.positions):
            worst = max(worst, abs(q - step_response(r[j], f[j % 2], 0.7, t)) / abs(r[j]))
    assert worst < 1e-3
    # The lateral ZMP y is −p of its two-mass ZMP with the servo's acceleration.
    lateral = plane(plant, 1)
    p = nonlinear_zmp(RobotParameters(), *lateral.state, lateral.a1, lateral.a2)
    assert plant.sample().zmp[1] == pytest.approx(-p, rel=1e-12)


def test_two_planes_of_velocity_drives_and_their_timeout():
    plant = make("velocity", 5.0, **TWO, command_timeout=0.1, timeout_damping=4.0)
    w = 2 * math.pi * 5.0
    plant.command([0.0, 0.0, 0.2, -0.1], 0.0)
    for _ in range(100):
        plant.step()
        t = plant.time
        v = plant.measure().velocities
        assert v[:2] == (0.0, 0.0)
        assert v[2] == pytest.approx(0.2 * (1 - math.exp(-w * t)), abs=2e-4 * 0.2)
        assert v[3] == pytest.approx(-0.1 * (1 - math.exp(-w * t)), abs=2e-4 * 0.1)
    run(plant, 1.0)  # timed out at 0.1 s: the lateral setpoints decay at 4 /s
    assert setpoints(plant)[2:] == pytest.approx(
        (0.2 * math.exp(-4.0 * 1.0), -0.1 * math.exp(-4.0 * 1.0)), rel=1e-9)
