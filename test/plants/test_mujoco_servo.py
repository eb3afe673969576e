"""engine mujoco with position / velocity drives (zmp_balance.plants.mujoco_servo): the gains
from the bandwidth and the hinge inertias worked out by hand, and the hinge torques are the
drive's law (no computed torque, no model inside)."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("mujoco")

from zmp_balance.params import PlantConfig
from zmp_balance.plants.mujoco_servo import MujocoServoPlant

# The generated robot (robot.* defaults): m1 = 30 kg at l1 = 1 m, m2 = 40 kg at 0.5 m above it,
# solid spheres of radii 0.1 and 0.15 m, rotor armature 0.2 and 0.1 kg m² (plants/mujoco.py).
ANKLE_INERTIA = 30 * 1.0**2 + 0.4 * 30 * 0.1**2 + 40 * 1.5**2 + 0.4 * 40 * 0.15**2 + 0.2
WAIST_INERTIA = 40 * 0.5**2 + 0.4 * 40 * 0.15**2 + 0.1


def make(interface: str, bandwidth: float = 2.0, **extra) -> MujocoServoPlant:
    config = PlantConfig.from_parameters({"engine": "mujoco", "command_interface": interface,
                                          "servo.bandwidth_hz": [bandwidth, bandwidth],
                                          "command_timeout": 10.0, **extra})
    return MujocoServoPlant(config, config.servo)


def test_gains_come_from_the_bandwidth_and_the_hinge_inertia():
    plant = make("position", 2.0)
    omega = 2.0 * math.pi * 2.0
    assert plant.inertia == pytest.approx((ANKLE_INERTIA, WAIST_INERTIA), rel=1e-9)
    assert plant.kp == pytest.approx((ANKLE_INERTIA * omega**2, WAIST_INERTIA * omega**2))
    assert plant.kd == pytest.approx((1.4 * omega * ANKLE_INERTIA, 1.4 * omega * WAIST_INERTIA))
    velocity = make("velocity", 10.0)
    assert velocity.kd == pytest.approx((ANKLE_INERTIA * 20 * math.pi,
                                         WAIST_INERTIA * 20 * math.pi))
    given = make("position", 2.0, **{"mujoco.servo_kp": [1000.0, 0.0],
                                     "mujoco.servo_kd": [0.0, 50.0]})
    assert given.kp[0] == 1000.0 and given.kd[1] == 50.0
    assert given.kp[1] == pytest.approx(WAIST_INERTIA * omega**2)


@pytest.mark.parametrize("interface", ["position", "velocity"])
def test_hinge_torques_are_the_drive_law(interface):
    plant = make(interface)
    target = (0.01, -0.02) if interface == "position" else (0.05, -0.1)
    plant.command(*target, plant.time)  # hold interpolation over the first arrival
    for _ in range(20):
        theta1, theta2, dtheta1, dtheta2 = plant.state()
        plant.step()
        theta, rate = (theta1, theta2), (dtheta1, dtheta2)
        for j in range(2):
            if interface == "position":
                want = plant.kp[j] * (target[j] - theta[j]) - plant.kd[j] * rate[j]
            else:
                want = plant.kd[j] * (target[j] - rate[j])
            limit = plant.config.mujoco.torque_limits[j]
            assert plant.tau[j] == pytest.approx(max(-limit, min(limit, want)), rel=1e-9,
                                                 abs=1e-9)
    assert plant.commands == 1 and not plant.command(math.nan, 0.0, plant.time)
