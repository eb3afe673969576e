"""Setpoint integration for velocity and position command interfaces: exact integration, the
leak's drift bound, limits under bad input, start from the measured state, bumpless switch."""

from __future__ import annotations

import math
import random

import pytest

from zmp_balance.config import controller_config, plant_config
from zmp_balance.control.interfaces import InterfaceLimits, SetpointIntegrator
from zmp_balance.errors import ParameterError
from zmp_balance.plants.plant import make_plant

DT = 0.002
LIMITS = InterfaceLimits(position=(-0.5, 0.5, -1.5, 1.5), velocity=(2.0, 4.0),
                         acceleration=(10.0, 30.0))


def make(interface: str, tau: float = math.inf, state=(0.0, 0.0, 0.0, 0.0)
         ) -> SetpointIntegrator:
    integ = SetpointIntegrator(interface, LIMITS, tau)
    assert integ.reinitialise(*state)
    return integ


@pytest.mark.parametrize("interface", ["velocity", "position", "acceleration"])
def test_a_held_acceleration_is_integrated_exactly_from_the_measured_state(interface):
    theta0, w0, u = (0.01, -0.02), (0.1, -0.3), (1.5, -2.5)
    integ = make(interface, state=(*theta0, *w0))
    n = 50
    for _ in range(n):
        sp = integ.update(*u, DT)
    t = n * DT
    for j in range(2):
        # θ(t) = θ0 + w0 t + u t²/2, w(t) = w0 + u t (hand formula for a constant θ̈).
        assert integ.position[j] == pytest.approx(theta0[j] + w0[j] * t + 0.5 * u[j] * t * t,
                                                  abs=1e-15)
        assert integ.velocity[j] == pytest.approx(w0[j] + u[j] * t, abs=1e-14)
        expected = {"acceleration": u[j], "velocity": integ.velocity[j],
                    "position": integ.position[j]}[interface]
        assert sp.values[j] == expected
    assert not sp.clipped


def test_the_first_setpoint_is_one_period_ahead_of_the_measured_state():
    measured = (0.1, -0.2, 0.3, -0.4)
    for interface in ("position", "velocity"):
        integ = SetpointIntegrator(interface, LIMITS, 1.0)
        with pytest.raises(RuntimeError):
            integ.update(1.0, 1.0, DT)  # never from nowhere
        sp = integ.update(2.0, -3.0, DT, measured)  # initialises from measured, then integrates
        if interface == "position":
            assert sp.values[0] == pytest.approx(0.1 + DT * 0.3 + 0.5 * DT * DT * 2.0, abs=1e-15)
            assert sp.values[1] == pytest.approx(-0.2 - DT * 0.4 - 0.5 * DT * DT * 3.0,
                                                 abs=1e-15)
        else:
            assert sp.values == pytest.approx((0.3 + DT * 2.0, -0.4 - DT * 3.0), abs=1e-15)


def _drift(tau: float, delta: float, steps: int):
    """The joint accelerates at δ that u = 0 does not predict; the integrator runs on."""
    integ = make("position", tau)
    theta = dtheta = 0.0
    ew_max = 0.0
    for _ in range(steps):
        integ.update(0.0, 0.0, DT, (theta, 0.0, dtheta, 0.0))
        theta += DT * dtheta + 0.5 * DT * DT * delta
        dtheta += DT * delta
        ew_max = max(ew_max, abs(integ.velocity[0] - dtheta))
    return integ.position[0] - theta, integ.velocity[0] - dtheta, ew_max


def test_the_leak_bounds_the_drift_by_tau_times_the_unmodelled_acceleration():
    tau, delta = 0.5, 0.005  # the joint stays inside its limits (θ(10 s) = 0.25 rad)
    er, ew, ew_max = _drift(tau, delta, round(20 * tau / DT))
    # Discrete steady state of e_w' = (1 − λ) e_w − dt δ and
    # e_r' = (1 − λ) e_r + dt e_w − dt² δ / 2, λ = dt/τ (derived in the module docstring):
    assert ew == pytest.approx(-tau * delta, rel=1e-6)
    assert er == pytest.approx(-tau * tau * delta - 0.5 * tau * DT * delta, rel=1e-6)
    assert ew_max <= tau * delta * (1 + 1e-9)
    # Without the leak the same δ grows e_w like δ t and e_r like δ t²/2, without bound.
    t = 20 * tau
    er_inf, ew_inf, _ = _drift(math.inf, delta, round(t / DT))
    assert ew_inf == pytest.approx(-delta * t, rel=1e-9)
    assert er_inf == pytest.approx(-0.5 * delta * t * t, rel=1e-6)


BAD = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e6, -1e6, 0.0, 3.0, -7.0]


