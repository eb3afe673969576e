"""The controller's command stage (zmp_balance.control.command_output) around a real Supervisor:
start from the measured joints, bumpless resume, resync after a restart, limits under garbage.
Expected setpoints are the update equations of docs/command_interfaces.md §1 by hand."""

from __future__ import annotations

import math
import random

import pytest
from support.one_plane import OnePlane

from zmp_balance.config import controller_config, plant_config
from zmp_balance.control.command_output import TOPICS, CommandOutput
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.supervisor import Mode

NAMES = ["ankle_pitch", "waist_pitch"]
DT = 1.0 / 500.0
GAIN = two_mass_servo_design(rate_hz=500.0).K


def _loop(**values):
    config = controller_config({"servo.lead": False, **values})
    sup = OnePlane(config, ServoController(GAIN, config.sagittal.acceleration_limits))
    return sup, CommandOutput(config)


def _tick(sup, out, t, joints=None, zmp=0.0):
    if joints is not None:
        sup.on_joint_state(NAMES, list(joints[:2]), list(joints[2:]), t)
        sup.on_zmp(zmp, t)
    u = sup.tick(t)
    return u, out.output(u, sup, t)


def test_acceleration_passes_the_command_through_untouched():
    sup, out = _loop()
    assert out.topic == TOPICS["acceleration"] == "joint_acceleration_command"
    assert out.planes[0].integrator is None and out.diagnostics() == {}
    command = (1.25, -3.5)
    assert out.output(command, sup, 0.0) == list(command)


@pytest.mark.parametrize("interface", ["velocity", "position"])
def test_the_first_setpoint_starts_from_the_measured_joints(interface):
    sup, out = _loop(command_interface=interface, setpoint_leak_time_constant=math.inf)
    assert out.topic == f"joint_{interface}_command"
    joints = (0.03, -0.02, 0.1, -0.2)
    u, values = _tick(sup, out, 1.0, joints, zmp=0.01)
    assert sup.mode is Mode.ACTIVE
    for j in range(2):
        if interface == "position":  # r = θ + dt θ̇ + dt²/2 a
            want = joints[j] + DT * joints[2 + j] + 0.5 * DT * DT * u[j]
        else:  # w = θ̇ + dt a
            want = joints[2 + j] + DT * u[j]
        assert values[j] == pytest.approx(want, rel=0, abs=1e-15)


def _through_safe_mode(joint_after, lead=False):
    """Active with the joints at rest at 0, joint states stop (safe mode), then return with
    θ1 = ``joint_after``. The position setpoints around it and the output."""
    sup, out = _loop(command_interface="position", state_timeout=0.1,
                             setpoint_leak_time_constant=math.inf, **{"servo.lead": lead})
    t = 0.0
    sent = []
    for _ in range(50):
        _, values = _tick(sup, out, t, (0.0, 0.0, 0.0, 0.0), zmp=0.0)
        sent.append(values)
        t += DT
    # Only the ZMP keeps coming: the joint states are stale after 0.1 s.
    for _ in range(200):
        sup.on_zmp(0.0, t)
        _, values = _tick(sup, out, t)
        sent.append(values)
        t += DT
    assert sup.mode is Mode.SAFE
    r_before = list(out.planes[0].integrator.position)
    w_before = list(out.planes[0].integrator.velocity)
    u, values = _tick(sup, out, t, (joint_after, 0.0, 0.0, 0.0), zmp=0.0)
    assert sup.mode is Mode.RESUMING
    return out, sent, r_before, w_before, u, values


def test_a_resume_continues_the_position_setpoint_from_the_last_one():
    # The joint is 0.01 rad from the setpoint (a drive's tracking error): no re-initialisation.
    out, sent, r, w, u, values = _through_safe_mode(0.01)
    for j in range(2):  # r⁺ = r + dt w + dt²/2 a, without the leak
        assert values[j] == pytest.approx(r[j] + DT * w[j] + 0.5 * DT * DT * u[j], abs=1e-15)
    assert abs(values[0] - sent[-1][0]) < 1e-6  # the joint's 0.01 rad is not in the setpoint
    assert out.planes[0].resyncs == 0 and out.planes[0].integrator.counters.reinitialised == 1


