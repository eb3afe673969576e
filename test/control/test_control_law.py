"""The control law as the node calls it: ServoController.step and rest_command."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.law import ServoController, rest_command

K = two_mass_servo_design().K


def _numpy_law(k, theta, dtheta, z, v):
    return -k @ np.array([theta[0], theta[1], dtheta[0], dtheta[1], z, v])


def test_step_is_minus_k_x_with_the_integrators_updated_first():
    rng = np.random.default_rng(11)
    controller = ServoController(K)
    z = v = 0.0
    for _ in range(200):
        theta, dtheta = rng.normal(0, 0.2, 2), rng.normal(0, 0.5, 2)
        p, p_ref, dt = rng.normal(0, 0.05), rng.normal(0, 0.05), rng.uniform(1e-4, 1e-2)
        out = controller.step(*theta, *dtheta, p, p_ref, dt)
        z += dt * (p_ref - p)
        v += dt * theta[1]
        assert [out.u1, out.u2] == pytest.approx(_numpy_law(K, theta, dtheta, z, v), rel=1e-12,
                                                 abs=1e-12)
        assert out.integrating and not out.saturated
    assert (controller.z, controller.v) == pytest.approx((z, v), rel=1e-12, abs=1e-15)


def test_zero_dt_and_freeze_hold_the_integrators():
    controller = ServoController(K)
    controller.reset(z=0.01, v=-0.02)
    first = controller.step(0.1, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0)
    assert not first.integrating and (controller.z, controller.v) == (0.01, -0.02)
    frozen = controller.step(0.1, 0.2, 0.0, 0.0, 0.0, 0.1, 0.01, freeze=True)
    assert not frozen.integrating and (controller.z, controller.v) == (0.01, -0.02)
    assert [frozen.u1, frozen.u2] == pytest.approx(
        _numpy_law(K, (0.1, 0.2), (0.0, 0.0), 0.01, -0.02))


def test_anti_windup_stops_integrating_at_the_limit():
    limits = (0.5, 1.0)
    dt, error = 0.01, 0.2
    controller = ServoController(K, limits)
    # A large persistent ZMP error winds z up until u2 = −K_z2 z reaches its limit.
    outs = [controller.step(0.0, 0.0, 0.0, 0.0, 0.0, error, dt) for _ in range(500)]
    held = [k for k, o in enumerate(outs) if not o.integrating]
    assert held and held[0] < 100, "the integrator was never held"
    assert all(not o.integrating for o in outs[held[0]:])
    z_stuck = controller.z
    # One more integration step would push a command past its limit; the held one does not.
    pushed = _numpy_law(K, (0, 0), (0, 0), z_stuck + dt * error, controller.v)
    held_u = _numpy_law(K, (0, 0), (0, 0), z_stuck, controller.v)
    assert np.any(np.abs(pushed) > np.array(limits))
    assert np.all(np.abs(held_u) <= np.array(limits))
    for _ in range(100):
        controller.step(0.0, 0.0, 0.0, 0.0, 0.0, error, dt)
    assert controller.z == z_stuck
    # Integrating in the unwinding direction is allowed again.
    out = controller.step(0.0, 0.0, 0.0, 0.0, 0.4, 0.0, dt)
    assert out.integrating and controller.z < z_stuck
    for o in outs:
        assert abs(o.u1) <= limits[0] and abs(o.u2) <= limits[1]


def test_anti_windup_lets_integration_unwind_a_saturated_command():
    # θ1 = 0.3 rad puts both inputs far past the limits (10, 30): −K x = (−13.96, 35.64) at
    # z = 0. A ZMP error p_ref − p = +0.5 m moves z so that −K_z z pulls both back toward their
    # limits (−K_z1 z > 0 against u1 < 0, −K_z2 z < 0 against u2 > 0): integrating unwinds,
    # so it must go on although the command stays clipped. By hand, with v̇ = θ2 = 0:
    # z_k = k dt (p_ref − p), v_k = 0.
    limits, dt, error = (10.0, 30.0), 0.01, 0.5
    unclipped = _numpy_law(K, (0.3, 0.0), (0.0, 0.0), 0.0, 0.0)
    assert unclipped[0] < -limits[0] and unclipped[1] > limits[1]
    controller = ServoController(K, limits)
    for k in range(1, 6):
        out = controller.step(0.3, 0.0, 0.0, 0.0, 0.0, error, dt)
        assert out.integrating and out.saturated
        assert (out.u1, out.u2) == (-10.0, 30.0)
        assert controller.z == pytest.approx(k * dt * error, rel=1e-12)
        assert controller.v == 0.0
    # Still saturated after 5 steps (u2 reaches 30 only at z ≈ 0.046), and unwinding shows:
    law = _numpy_law(K, (0.3, 0.0), (0.0, 0.0), controller.z, 0.0)
    assert np.all(np.abs(law) < np.abs(unclipped)) and np.all(np.abs(law) > limits)
    # The opposite error winds both further past their limits: held at z = 0.
    winding = ServoController(K, limits)
    for _ in range(5):
        out = winding.step(0.3, 0.0, 0.0, 0.0, 0.0, -error, dt)
        assert not out.integrating and out.saturated
    assert (winding.z, winding.v) == (0.0, 0.0)


def test_saturated_command_is_clipped_and_flagged():
    limits = (0.5, 1.0)
    controller = ServoController(K, limits)
    out = controller.step(0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01)  # u = −K x far past the limits
    unclipped = _numpy_law(K, (0.3, 0.0), (0.0, 0.0), 0.0, 0.0)
    assert out.saturated
    assert (out.u1, out.u2) == (math.copysign(0.5, unclipped[0]), math.copysign(1.0, unclipped[1]))


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=300, deadline=None)
@given(st.lists(finite, min_size=6, max_size=6), st.floats(min_value=0.0, max_value=1.0),
       st.booleans())
def test_command_is_always_finite_and_within_the_limits(values, dt, freeze):
    limits = (10.0, 30.0)
    controller = ServoController(K, limits)
    for _ in range(3):
        out = controller.step(*values, dt, freeze)
        assert math.isfinite(out.u1) and math.isfinite(out.u2)
        assert abs(out.u1) <= limits[0] and abs(out.u2) <= limits[1]
        if not out.saturated:
            # Unclipped: exactly −K x with the integrators the step kept.
            law = _numpy_law(K, values[0:2], values[2:4], controller.z, controller.v)
            assert [out.u1, out.u2] == pytest.approx(law, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("position", range(7))
def test_non_finite_input_is_refused(bad, position):
    controller = ServoController(K, (10.0, 30.0))
    args = [0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.002]
    args[position] = bad
    with pytest.raises(ValueError, match="finite"):
        controller.step(*args)
    assert (controller.z, controller.v) == (0.0, 0.0)


def test_negative_dt_is_refused():
    with pytest.raises(ValueError):
        ServoController(K).step(0.0, 0.0, 0.0, 0.0, 0.0, 0.1, -0.001)


def test_gain_and_limit_checks():
    controller = ServoController(K)
    with pytest.raises(ValueError, match="2x6"):
        controller.set_gain(np.ones((1, 6)))
    with pytest.raises(ValueError, match="finite"):
        controller.set_gain(np.full((2, 6), math.nan))
    assert controller.gain == pytest.approx(K)  # a bad gain leaves the running one
    with pytest.raises(ValueError, match="limits"):
        ServoController(K, (0.0, 1.0))
    with pytest.raises(ValueError, match="limits"):
        controller.set_limits((1.0, math.nan))


def test_rest_command_damps_and_clips():
    assert rest_command(0.5, -2.0, 4.0, (10.0, 30.0)) == pytest.approx((-2.0, 8.0))
    assert rest_command(10.0, -10.0, 4.0, (10.0, 30.0)) == pytest.approx((-10.0, 30.0))
    assert rest_command(math.nan, 1.0, 4.0, (10.0, 30.0)) == pytest.approx((0.0, -4.0))


def test_match_command_gives_the_requested_command_and_keeps_steady_state_integrals():
    design = two_mass_servo_design()
    servo = ServoController(design.K)
    # A steady state of the loop: at rest, u = 0, integrators holding it there.
    theta = (0.09, 0.0, 0.0, 0.0)
    assert servo.match_command(*theta, 0.0, 0.0)
    z_ss, v_ss = servo.z, servo.v
    x = np.array([*theta, z_ss, v_ss])
    assert np.allclose(design.K @ x, 0.0, atol=1e-12)
    # Any requested command at any state is reproduced by u = -K x.
    state = (0.1, -0.3, 0.2, -0.4)
    assert servo.match_command(*state, 0.5, -1.5)
    u = -design.K @ np.array([*state, servo.z, servo.v])
    assert np.allclose(u, [0.5, -1.5], atol=1e-12)
    # A gain with no authority through the integrators leaves them alone.
    flat = np.array(design.K)
    flat[:, 4:] = 0.0
    other = ServoController(flat)
    other.reset(1.0, 2.0)
    assert not other.match_command(*state, 0.0, 0.0)
    assert (other.z, other.v) == (1.0, 2.0)
