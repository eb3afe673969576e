"""The hand-built servo loop (hand_built_loop.servo_closed_loop, the DDS tests' expectation)
against zmp_balance's own closed-loop evaluation through the servo-drive plant (discrete design,
drive interpolation, nonlinear ZMP, limits): two implementations of the same loop that share
no code agree on the undershoot, the figure the servo's lag and the lead change most."""

from __future__ import annotations

import hand_built_loop
import pytest

from zmp_balance.analysis.servo import simulate_servo_loop


@pytest.mark.parametrize(("interface", "bandwidth", "design"), [
    ("position", 2.0, "paper"), ("position", 2.0, "servo_inverse"),
    ("velocity", 2.0, "paper"), ("position", 10.0, "paper")])
def test_the_hand_built_servo_loop_agrees_with_the_evaluation(interface, bandwidth, design):
    lead = design == "servo_inverse"
    hand = hand_built_loop.servo_step_figures(interface, bandwidth, duration=3.0, lead=lead)
    run = simulate_servo_loop(design, interface, bandwidth, duration=3.0,
                              physics_rate_hz=1000.0, servo_acceleration_limits=(10.0, 30.0))
    # Measured: within 0.05 mm (13.74-19.96 mm); the nonlinear ZMP and the 500 Hz design
    # move the rise time (1.70 against 1.84 s), not the undershoot.
    assert run.metrics.undershoot == pytest.approx(hand.undershoot, abs=2e-4)
