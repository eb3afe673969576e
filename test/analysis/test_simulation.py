"""Closed-loop simulation and the step metrics: the paper's Fig. 7 claims."""

from __future__ import annotations

import math

import control
import hand_built_loop
import numpy as np
import pytest
import scipy.integrate

from zmp_balance.analysis.simulation import (
    Reference,
    simulate_linear,
    simulate_sampled,
    step_metrics,
)
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.model import RobotParameters, linear_zmp

ROBOT = RobotParameters()
DT = 1e-3  # simulate_linear's default output grid [s]


@pytest.fixture(scope="module")
def design():
    return two_mass_servo_design()


@pytest.fixture(scope="module")
def hand():
    """Rise, settling and undershoot of the paper's loop built without zmp_balance."""
    return hand_built_loop.step_figures(step=0.1, duration=10.0, dt=DT / 10)


@pytest.fixture(scope="module")
def fig7(design):
    return simulate_linear(design, Reference("step", 0.1), duration=10.0)


def test_linear_simulation_matches_an_independent_ode_solution(design, fig7):
    # ẋ = A x + B u + e_z p_ref, u = −K x, integrated by an adaptive RK with tight tolerances.
    a, b = design.servo.system.A, design.servo.system.B

    def rhs(t, x):
        u = -design.K @ x
        dx = a @ x + b @ u
        dx[4] += 0.1
        return dx

    sol = scipy.integrate.solve_ivp(rhs, (0.0, 10.0), np.zeros(6), t_eval=fig7.t[::250],
                                    rtol=1e-10, atol=1e-12)
    assert fig7.x[::250] == pytest.approx(sol.y.T, abs=1e-8)
    # p = C1 θ + D u, independently through the model's linear ZMP.
    for k in range(0, fig7.t.size, 500):
        th1, th2 = fig7.x[k, :2]
        assert fig7.p[k] == pytest.approx(linear_zmp(ROBOT, th1, th2, *fig7.u[k]), abs=1e-12)


def test_steady_state_tracks_the_reference_and_straightens_the_upper_body(design):
    result = simulate_linear(design, Reference("step", 0.1), duration=25.0)
    assert result.p[-1] == pytest.approx(0.1, abs=1e-6)
    assert abs(result.theta[-1, 1]) < 1e-5  # θ2 → 0 thanks to v = ∫θ2
    # All the ZMP then comes from the ankle: θ1 = p / C1[0].
    assert result.theta[-1, 0] == pytest.approx(0.1 / (1.0 + 40 * 0.5 / 70), rel=1e-4)
    assert np.max(np.abs(result.dtheta[-1])) < 1e-5


def test_fig7_response_is_the_hand_built_loop_s(fig7):
    # The whole p(t) against python-control's step response of a loop built without
    # zmp_balance (matrices of eq. 7 by hand, lqr with the cross weight): any wrong model, cost
    # or gain shows here, not only in the figures below.
    t = fig7.t[::10]
    hand = 0.1 * np.asarray(control.step_response(hand_built_loop.closed_loop(), T=t).outputs)
    assert np.max(np.abs(fig7.p[::10] - hand.reshape(-1))) < 1e-9


def test_fig7_quick_tracking(fig7, hand):
    m = fig7.metrics
    assert m is not None
    # The metrics are read on the 1 ms grid: the first sample at or past 90 % comes at most one
    # sample after the true crossing, the last sample outside ±2 % at most one before the
    # true last exit (1.8439 s and 2.6195 s for the paper's loop).
    assert hand.rise_time <= m.rise_time < hand.rise_time + DT
    assert hand.settling_time - DT < m.settling_time <= hand.settling_time
    assert m.zmp_final == pytest.approx(hand.final, abs=1e-9)


