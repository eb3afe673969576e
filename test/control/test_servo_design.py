"""The LQ servo designed through the joint servos: the model's A, B, C, D against a finite
difference of the servo plant and the setpoint integrator, entries by hand, the design, and the
run-time law."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.analysis.simulation import simulate_linear
from zmp_balance.config import plant_config
from zmp_balance.control.interfaces import InterfaceLimits, SetpointIntegrator
from zmp_balance.control.model import RobotParameters, nonlinear_zmp
from zmp_balance.control.servo_design import (
    ServoAwareLaw,
    servo_aware_design,
    servo_model,
)
from zmp_balance.errors import ParameterError
from zmp_balance.plants.drives import ServoDrive

ROBOT = RobotParameters()
F_HZ = (8.0, 13.0)
ZETA = 0.7
TAU = 0.8


def _drive(interface: str) -> ServoDrive:
    config = plant_config({"acceleration_limits": [1e6, 1e6], "command_interface": interface,
                           "servo.bandwidth_hz": list(F_HZ), "servo.damping_ratio": ZETA,
                           "servo.interpolation": "hold"})
    return ServoDrive(config, (0.0, 0.0))


def _derivative(interface: str, x: np.ndarray, u: np.ndarray, dt: float
                ) -> tuple[np.ndarray, float]:
    """ẋ_s and p of the real pieces: the plant's servo law, the integrator's update."""
    drive = _drive(interface)
    theta, dtheta = x[0:2], x[2:4]
    if interface == "position":
        r, w = x[4:6], x[6:8]
        setpoint = r
    else:
        r, w = np.zeros(2), x[4:6]
        setpoint = w
    drive.command(list(setpoint), 0.0)
    ddtheta = np.array([drive.acceleration(j, 0.0, theta[j], dtheta[j]) for j in range(2)])
    integ = SetpointIntegrator(interface, InterfaceLimits(position=(-0.5, 0.5, -1.5, 1.5),
                                                          velocity=(1e3, 1e3),
                                                          acceleration=(1e6, 1e6)), TAU)
    integ.reinitialise(*theta, *dtheta)
    integ.position[:] = list(r)
    integ.velocity[:] = list(w)
    integ.update(u[0], u[1], dt, (*theta, *dtheta))
    dr = (np.array(integ.position) - r) / dt
    dw = (np.array(integ.velocity) - w) / dt
    p = nonlinear_zmp(ROBOT, *theta, *dtheta, *ddtheta)
    parts = [dtheta, ddtheta, dr, dw] if interface == "position" else [dtheta, ddtheta, dw]
    return np.concatenate(parts), p


@pytest.mark.parametrize("interface", ["position", "velocity"])
def test_the_model_matches_a_finite_difference_of_the_servo_plant(interface):
    model = servo_model(ROBOT, interface, F_HZ, ZETA, TAU)
    sys = model.system
    n = sys.n_states
    dt = 1e-7  # the integrator's exact step differs from ẋ by dt/2·u: negligible here
    eps = 1e-6
    a_fd = np.zeros((n, n))
    c_fd = np.zeros((1, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        fp, pp = _derivative(interface, e, np.zeros(2), dt)
        fm, pm = _derivative(interface, -e, np.zeros(2), dt)
        a_fd[:, i] = (fp - fm) / (2 * eps)
        c_fd[0, i] = (pp - pm) / (2 * eps)
    b_fd = np.zeros((n, 2))
    d_fd = np.zeros((1, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = eps
        fp, pp = _derivative(interface, np.zeros(n), e, dt)
        fm, pm = _derivative(interface, np.zeros(n), -e, dt)
        b_fd[:, j] = (fp - fm) / (2 * eps)
        d_fd[0, j] = (pp - pm) / (2 * eps)
    scale = np.abs(sys.A).max()
    np.testing.assert_allclose(a_fd, sys.A, atol=1e-6 * scale)
    np.testing.assert_allclose(b_fd, sys.B, atol=1e-6)
    np.testing.assert_allclose(c_fd, sys.C, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(d_fd, sys.D, atol=1e-12)  # the servo removes the feedthrough


def test_position_model_entries_by_hand():
    model = servo_model(ROBOT, "position", 10.0, 0.5, math.inf)
    w = 2 * math.pi * 10.0
    m1, m2, l1, l2, g = 30.0, 40.0, 1.0, 0.5, 9.81
    m = m1 + m2
    c1 = ((m1 + m2) * l1 + m2 * l2) / m
    d1 = -(m1 * l1**2 + m2 * (l1 + l2) ** 2) / (m * g)
    c = model.system.C[0]
    # p = c1 θ1 + d1 θ̈1 + ..., θ̈1 = w² (r1 − θ1) − 2ζ w θ̇1 (ζ = 0.5: −w θ̇1).
    assert c[0] == pytest.approx(c1 - d1 * w * w, rel=1e-12)
    assert c[2] == pytest.approx(-d1 * w, rel=1e-12)
    assert c[4] == pytest.approx(d1 * w * w, rel=1e-12)
    assert c[6] == 0.0
    a = model.system.A
    assert a[4, 6] == 1.0 and a[4, 4] == 0.0  # τ = ∞: ṙ = w, no leak


@pytest.mark.parametrize("interface", ["position", "velocity"])
@pytest.mark.parametrize("f", [2.0, 20.0])
def test_the_servo_aware_design_is_stable_and_tracks_on_its_model(interface, f):
    design, model = servo_aware_design(ROBOT, interface, f, rate_hz=None)
    assert design.is_stable
    assert design.K.shape == (2, model.system.n_states + 2)
    run = simulate_linear(design, duration=12.0, dt=2e-3)
    assert run.p[-1] == pytest.approx(0.1, abs=1e-4)  # integral action: no steady error
    discrete, _ = servo_aware_design(ROBOT, interface, f, rate_hz=500.0)
    assert discrete.is_stable


def test_the_law_is_minus_k_x_and_its_integrators_hold_while_saturated():
    design, model = servo_aware_design(ROBOT, "velocity", 10.0)
    law = ServoAwareLaw(design, model, (10.0, 30.0))
    joints, setpoint = (0.01, -0.02, 0.03, 0.01), (0.02, 0.0)
    u1, u2, saturated = law.step(joints, setpoint, 0.0, 0.1, 0.002)
    x = np.array([*joints, *setpoint, 0.002 * 0.1, 0.002 * -0.02])
    expected = -design.K @ x
    assert not saturated
    assert (u1, u2) == pytest.approx(tuple(expected), rel=1e-12)
    big = (0.4, -1.2, 2.0, 3.0)
    z, v = law.z, law.v
    _, _, saturated = law.step(big, setpoint, -0.04, 0.19, 0.002)
    assert saturated and (law.z, law.v) == (z, v)
    with pytest.raises(ValueError):
        law.step((math.nan, 0.0, 0.0, 0.0), setpoint, 0.0, 0.1, 0.002)


def test_bad_model_parameters_are_one_parameter_error():
    with pytest.raises(ParameterError, match=r"servo\.bandwidth_hz"):
        servo_model(ROBOT, "position", -1.0)
    with pytest.raises(ParameterError, match="command_interface"):
        servo_model(ROBOT, "acceleration", 10.0)
    with pytest.raises(ParameterError, match="setpoint_leak_time_constant"):
        servo_model(ROBOT, "position", 10.0, 0.7, 0.0)