@pytest.mark.parametrize("interface", ["velocity", "position"])
@pytest.mark.parametrize("seed", range(4))
def test_a_setpoint_never_leaves_its_limits_whatever_comes_in(interface, seed):
    rng = random.Random(seed)
    integ = make(interface, tau=rng.choice([0.05, 1.0, math.inf]), state=(0.45, -1.4, 1.9, -3.9))
    clipped = 0
    for _ in range(3000):
        u = [rng.choice(BAD) if rng.random() < 0.5 else rng.uniform(-60, 60) for _ in range(2)]
        dt = rng.choice([DT, DT, DT, 0.0, 1e-9, 0.5, 1e300, math.nan, -DT, math.inf])
        measured = None if rng.random() < 0.2 else [
            rng.choice(BAD) if rng.random() < 0.05 else rng.uniform(-2, 2) for _ in range(4)]
        before = list(integ.position)
        sp = integ.update(u[0], u[1], dt, measured)
        clipped += sp.clipped
        for j in range(2):
            low, high = LIMITS.position_range(j)
            vmax = LIMITS.velocity[j]
            r, w = integ.position[j], integ.velocity[j]
            assert math.isfinite(r) and math.isfinite(w)
            assert low <= r <= high
            assert -vmax <= w <= vmax
            step_dt = dt if math.isfinite(dt) and dt >= 0 else 0.0
            assert abs(r - before[j]) <= vmax * step_dt + 1e-12
            value = sp.values[j]
            assert math.isfinite(value)
            if interface == "position":
                assert low <= value <= high
            else:
                assert -vmax <= value <= vmax
    c = integ.counters
    assert c.rejected > 0 and c.acceleration_clipped > 0 and c.bad_dt > 0
    assert c.position_clipped + c.velocity_clipped > 0 and clipped > 0


def test_a_position_setpoint_at_its_limit_stays_there_and_does_not_wind_up():
    integ = make("position", state=(0.49, 0.0, 0.0, 0.0))
    for _ in range(500):
        sp = integ.update(10.0, 0.0, DT)
    assert sp.values[0] == 0.5 and integ.velocity[0] == 0.0
    assert integ.counters.position_clipped > 0
    # Commanding back moves it off the limit at once: no wound-up velocity to undo.
    sp = integ.update(-10.0, 0.0, DT)
    assert sp.values[0] == pytest.approx(0.5 - 0.5 * DT * DT * 10.0, abs=1e-15)


def test_a_velocity_setpoint_never_drives_a_joint_past_its_position_limit():
    integ = make("velocity", state=(0.5, 0.0, 1.0, 0.0))
    sp = integ.update(5.0, 0.0, DT, (0.5, 0.0, 1.0, 0.0))
    assert sp.values[0] == 0.0 and sp.clipped
    sp = integ.update(-5.0, 0.0, DT, (0.5, 0.0, 0.0, 0.0))
    assert sp.values[0] < 0.0  # back into the range is allowed


def test_a_bad_integrator_is_refused_and_bad_parameters_are_one_parameter_error():
    with pytest.raises(ValueError, match="interface"):
        SetpointIntegrator("torque", LIMITS, 1.0)
    with pytest.raises(ValueError, match="leak_time_constant"):
        SetpointIntegrator("position", LIMITS, 0.0)
    # The parameters that make these are checked where they are read (zmp_balance.config).
    for name, value in (("velocity_limits", [1.0, math.nan]),
                        ("joint_position_limits", [0.5, -0.5, -1.0, 1.0]),
                        ("setpoint_leak_time_constant", 0.0), ("command_interface", "torque")):
        with pytest.raises(ParameterError, match=name):
            controller_config({name: value})
    assert not SetpointIntegrator("position", LIMITS, 1.0).reinitialise(math.nan, 0.0, 0.0,
                                                                         0.0)


def _safe_then_active(reinitialise_at_switch: bool):
    """A 20 Hz position servo: 0.1 s of safe mode (u = −4 θ̇) from moving joints, then an active
    command (a PD toward θ = 0.05) for 0.5 s. Returns the logs around the switch."""
    moving = (0.0, 0.0, 0.4, -0.3)  # the joints move when safe mode starts
    config = plant_config({"acceleration_limits": [50.0, 100.0], "physics_rate_hz": 2000.0,
                           "initial_state": list(moving), "command_interface": "position",
                           "servo.bandwidth_hz": [20.0, 20.0]})
    plant = make_plant(config)
    tau = 0.5
    integ = make("position", tau, state=moving)
    log = []
    switch = round(0.1 / DT)  # while the joints still move: the servo lags its setpoint
    for k in range(round(0.6 / DT)):
        s = plant.sample()
        meas = (*s.positions, *s.velocities)
        if k < switch:
            u = (-4.0 * meas[2], -4.0 * meas[3])
        else:
            if k == switch and reinitialise_at_switch:
                integ.reinitialise(*meas)
            u = (-100.0 * (meas[0] - 0.05) - 20.0 * meas[2], -20.0 * meas[3])
        u = tuple(max(-a, min(a, x)) for x, a in zip(u, LIMITS.acceleration, strict=True))
        r_before, w_before = list(integ.position), list(integ.velocity)
        sp = integ.update(*u, DT, meas)
        log.append((r_before, w_before, meas, u, sp.values))
        plant.command(sp.values, k * DT)
        plant.advance_to((k + 1) * DT)
    return log, switch, tau


