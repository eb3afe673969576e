"""Support-aware balance on the MuJoCo engine (rigid bodies, the foot free on the floor): the
rigid body's capture-point limit by hand, and hip pushes beyond 80 % of it that the LQ servo
loses and the MPC (with its default joint bounds) recovers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.analysis.rigid_body import recovered
from zmp_balance.analysis.support import mujoco_push_run, rigid_body_capture_point_limit

# The generated default robot (plants/mujoco.py): m1 = 30 kg, m2 = 40 kg as solid spheres of
# radii 0.1 and 0.15 m at l1 = 1, l1 + l2 = 1.5 m; armature 0.2 (ankle), 0.1 (waist) kg·m²;
# a 0.2 kg foot box of 0.25 x 0.1 x 0.02 m with its centre at x = 0.075, z = 0.01 m.
M1, M2, L1, L2 = 30.0, 40.0, 1.0, 0.5
I1, I2 = 0.4 * M1 * 0.1**2, 0.4 * M2 * 0.15**2
A1, A2 = 0.2, 0.1
FOOT = 0.2
TOTAL = M1 + M2 + FOOT


def _hand_limits() -> tuple[float, float]:
    # Foot held, joints free during the impact: Δq̇ = M⁻¹ [l1, 0]ᵀ J with the rigid bodies' mass
    # matrix upright (point-mass terms + each sphere's I about its centre + armature on its
    # own joint's diagonal).
    length = L1 + L2
    m11 = M1 * L1**2 + I1 + A1 + M2 * length**2 + I2
    m12 = M2 * (L2**2 + L1 * L2) + I2
    m22 = M2 * L2**2 + I2 + A2
    det = m11 * m22 - m12 * m12
    d1, d2 = m22 * L1 / det, -m12 * L1 / det  # per N·s
    v = (M1 * L1 * d1 + M2 * (length * d1 + L2 * d2)) / TOTAL  # CoM velocity per N·s
    x_c = FOOT * 0.075 / TOTAL
    z_c = (M1 * L1 + M2 * length + FOOT * 0.01) / TOTAL
    omega = math.sqrt(9.81 / z_c)
    return omega * (0.2 - x_c) / v, omega * (x_c + 0.05) / v


def test_rigid_body_capture_point_limit_by_hand():
    forward, backward = rigid_body_capture_point_limit()
    hand_forward, hand_backward = _hand_limits()
    assert hand_forward == pytest.approx(39.54, abs=0.01)  # the docs: 39.54 by hand, 39.56 MuJoCo
    # MuJoCo's push also moves the foot a little, and on the soft floor the settled foot
    # tilts ~0.007 deg, which moves the CoM ~0.16 mm back: 0.3 % of the heel's 50 mm.
    assert forward == pytest.approx(hand_forward, rel=2e-3)
    assert backward == pytest.approx(hand_backward, rel=5e-3)


def test_a_forward_push_past_80_percent_the_lq_servo_loses_the_mpc_recovers():
    # 32 N·s: 81 % of the rigid body's limit (39.56 N·s), 83 % of the point masses' (38.67).
    lq, _ = mujoco_push_run("lq", 32.0)
    assert lq.fell
    mpc, controller = mujoco_push_run("mpc", 32.0)
    assert recovered(mpc) and controller.counters.fallbacks == 0
    assert np.max(mpc.tilt) < math.radians(0.2)  # the sole stays (nearly) flat throughout
    # Why θ2 <= 0.5 rad: with the upper body free to 0.7 rad the rebound after the push takes
    # the CoP onto the heel, the light foot rocks on it, and the robot falls.
    wide, _ = mujoco_push_run("mpc", 32.0, joint_bounds=(-0.3, 0.3, -0.7, 0.7))
    assert wide.fell
    assert np.min(wide.p[wide.t < 1.3]) < -0.0495


def test_a_backward_push_past_80_percent_the_lq_servo_loses_the_mpc_recovers():
    # -8 N·s: 81 % of the rigid body's limit (9.90 N·s), 83 % of the point masses' (9.67).
    lq, _ = mujoco_push_run("lq", -8.0)
    assert lq.fell
    mpc, controller = mujoco_push_run("mpc", -8.0)
    assert recovered(mpc) and controller.counters.fallbacks == 0
    assert np.max(mpc.tilt) < math.radians(0.1)
