"""Models of eq. (4)-(8): checked against finite differences and the ZMP moment balance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.control.model import (
    LinearSystem,
    RobotParameters,
    linear_zmp,
    nonlinear_zmp,
    one_mass_model,
    one_mass_transfer_function,
    two_mass_model,
    two_mass_output_matrices,
    two_mass_transfer_function,
)
from zmp_balance.errors import ParameterError

ROBOTS = [
    RobotParameters(),
    RobotParameters(m1=12.0, m2=3.0, l1=0.6, l2=0.9, g=9.81),
    RobotParameters(m1=50.0, m2=50.0, l1=0.8, l2=0.2, g=1.62),
]


def _tips(robot: RobotParameters, th1: float, th2: float) -> np.ndarray:
    """[x1, z1, x2, z2] of the point masses, straight from the geometry of Fig. 6."""
    x1, z1 = robot.l1 * math.sin(th1), robot.l1 * math.cos(th1)
    return np.array([x1, z1, x1 + robot.l2 * math.sin(th1 + th2),
                     z1 + robot.l2 * math.cos(th1 + th2)])


def _zmp_from_moment_balance(robot, th, dth, ddth, h=1e-4) -> float:
    """Solve Σ m_i [(x_i − p)(z̈_i + g) − z_i ẍ_i] = 0 for p, with the accelerations of the
    tips from a central difference in time of the kinematics along θ(t) = θ + θ̇ t + θ̈ t²/2."""
    def at(t):
        angles = th + dth * t + 0.5 * ddth * t * t
        return _tips(robot, *angles)

    pos = at(0.0)
    acc = (at(h) - 2.0 * pos + at(-h)) / (h * h)
    masses = (robot.m1, robot.m2)
    num = sum(m * (pos[2 * i] * (acc[2 * i + 1] + robot.g) - pos[2 * i + 1] * acc[2 * i])
              for i, m in enumerate(masses))
    den = sum(m * (acc[2 * i + 1] + robot.g) for i, m in enumerate(masses))
    return num / den


@pytest.mark.parametrize("robot", ROBOTS)
def test_nonlinear_zmp_satisfies_the_moment_balance(robot):
    rng = np.random.default_rng(7)
    for _ in range(20):
        th = rng.uniform(-0.6, 0.6, 2)
        dth = rng.uniform(-1.5, 1.5, 2)
        ddth = rng.uniform(-3.0, 3.0, 2)
        expected = _zmp_from_moment_balance(robot, th, dth, ddth)
        got = nonlinear_zmp(robot, *th, *dth, *ddth)
        assert got == pytest.approx(expected, abs=1e-6)


def test_nonlinear_zmp_at_rest_is_the_centre_of_mass_projection():
    robot = RobotParameters()
    th1, th2 = 0.1, -0.3
    x = _tips(robot, th1, th2)
    com_x = (robot.m1 * x[0] + robot.m2 * x[2]) / (robot.m1 + robot.m2)
    assert nonlinear_zmp(robot, th1, th2, 0.0, 0.0, 0.0, 0.0) == pytest.approx(com_x, abs=1e-14)


@pytest.mark.parametrize("robot", ROBOTS)
def test_c1_and_d_match_a_central_difference_of_the_nonlinear_zmp(robot):
    c1, d = two_mass_output_matrices(robot)
    h = 1e-6

    def p(*args):
        return nonlinear_zmp(robot, *args)

    zero = [0.0] * 6
    numeric = []
    for k in range(6):
        plus, minus = list(zero), list(zero)
        plus[k], minus[k] = h, -h
        numeric.append((p(*plus) - p(*minus)) / (2 * h))
    assert numeric[0:2] == pytest.approx(c1[0].tolist(), rel=1e-7)
    assert numeric[2:4] == pytest.approx([0.0, 0.0], abs=1e-9)  # velocities enter squared
    assert numeric[4:6] == pytest.approx(d[0].tolist(), rel=1e-7)


def test_paper_formulas_for_c1_and_d_at_the_paper_parameters():
    # Sec. 4 printed values with m1 = 30, m2 = 40, l1 = 1, l2 = 0.5, g = 9.81.
    c1, d = two_mass_output_matrices(RobotParameters())
    assert c1[0] == pytest.approx([(70 * 1 + 40 * 0.5) / 70, 40 * 0.5 / 70])
    assert d[0] == pytest.approx([-(30 + 40 * 1.5**2) / (70 * 9.81), -40 * 1.5 * 0.5 / (70 * 9.81)])


def test_linear_zmp_is_the_first_order_part_of_the_nonlinear_one():
    robot = RobotParameters()
    for scale in (1e-2, 1e-3):
        args = np.array([0.3, -0.5, 0.4, 0.2, 1.0, -2.0]) * scale
        nl = nonlinear_zmp(robot, *args)
        lin = linear_zmp(robot, args[0], args[1], args[4], args[5])
        assert abs(nl - lin) < 5.0 * scale**2  # the remainder is second order


def test_one_mass_model_matches_the_finite_difference_of_its_own_zmp():
    length, g = 0.8, 9.81

    def p(th, ddth):
        # A single point mass at the tip: p = x − z ẍ / (z̈ + g).
        x, z = length * math.sin(th), length * math.cos(th)
        ddx, ddz = length * math.cos(th) * ddth, -length * math.sin(th) * ddth
        return x - z * ddx / (ddz + g)

    h = 1e-6
    sys = one_mass_model(length, g)
    assert sys.C[0, 0] == pytest.approx((p(h, 0) - p(-h, 0)) / (2 * h), rel=1e-8)
    assert sys.D[0, 0] == pytest.approx((p(0, h) - p(0, -h)) / (2 * h), rel=1e-8)


@pytest.mark.parametrize("s", [0.7 + 0.2j, 2.0, 5j, -1.3 + 4j])
def test_transfer_functions_agree_with_the_state_space_models(s):
    num, den = one_mass_transfer_function(0.9, 9.81)
    sys = one_mass_model(0.9, 9.81)
    assert sys.frequency_response(s)[0, 0, 0] == pytest.approx(np.polyval(num, s)
                                                               / np.polyval(den, s))
    robot = RobotParameters(m1=20.0, m2=35.0, l1=0.9, l2=0.4)
    (c1, c2), (d1, d2) = two_mass_transfer_function(robot)
    g = two_mass_model(robot).frequency_response(s)[0, 0]
    assert g == pytest.approx([(d1 * s**2 + c1) / s**2, (d2 * s**2 + c2) / s**2])


def test_l2_zero_collapses_to_the_one_mass_model_for_any_masses():
    for m1, m2 in ((30.0, 40.0), (5.0, 70.0), (30.0, 30.0)):
        c1, d = two_mass_output_matrices(RobotParameters(m1=m1, m2=m2, l1=1.2, l2=0.0))
        one = one_mass_model(1.2, 9.81)
        assert c1[0] == pytest.approx([one.C[0, 0], 0.0])
        assert d[0] == pytest.approx([one.D[0, 0], 0.0])


def test_linear_system_checks_shapes_and_values():
    with pytest.raises(ValueError, match="B has shape"):
        LinearSystem(A=np.eye(2), B=np.ones((3, 1)), C=np.ones((1, 2)), D=[[0.0]])
    with pytest.raises(ValueError, match="non-finite"):
        LinearSystem(A=[[math.nan]], B=[[1.0]], C=[[1.0]], D=[[0.0]])
    with pytest.raises(ParameterError, match="length"):
        one_mass_model(0.0)
    with pytest.raises(ParameterError, match="g"):
        one_mass_model(1.0, g=-9.81)