def test_safe_to_active_is_bumpless_on_position_commands():
    log, switch, tau = _safe_then_active(reinitialise_at_switch=False)
    lam = DT / tau
    amax = LIMITS.acceleration
    for k in range(switch - 5, switch + 5):
        for j in range(2):
            r_prev = log[k - 1][4][j]   # r_k: the setpoint sent at update k − 1
            r_now = log[k][4][j]        # r_{k+1}
            r_old = log[k - 2][4][j]    # r_{k−1}
            second = r_now - 2 * r_prev + r_old
            e_r_now = log[k][0][j] - log[k][2][j]
            e_r_prev = log[k - 1][0][j] - log[k - 1][2][j]
            e_w_prev = log[k - 1][1][j] - log[k - 1][2][2 + j]
            u_now, u_prev = log[k][3][j], log[k - 1][3][j]
            # The identity of the module docstring (no limit active here) ...
            identity = (DT * DT * 0.5 * (u_now + u_prev) - lam * DT * e_w_prev
                        - lam * (e_r_now - e_r_prev))
            assert second == pytest.approx(identity, abs=1e-15)
            # ... and the bound it gives across any switch.
            bound = DT * DT * amax[j] + lam * (DT * abs(e_w_prev) + abs(e_r_now - e_r_prev))
            assert abs(second) <= bound + 1e-15


def test_re_initialising_at_the_switch_would_jump_the_position_setpoint():
    """The mutant the bumpless rule guards against: the servo's tracking error e_r shows up
    as a step of the setpoint, far outside the bound."""
    log, switch, tau = _safe_then_active(reinitialise_at_switch=True)
    k = switch
    j = 0
    second = log[k][4][j] - 2 * log[k - 1][4][j] + log[k - 2][4][j]
    e_r = abs(log[k - 1][4][j] - log[k][2][j])
    assert e_r > 1e-5  # the 20 Hz servo lags its setpoint after the push
    bound = DT * DT * LIMITS.acceleration[j] + DT / tau * (DT * 1.0 + 2 * e_r)
    assert abs(second) > 2 * bound


def test_the_servo_lead_sends_the_servo_inverse_of_the_integrated_setpoint():
    f, zeta = 8.0, 0.6
    w = 2 * math.pi * f
    state = (0.01, -0.02, 0.0, 0.0)  # at rest: the first lead stays inside v_max dt
    u = (1.5, -2.5)
    plain = make("position", state=state)
    lead = SetpointIntegrator("position", LIMITS, math.inf, (f, f), zeta)
    lead.reinitialise(*state)
    vel = SetpointIntegrator("velocity", LIMITS, math.inf, (f, f), zeta)
    vel.reinitialise(*state)
    for _ in range(3):
        sp_plain = plain.update(*u, DT)
        sp_lead = lead.update(*u, DT)
        sp_vel = vel.update(*u, DT)
        for j in range(2):
            # G⁻¹ of w²/(s² + 2ζws + w²) on the integrated trajectory; of w/(s + w) for w.
            r, v = plain.position[j], plain.velocity[j]
            assert sp_lead.values[j] == pytest.approx(r + 2 * zeta / w * v + u[j] / w**2,
                                                      abs=1e-15)
            assert sp_vel.values[j] == pytest.approx(v + u[j] / w, abs=1e-15)
            assert sp_plain.values[j] == r
    assert lead.position == plain.position  # the lead is on the output only


@pytest.mark.parametrize("interface", ["velocity", "position"])
def test_a_setpoint_with_servo_lead_never_leaves_its_limits(interface):
    rng = random.Random(7)
    integ = SetpointIntegrator(interface, LIMITS, 1.0, (0.5, 2.0), 0.7)  # slow: big leads
    integ.reinitialise(0.45, -1.4, 1.9, -3.9)
    previous = list(integ.position if interface == "position" else integ.velocity)
    for _ in range(3000):
        u = [rng.choice(BAD) if rng.random() < 0.3 else rng.uniform(-60, 60) for _ in range(2)]
        dt = rng.choice([DT, DT, 0.0, 0.5, math.nan])
        measured = [rng.uniform(-2, 2) for _ in range(4)]
        sp = integ.update(u[0], u[1], dt, measured)
        for j in range(2):
            value = sp.values[j]
            assert math.isfinite(value)
            vmax = LIMITS.velocity[j]
            if interface == "position":
                low, high = LIMITS.position_range(j)
                assert low <= value <= high
                step_dt = dt if math.isfinite(dt) else 0.0
                assert abs(value - previous[j]) <= vmax * step_dt + 1e-12
            else:
                assert -vmax <= value <= vmax
            previous[j] = value