def test_a_resume_far_from_the_setpoint_restarts_from_the_measured_joints():
    # 0.2 rad away: not a drive tracking its setpoint but a robot that restarted.
    out, _, _, _, u, values = _through_safe_mode(0.2)
    assert values[0] == pytest.approx(0.2 + 0.5 * DT * DT * u[0], abs=1e-15)
    assert out.planes[0].resyncs == 1 and out.planes[0].integrator.counters.reinitialised == 2


def test_the_lead_is_continuous_across_the_resume():
    _, sent, r, w, u, values = _through_safe_mode(0.01, lead=True)
    omega = 2.0 * math.pi * 20.0
    for j in range(2):  # r_cmd = r⁺ + (2ζ/ω) w⁺ + a/ω²
        r_new = r[j] + DT * w[j] + 0.5 * DT * DT * u[j]
        w_new = w[j] + DT * u[j]
        assert values[j] == pytest.approx(r_new + 1.4 / omega * w_new + u[j] / omega**2,
                                          abs=1e-12)
        assert abs(values[j] - sent[-1][j]) < 1e-4


@pytest.mark.parametrize("interface", ["velocity", "position"])
def test_garbage_never_takes_a_setpoint_outside_its_limits(interface):
    limits = {"joint_position_limits": [-0.05, 0.04, -0.1, 0.12], "velocity_limits": [0.1, 0.2]}
    sup, out = _loop(command_interface=interface, **{"servo.lead": True}, **limits)
    rng = random.Random(11)
    bad = [math.nan, math.inf, -math.inf, 1e300, -1e300]
    t = 0.0
    for k in range(3000):
        def value(scale):
            return rng.choice(bad) if rng.random() < 0.2 else rng.uniform(-scale, scale)
        sup.on_joint_state(NAMES, [value(0.5), value(0.5)], [value(3.0), value(3.0)], t)
        sup.on_zmp(value(0.3), t)
        if k % 7 == 0:
            sup.on_reference(value(1.0))
        u = sup.tick(t if rng.random() > 0.01 else t + rng.choice([0.0, 0.5]))
        if u is None:
            continue
        values = out.output(u, sup, t)
        for j, x in enumerate(values):
            if interface == "position":
                low, high = limits["joint_position_limits"][2 * j: 2 * j + 2]
            else:
                high = limits["velocity_limits"][j]
                low = -high
            assert low <= x <= high, (k, values)
        t += rng.choice([DT, DT, 0.0, 0.05, 0.3])
    assert out.planes[0].clipped_commands > 0 and out.planes[0].unsafe == 0



def test_the_plant_drive_follows_command_interface():
    from zmp_balance.plants.drives import AccelerationDrive, ServoDrive
    from zmp_balance.plants.plant import make_plant
    from zmp_balance.plants.point_mass import PointMassPhysics

    servo = make_plant(plant_config({"command_interface": "velocity"}), 0.0)
    assert isinstance(servo.drive, ServoDrive) and servo.drive.interface == "velocity"
    plain = make_plant(plant_config({}), 0.0)
    assert isinstance(plain.drive, AccelerationDrive)
    assert isinstance(plain.physics, PointMassPhysics)
    pytest.importorskip("mujoco")
    from zmp_balance.plants.mujoco import MujocoPhysics

    drives = make_plant(plant_config({"engine": "mujoco", "command_interface": "position"}),
                        0.0)
    assert isinstance(drives.physics, MujocoPhysics) and drives.drive.interface == "position"


def test_the_last_check_holds_the_previous_value_inside_the_limits():
    # Limits that exclude 0, and an integrator that (as a mutant would) hands out garbage.
    limits = {"joint_position_limits": [0.1, 0.4, -1.5, -0.2]}
    sup, out = _loop(command_interface="position", **limits)

    class Broken:
        initialised = True

        def update(self, *args):
            from zmp_balance.control.interfaces import Setpoint
            return Setpoint("position", (math.nan, 5.0), False)

    out.planes[0].integrator = Broken()
    _tick(sup, out, 0.0, (0.2, -0.5, 0.0, 0.0))
    values = out.output((0.0, 0.0), sup, 0.002)
    assert values == [0.1, -0.2] and out.planes[0].unsafe == 2
