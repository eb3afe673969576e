"""The balance loop through servo joints, closed in simulated time: each interface balances the
0.1 m step, the loop tends to the ideal acceleration loop as the servo stiffens (at the rate the
servo's lag predicts), the servo lead gives the ideal loop back, and a slow position servo needs
a design that knows the servo."""

from __future__ import annotations

import numpy as np
import pytest

from zmp_balance.analysis.servo import simulate_servo_loop
from zmp_balance.analysis.simulation import simulate_sampled
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.model import RobotParameters


@pytest.mark.parametrize("design", ["paper", "servo_inverse", "servo_aware"])
@pytest.mark.parametrize("interface", ["velocity", "position"])
def test_each_interface_balances_the_step_against_the_servo_plant(interface, design):
    run = simulate_servo_loop(design, interface, 10.0)
    m = run.metrics
    assert run.balanced and not run.left_support and not run.hit_limit
    assert m.zmp_final == pytest.approx(0.1, abs=2e-3)
    # The ideal loop (Fig. 7 of the paper) settles in 3.07 s with 13.8 mm undershoot; a 10 Hz
    # servo may cost a little, not a fall.
    assert m.settling_time < 3.5
    assert m.undershoot < 0.02
    assert run.clipped == 0


@pytest.fixture(scope="module")
def ideal_p() -> np.ndarray:
    """The paper's loop on θ̈ = u (simulation.simulate_sampled), on the 500 Hz grid."""
    ideal = simulate_sampled(two_mass_servo_design(rate_hz=500.0), RobotParameters(),
                             duration=8.0, rate_hz=500.0, physics_rate_hz=2000.0)
    return ideal.p[::4][:4000]


@pytest.mark.parametrize("interface", ["velocity", "position"])
def test_the_loop_tends_to_the_ideal_one_as_the_servo_stiffens(interface, ideal_p):
    """The servo's lag is 1/ω (velocity) or 2ζ/ω (position): to first order the ZMP's gap to
    the ideal loop scales like 1/f, so 10 → 50 Hz cuts it five-fold (after the gap the
    acceleration interface has too: it logs the ZMP one period earlier than simulate_sampled)."""
    floor = np.abs(simulate_servo_loop("paper", "acceleration", 1.0).p - ideal_p).max()
    assert floor < 5e-4
    gap = {f: np.abs(simulate_servo_loop("paper", interface, f).p - ideal_p).max() - floor
           for f in (10.0, 50.0)}
    assert gap[10.0] > 1e-3  # the servo does show
    assert 5.0 * 0.7 < gap[10.0] / gap[50.0] < 5.0 * 1.3


@pytest.mark.parametrize("interface", ["velocity", "position"])
def test_the_servo_lead_gives_back_the_ideal_loop_and_tolerates_a_wrong_servo_model(
        interface, ideal_p):
    """G G⁻¹ = 1: with the servo's inverse sent, the joint follows the integrated trajectory,
    so the ZMP is the ideal loop's up to the drive's one-period interpolation delay; a design
    for 0.7 f or 1.4 f leaves a gap, smaller than plain integration's."""
    floor = np.abs(simulate_servo_loop("paper", "acceleration", 1.0).p - ideal_p).max()
    for f in (1.0, 5.0):
        gap = np.abs(simulate_servo_loop("servo_inverse", interface, f).p - ideal_p).max()
        assert gap - floor < 1e-4  # measured 2-4e-5 m; plain integration: 3-37 mm
    plain = np.abs(simulate_servo_loop("paper", interface, 5.0).p - ideal_p).max()
    for assumed in (3.5, 7.0):
        run = simulate_servo_loop("servo_inverse", interface, 5.0, design_bandwidth_hz=assumed)
        assert run.balanced
        assert np.abs(run.p - ideal_p).max() < 0.6 * plain


@pytest.mark.parametrize("design", ["servo_inverse", "servo_aware"])
def test_a_slow_position_servo_needs_a_design_that_knows_the_servo(design):
    assert not simulate_servo_loop("paper", "position", 1.0).balanced
    run = simulate_servo_loop(design, "position", 1.0)
    assert run.balanced
    assert run.metrics.settling_time < 3.5


@pytest.mark.parametrize("interface", ["velocity", "position"])
def test_a_loop_held_by_tight_velocity_limits_never_sends_a_setpoint_outside_them(interface):
    vmax = np.array([0.03, 0.06])
    run = simulate_servo_loop("paper", interface, 5.0, velocity_limits=tuple(vmax),
                              duration=3.0)
    assert run.clipped > 0  # the limits do act
    s = run.setpoint
    assert np.all(np.isfinite(s))
    if interface == "position":
        assert np.all((-0.5 <= s[:, 0]) & (s[:, 0] <= 0.5))
        assert np.all((-1.5 <= s[:, 1]) & (s[:, 1] <= 1.5))
        assert np.all(np.abs(np.diff(s, axis=0)) <= vmax * 0.002 + 1e-15)
    else:
        assert np.all(np.abs(s) <= vmax)


def test_a_stiff_position_servo_turns_setpoint_jitter_into_cop_spikes():
    """θ̈ of a position servo follows ω² (timing error × setpoint velocity): 0.5 ms of arrival
    jitter is harmless at 5 Hz and tips the foot at 50 Hz; a velocity servo (ω, first order)
    keeps balancing at 50 Hz."""
    stiff = simulate_servo_loop("paper", "position", 50.0, jitter=5e-4)
    assert stiff.left_support and not stiff.balanced
    assert simulate_servo_loop("paper", "position", 5.0, jitter=5e-4).balanced
    assert simulate_servo_loop("paper", "velocity", 50.0, jitter=5e-4).balanced
    # Without jitter the same stiff servo balances: the spikes come from the timing alone.
    assert simulate_servo_loop("paper", "position", 50.0).balanced