def test_fig7_large_upper_body_motion(fig7):
    m = fig7.metrics
    # "the second link ... moves in a large way so that the input of the first link can be
    # suppressed" (Fig. 7(a), (c)).
    assert m.theta2_peak > 2.5 * m.theta1_peak
    assert m.u_peak[1] > 2.5 * m.u_peak[0]


def test_fig7_brief_opposite_direction_transient(fig7, hand):
    m = fig7.metrics
    # 13.735 mm. The grid's largest dip is within DT/2 of the true one, where p' = 0 and
    # p'' ≈ 0.66 m/s²: at most ½ p'' (DT/2)² ≈ 1e-7 m shallower, never deeper.
    assert hand.undershoot - 1e-7 < m.undershoot <= hand.undershoot
    assert 0.0 < m.undershoot < 0.2 * 0.1  # present but small
    negative = fig7.t[fig7.p < 0.0]
    assert negative.size and negative.max() < 1.0  # over within the first second
    assert np.all(fig7.p[fig7.t >= 1.0] > 0.0)


def _sampled_error(design, reference_p, zmp_model, rate):
    """max |p| difference of the sampled loop at ``rate`` (physics at the same rate) from a
    continuous-time reference on the 1 ms grid, and the sampled result."""
    sampled = simulate_sampled(design, ROBOT, Reference("step", 0.1), duration=10.0,
                               rate_hz=rate, physics_rate_hz=rate, zmp_model=zmp_model)
    every = round(rate / 1000.0)
    return float(np.max(np.abs(sampled.p[::every] - reference_p))), sampled


def test_sampled_linear_plant_converges_to_the_continuous_simulation(design, fig7):
    # The sampled loop (command held over a period, the ZMP measured with the acceleration
    # still in force) departs from the continuous one by O(h): 4e-5 m at 1 ms, half at 0.5 ms.
    error_1k, sampled = _sampled_error(design, fig7.p, "linear", 1000.0)
    error_2k, _ = _sampled_error(design, fig7.p, "linear", 2000.0)
    assert error_1k < 5e-5
    assert error_1k / error_2k == pytest.approx(2.0, rel=0.05)
    # |min a − min b| <= max |a − b|: the undershoots can differ by no more than that.
    assert abs(sampled.metrics.undershoot - fig7.metrics.undershoot) <= error_1k


def test_sampled_nonlinear_plant_converges_to_a_hand_built_continuous_one(design):
    # Reference: θ̈ = u = −K x with the exact ZMP of the two masses written out again and
    # integrated by an adaptive RK (hand_built_loop.nonlinear_step). Again O(h).
    _, exact = hand_built_loop.nonlinear_step(step=0.1, duration=10.0, dt=DT)
    error_1k, _ = _sampled_error(design, exact, "nonlinear", 1000.0)
    error_2k, _ = _sampled_error(design, exact, "nonlinear", 2000.0)
    assert error_1k < 5e-5
    assert error_1k / error_2k == pytest.approx(2.0, rel=0.05)


def test_nonlinear_plant_is_linear_for_small_steps(design):
    step = 1e-3
    nonlinear = simulate_sampled(design, ROBOT, Reference("step", step), duration=5.0,
                                 rate_hz=1000.0, zmp_model="nonlinear")
    linear = simulate_sampled(design, ROBOT, Reference("step", step), duration=5.0,
                              rate_hz=1000.0, zmp_model="linear")
    assert np.max(np.abs(nonlinear.p - linear.p)) / step < 2e-2


@pytest.fixture(scope="module")
def nonlinear_continuous():
    """Figures of the continuous controller on the exact-ZMP plant, built by hand (1.690 s
    rise, 3.070 s settling, 13.749 mm undershoot)."""
    t, p = hand_built_loop.nonlinear_step(step=0.1, duration=12.0, dt=DT / 10)
    return hand_built_loop.figures_of(t, p, 0.1)


