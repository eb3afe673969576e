"""Support-aware balance in closed loop: pushes the LQ servo loses and the MPC recovers, the ZMP
kept inside the foot, the capture-point limit by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.analysis.support import (
    capture_point_limit,
    com_height,
    hip_push_velocity,
    push_run,
    reference_run,
)
from zmp_balance.control.model import RobotParameters

ROBOT = RobotParameters()


def test_hip_push_moves_m1_only_with_the_impulse_over_m1():
    # Hand: Δθ̇1 = J / (m1 l1) = 20 / 30, Δθ̇2 = −(l1 + l2)/l2 Δθ̇1 = −3 Δθ̇1.
    d1, d2 = hip_push_velocity(ROBOT, 20.0)
    assert (d1, d2) == pytest.approx((2.0 / 3.0, -2.0), rel=1e-12)
    # Momentum: m1's velocity l1 Δθ̇1 carries all of J; m2 (velocity (l1+l2)Δθ̇1 + l2 Δθ̇2) none.
    assert 30.0 * 1.0 * d1 == pytest.approx(20.0, rel=1e-12)
    assert 1.5 * d1 + 0.5 * d2 == pytest.approx(0.0, abs=1e-12)


def test_capture_point_limit_by_hand():
    # z_c = (30·1 + 40·1.5)/70 = 9/7 m; ω = sqrt(9.81·7/9) = 2.7622 1/s;
    # forward 70·ω·0.2 = 38.671 N·s, backward 70·ω·0.05 = 9.668 N·s.
    assert com_height(ROBOT) == pytest.approx(9.0 / 7.0, rel=1e-12)
    forward, backward = capture_point_limit(ROBOT, (-0.05, 0.2))
    assert forward == pytest.approx(38.671, abs=1e-3)
    assert backward == pytest.approx(9.668, abs=1e-3)
    assert forward / backward == pytest.approx(4.0, rel=1e-12)


@pytest.mark.parametrize("impulse", [25.0, -13.5])
def test_a_push_the_lq_servo_loses_the_mpc_recovers(impulse):
    lq = push_run("lq", impulse)
    assert lq.fallen and not lq.recovered
    mpc = push_run("mpc", impulse)
    assert not mpc.fallen and mpc.recovered and mpc.fallbacks == 0
    assert mpc.max_tilt < 0.01


@pytest.mark.parametrize("impulse", [20.0, -7.0])
def test_the_zmp_stays_in_the_foot_where_the_lq_servo_goes_past_it(impulse):
    # Bolted foot (the ZMP is not clamped): the LQ servo's ZMP leaves the support interval by
    # centimetres, the MPC's stays inside it (and within its margin, mpc.zmp_margin = 5 mm,
    # up to 1 mm).
    lq = push_run("lq", impulse, tipping=False)
    assert lq.excursion > 0.04
    mpc = push_run("mpc", impulse, tipping=False)
    assert mpc.excursion == 0.0
    assert np.max(mpc.p) < 0.2 - 0.004 and np.min(mpc.p) > -0.05 + 0.004
    assert mpc.recovered


def test_step_response_is_the_lq_servos_and_settles_within_one_percent():
    lq = reference_run("lq", 0.1, tipping=True)
    mpc = reference_run("mpc", 0.1, tipping=True)
    assert np.array_equal(lq.p, mpc.p) and mpc.active == 0
    assert mpc.p_final == pytest.approx(0.1, rel=0.01)


def test_reference_beyond_the_foot_is_clamped_and_settles_without_a_tip():
    run = reference_run("mpc", 0.3, tipping=True)
    assert not run.fallen and run.max_tilt == 0.0
    assert run.p_final == pytest.approx(0.19, abs=0.003)
    assert np.max(run.p) < 0.2 - 0.005 and math.isfinite(run.p_final)  # 1 cm margin, less the
    # nonlinear and integrator mismatch of the prediction (a few mm)


def test_a_reference_clamped_onto_the_mpc_bound_winds_up_and_one_inside_it_settles():
    # Why mpc.zmp_margin <= reference_margin - 2 mm (config.schema.MPC_REFERENCE_GAP): the
    # reference 0.3 m is clamped to 0.2 - 0.01 = 0.19 m. With the MPC's bound 5 mm outside
    # that (the default) the ZMP settles at 0.19 m; with the bound at 0.19 m itself the
    # integrator winds up against it and the ZMP chatters by centimetres after ~4.5 s.
    clamp = 0.2 - 0.01
    inside = reference_run("mpc", 0.3, tipping=True, duration=10.0)
    last = inside.p[inside.t >= 9.0]
    assert np.max(np.abs(last - clamp)) < 2e-4
    assert inside.max_tilt == 0.0 and np.max(inside.p) < 0.2
    on_bound = reference_run("mpc", 0.3, tipping=True, duration=10.0, zmp_margin=0.01)
    late = on_bound.p[on_bound.t >= 5.0]
    assert np.max(late) - np.min(late) > 0.01
