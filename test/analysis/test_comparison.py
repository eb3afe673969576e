"""Head-to-head: the one-mass loop's undershoot has a floor, the two-mass loop's has none."""

from __future__ import annotations

import math

import control
import hand_built_loop
import numpy as np
import pytest
import scipy.signal

from zmp_balance.analysis.comparison import (
    closed_loop_rhp_zeros,
    direct_term_weights,
    discretization_report,
    head_to_head,
    initial_zmp_slope,
    input_reversal_time,
    physics_rate_for,
    undershoot_lower_bound,
)
from zmp_balance.analysis.simulation import simulate_linear
from zmp_balance.control.design import LqWeights, two_mass_servo_design
from zmp_balance.control.model import RobotParameters, two_mass_output_matrices

ROBOT = RobotParameters()
Q = math.sqrt(ROBOT.g / ROBOT.l1)


@pytest.fixture(scope="module")
def table():
    return head_to_head(ROBOT)


def _metrics_of(t, y, step=1.0, delta=0.02):
    undershoot = max(0.0, -y.min() * math.copysign(1.0, step))
    outside = np.nonzero(np.abs(y - step) > delta * abs(step))[0]
    return undershoot, float(t[outside[-1]]) if outside.size else 0.0


@pytest.mark.parametrize("a", [2.0, 5.0, 10.0, 30.0])
def test_undershoot_bound_holds_for_known_nonminimum_phase_systems(a):
    # T(s) = (1 − s/q) a² / (s + a)²: T(0) = 1, a real RHP zero at q.
    q = 3.0
    system = scipy.signal.lti([-a * a / q, a * a], [1.0, 2 * a, a * a])
    t = np.linspace(0.0, 20.0, 40001)
    _, y = scipy.signal.step(system, T=t)
    undershoot, settling = _metrics_of(t, y)
    bound = undershoot_lower_bound(q, settling, step=1.0)
    assert undershoot >= bound
    # The bound is what the ∫ e^{−qt} y dt = 0 identity gives: check that identity too.
    assert np.trapezoid(np.exp(-q * t) * y, t) == pytest.approx(0.0, abs=5e-5)  # scale 1/q


def test_undershoot_bound_formula_and_checks():
    assert undershoot_lower_bound(2.0, 1.5, 0.1) == pytest.approx(0.098 / (math.exp(3.0) - 1))
    assert undershoot_lower_bound(2.0, 0.0) == math.inf
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="zero"):
            undershoot_lower_bound(bad, 1.0)
    with pytest.raises(ValueError, match="settling_time"):
        undershoot_lower_bound(2.0, -1.0)


def test_one_mass_undershoot_never_goes_away(table):
    rows = [r for r in table if r.model == "one-mass"]
    assert len(rows) >= 9
    for r in rows:
        assert r.undershoot > 0.0
        assert r.undershoot >= r.bound_one_mass  # the Middleton bound, every tuning
        assert r.rhp_zeros == pytest.approx([Q], rel=1e-6)  # pinned by the plant
        assert r.initial_slope < 0.0  # it starts backwards
    # The faster the loop, the deeper the dip: quickest rows undershoot the most.
    quick = [r for r in rows if r.rise_time < 1.2]
    slow = [r for r in rows if r.rise_time > 1.7]
    assert quick and slow
    assert min(r.undershoot for r in quick) > max(r.undershoot for r in slow)
    assert min(r.undershoot for r in quick) > 0.02  # over 20 % of the step


def test_two_mass_undershoot_can_be_tuned_away(table):
    rows = {r.tuning: r for r in table if r.model == "two-mass"}
    paper = rows["paper"]
    # Fig. 7(d): brief, 13.735 mm by the hand-built loop (the 1 ms grid sees it 1e-7 m short).
    hand = hand_built_loop.step_figures(step=0.1, duration=6.0, dt=1e-4)
    assert hand.undershoot - 1e-7 < paper.undershoot <= hand.undershoot
    # The paper's transient is a zero of the controller, not of the plant: not at √(g/l1).
    assert len(paper.rhp_zeros) == 1 and abs(paper.rhp_zeros[0] - Q) > 0.05
    series = [rows[k] for k in ("qz=5e4", "qz=5e4, rho=1e4", "qz=5e4, rho=1e5",
                                "qz=5e4, rho=1e6")]
    undershoots = [r.undershoot for r in series]
    assert np.all(np.diff(undershoots) < 0.0)
    assert undershoots[-1] < 1e-4 < 0.01 < undershoots[0]
    # ... with the rise time held: within 10 % of the unpenalised loop.
    assert max(abs(r.rise_time / series[0].rise_time - 1.0) for r in series) < 0.1
    # ... and the controller's zero pushed to the right as ρ grows.
    zeros = [r.rhp_zeros[0] for r in series]
    assert np.all(np.diff(zeros) > 0.0)
    # Some two-mass loop undershoots less than ANY one-mass loop that settles as fast.
    assert any(r.undershoot < r.bound_one_mass for r in rows.values())