@pytest.mark.parametrize("rate", [100.0, 200.0, 500.0, 1000.0])
def test_discrete_designs_track_on_the_nonlinear_plant(rate, nonlinear_continuous):
    design = two_mass_servo_design(ROBOT, rate_hz=rate)
    result = simulate_sampled(design, ROBOT, Reference("step", 0.1), duration=12.0,
                              rate_hz=rate, zmp_model="nonlinear", limits=(10.0, 30.0))
    m = result.metrics
    assert m.zmp_final == pytest.approx(0.1, abs=1e-6)
    assert abs(m.theta2_final) < 1e-3
    # The sampled design converges to the continuous one at first order in h = 1/rate
    # (test_design); so do the figures: 26 ms of rise at 100 Hz, 2 ms at 1 kHz. Bound: 3 h
    # plus the 1 ms grid the figures are read on; the undershoot moves by 8.5e-5 m at 100 Hz.
    ref = nonlinear_continuous
    h = 1.0 / rate
    assert abs(m.rise_time - ref.rise_time) <= 3.0 * h + DT
    assert abs(m.settling_time - ref.settling_time) <= 3.0 * h + DT
    assert abs(m.undershoot - ref.undershoot) <= 0.01 * h


def test_step_metrics_of_a_known_signal():
    t = np.linspace(0.0, 10.0, 100001)
    p = 0.1 * (1.0 - np.exp(-t))  # rise: 1 − e^{−t} = 0.9; settling: e^{−t} = 0.02
    theta = np.column_stack([np.sin(t), 2.0 * np.cos(t)])
    u = np.column_stack([-3.0 * np.ones_like(t), t])
    m = step_metrics(t, p, theta, u, 0.1)
    assert m.rise_time == pytest.approx(math.log(10.0), abs=1e-4)
    assert m.settling_time == pytest.approx(math.log(50.0), abs=1e-4)
    assert m.undershoot == 0.0
    assert m.theta1_peak == pytest.approx(1.0, abs=1e-6) and m.theta2_peak == pytest.approx(2.0)
    assert m.u_peak == pytest.approx((3.0, 10.0))
    dip = p - 0.05 * np.sin(math.pi * t) * (t < 1.0)  # starts backwards: slope 0.1 − 0.05π
    assert step_metrics(t, dip, theta, u, 0.1).undershoot == pytest.approx(-dip.min())
    assert -dip.min() > 0.005
    negative = step_metrics(t, -p, theta, u, -0.1)  # a step backwards undershoots forwards
    assert negative.rise_time == pytest.approx(math.log(10.0), abs=1e-4)
    with pytest.raises(ValueError):
        step_metrics(t, p, theta, u, 0.0)


def test_ramp_and_sine_references(design):
    ramp = simulate_linear(design, Reference("ramp", 0.02), duration=10.0)
    assert ramp.metrics is None
    # A type-1 servo follows a ramp with a constant lag: the error settles, it does not grow.
    error = ramp.p_ref - ramp.p
    assert abs(error[-1] - error[-2000]) < 1e-4
    sine = simulate_linear(design, Reference("sine", 0.05, period=20.0), duration=20.0)
    assert np.max(np.abs(sine.p_ref - sine.p)[sine.t > 5.0]) < 0.02
    with pytest.raises(ValueError, match="profile"):
        Reference("triangle")
    with pytest.raises(ValueError, match="duration"):
        simulate_linear(design, duration=0.0)


def test_a_run_too_long_for_memory_is_refused_before_allocating(design):
    from zmp_balance.analysis.simulation import MAX_SAMPLES

    with pytest.raises(ValueError, match=r"duration = 1000000000.0 s: 1e\+12 samples"):
        simulate_linear(design, duration=1e9)
    sampled = two_mass_servo_design(ROBOT, rate_hz=500.0)
    too_long = 1.001 * MAX_SAMPLES / 1000.0
    with pytest.raises(ValueError, match="duration"):
        simulate_sampled(sampled, ROBOT, duration=too_long, rate_hz=500.0)