def test_two_mass_rows_obey_the_bound_of_their_own_controller_zero(table):
    for r in table:
        if r.model == "two-mass" and r.rhp_zeros:
            assert r.undershoot >= undershoot_lower_bound(r.rhp_zeros[0], r.settling_time)


def test_paper_transient_is_the_first_input_direction():
    design = two_mass_servo_design(ROBOT)
    result = simulate_linear(design, duration=5.0, dt=1e-4)
    # p ≈ −D K_z r t at first: the initial slope from the simulation.
    slope = (result.p[10] - result.p[0]) / (result.t[10] - result.t[0]) / 0.1
    assert slope == pytest.approx(initial_zmp_slope(design), rel=2e-2)
    _, d = two_mass_output_matrices(ROBOT)
    assert initial_zmp_slope(design) == pytest.approx(-float((d @ design.K[:, 4])[0]))
    assert initial_zmp_slope(design) < 0.0
    # u1 starts forward, u2 backward; both reverse before the ZMP is far along.
    assert result.u[100, 0] > 0.0 and result.u[100, 1] < 0.0
    # The first sample past each sign change of the hand-built loop's inputs (0.7664 s,
    # 0.7656 s), on this 0.1 ms grid.
    reversal = input_reversal_time(result.t, result.u, 0)
    hand = hand_built_loop.input_reversals()
    assert hand[0] <= reversal < hand[0] + 1e-4
    assert hand[1] <= input_reversal_time(result.t, result.u, 1) < hand[1] + 1e-4
    below = result.t[result.p < 0.0]
    assert below.max() < reversal


def test_direct_term_penalty_turns_the_first_input_toward_the_null_space_of_d():
    _, d = two_mass_output_matrices(ROBOT)
    slopes = []
    for rho in (0.0, 1e3, 1e4, 1e5, 1e6):
        design = two_mass_servo_design(ROBOT, direct_term_weights(ROBOT, LqWeights(), rho))
        slopes.append(initial_zmp_slope(design))
        assert np.all(design.closed_loop_poles.real < 0.0)
    assert np.all(np.diff(slopes) > 0.0) and abs(slopes[-1]) < 0.05 * abs(slopes[0])
    weights = direct_term_weights(ROBOT, LqWeights(), 10.0)
    assert weights.R_tilde == pytest.approx(LqWeights().R_tilde + 10.0 * d.T @ d)
    with pytest.raises(ValueError, match="rho"):
        direct_term_weights(ROBOT, LqWeights(), -1.0)


def test_closed_loop_zeros_of_the_paper_design():
    # Against python-control's zeros of T built without zmp_balance: +3.2479 rad/s.
    hand = np.asarray(control.zeros(hand_built_loop.closed_loop()))
    rhp = hand[(hand.real > 0.0) & (np.abs(hand.imag) < 1e-9)].real
    assert rhp.size == 1 and 3.0 < rhp[0] < 3.5
    zeros = closed_loop_rhp_zeros(two_mass_servo_design(ROBOT))
    assert zeros == pytest.approx([rhp[0]], rel=1e-8)


def test_discretization_report_is_first_order_in_the_period():
    base, rows = discretization_report(ROBOT, rates=(100.0, 200.0, 500.0, 1000.0),
                                       duration=6.0)
    changes = np.array([r.gain_change for r in rows])
    periods = 1.0 / np.array([r.rate_hz for r in rows])
    assert np.all(np.diff(changes) < 0.0)
    assert (changes / periods).max() / (changes / periods).min() < 1.05
    assert abs(rows[-1].d_rise) <= 0.005 and abs(rows[-1].d_undershoot) < 1e-4
    # The continuous loop's rise on the 1 ms grid: at most one sample after the true 90 %
    # crossing of the hand-built loop (1.8439 s).
    hand = hand_built_loop.step_figures(step=0.1, duration=6.0, dt=1e-4)
    assert hand.rise_time <= base["rise_time"] < hand.rise_time + 1e-3
    # The nonlinear plant's p(6 s) is still 1.03e-5 m past the step (hand-built continuous loop
    # on the exact ZMP); the sampled designs approach it at first order: 2.9e-4 m·Hz / rate.
    _, exact = hand_built_loop.nonlinear_step(step=0.1, duration=6.0)
    for r in rows:
        assert abs(r.nonlinear["zmp_final"] - exact[-1]) <= 4e-4 / r.rate_hz


def test_physics_rate_is_a_multiple_of_the_control_rate():
    assert physics_rate_for(500.0) == 1000.0
    assert physics_rate_for(300.0) == 1200.0
    assert physics_rate_for(2000.0) == 2000.0
    with pytest.raises(ValueError):
        physics_rate_for(0.0)
