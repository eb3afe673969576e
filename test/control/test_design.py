"""LQ servo design (eq. 10-12): cost assembly, Riccati solution, discrete design, Van Loan."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg

from zmp_balance.control.design import (
    LqDesignError,
    LqWeights,
    augment_servo,
    one_mass_servo_design,
    output_weighted_cost,
    riccati_residual,
    two_mass_servo_design,
)
from zmp_balance.control.model import RobotParameters, two_mass_model, two_mass_output_matrices

ROBOT = RobotParameters()
WEIGHT_SETS = [
    LqWeights(),
    LqWeights(W=10.0, Q_tilde=[5, 1, 0.1, 0.1, 500, 10], R_tilde=[0.5, 0.05]),
    LqWeights(W=1e4, Q_tilde=[1, 100, 0.01, 1, 5e4, 1], R_tilde=[2.0, 0.1]),
]


@pytest.fixture(scope="module")
def paper_design():
    return two_mass_servo_design()


def test_augmented_plant_is_eq_10():
    servo = augment_servo(two_mass_model(ROBOT))
    a, b = servo.system.A, servo.system.B
    c1, d = two_mass_output_matrices(ROBOT)
    # ż = p_ref − p = −C1 θ − D u; v̇ = θ2.
    assert a[4, :2] == pytest.approx(-c1[0])
    assert np.all(a[4, 2:] == 0.0)
    assert b[4] == pytest.approx(-d[0])
    assert a[5].tolist() == [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
    assert np.all(b[5] == 0.0)
    assert (servo.z_index, servo.v_index) == (4, 5)


@pytest.mark.parametrize("weights", WEIGHT_SETS)
def test_cost_matrices_expand_eq_11(weights):
    servo = augment_servo(two_mass_model(ROBOT))
    q, r, s = output_weighted_cost(servo, weights)
    c, d = servo.system.C, servo.system.D
    rng = np.random.default_rng(3)
    for _ in range(10):
        x, u = rng.normal(size=6), rng.normal(size=2)
        p = float((c @ x + d @ u)[0])
        direct = weights.W * p * p + x @ weights.Q_tilde @ x + u @ weights.R_tilde @ u
        assert x @ q @ x + 2 * x @ s @ u + u @ r @ u == pytest.approx(direct, rel=1e-12)


@pytest.mark.parametrize("weights", WEIGHT_SETS)
def test_existence_margin_matches_the_matrix_inversion_lemma(weights):
    # Q − S R⁻¹ Sᵀ = Q̃ + Cᵀ (1/W + D R̃⁻¹ Dᵀ)⁻¹ C: PSD whenever Q̃ is.
    design = two_mass_servo_design(ROBOT, weights)
    c, d = design.servo.system.C, design.servo.system.D
    inner = 1.0 / weights.W + float((d @ np.linalg.solve(weights.R_tilde, d.T))[0, 0])
    schur = weights.Q_tilde + c.T @ c / inner
    assert design.existence_min_eig == pytest.approx(np.linalg.eigvalsh(schur).min(), rel=1e-9)
    assert design.existence_min_eig >= 0.0


@pytest.mark.parametrize("weights", WEIGHT_SETS)
def test_gain_solves_the_riccati_equation_and_matches_python_control(weights):
    design = two_mass_servo_design(ROBOT, weights)
    assert riccati_residual(design) < 1e-9
    a, b = design.servo.system.A, design.servo.system.B
    k_ref, p_ref, poles_ref = control.lqr(a, b, design.Q, design.R, design.S)
    assert design.K == pytest.approx(np.asarray(k_ref), rel=1e-7, abs=1e-9)
    assert design.P == pytest.approx(np.asarray(p_ref), rel=1e-7, abs=1e-9)
    assert np.sort_complex(design.closed_loop_poles) == pytest.approx(
        np.sort_complex(np.asarray(poles_ref)), rel=1e-7)
    assert np.all(np.linalg.eigvals(a - b @ design.K).real < 0.0)
    assert design.is_stable


def test_paper_design_shape_and_stability(paper_design):
    assert paper_design.K.shape == (2, 6)
    assert np.all(paper_design.closed_loop_poles.real < 0.0)
    # P is the optimal cost-to-go: symmetric and positive definite.
    assert paper_design.P == pytest.approx(paper_design.P.T)
    assert np.linalg.eigvalsh(paper_design.P).min() > 0.0


def _hand_built_one_mass_gain(length, g, w, q_tilde, r_tilde):
    """K of the one-mass servo built by hand: eq. (4) p = l θ − (l²/g) θ̈ on x = [θ, θ̇, z],
    ż = p_ref − p, the output-weighted cost of eq. (11) expanded by hand, the Riccati equation
    with the cross weight N solved by scipy, K = R⁻¹ (Bᵀ P + Nᵀ) (nothing from zmp_balance).
    python-control's lqr gives the same K to ~5e-8 only: its solution leaves a relative Riccati
    residual of 1e-7 at the stiffest case below, scipy's 2e-14."""
    c = np.array([[length, 0.0, 0.0]])
    d = np.array([[-length * length / g]])
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [-length, 0.0, 0.0]])
    b = np.array([[0.0], [1.0], [length * length / g]])  # ż = −l θ + (l²/g) θ̈
    q = w * (c.T @ c) + np.diag(q_tilde)
    r = w * (d.T @ d) + np.array([[r_tilde]])
    n = w * (c.T @ d)
    p = scipy.linalg.solve_continuous_are(a, b, q, r, s=n)
    k = np.linalg.solve(r, b.T @ p + n.T)
    return k, np.linalg.eigvals(a - b @ k)


@pytest.mark.parametrize(("length", "g", "w", "q_tilde", "r_tilde"), [
    (1.0, 9.81, 1000.0, (1.0, 0.01, 5000.0), 1.0),  # the defaults
    (0.8, 9.81, 100.0, (2.0, 0.1, 500.0), 0.5),
    (1.3, 3.71, 1e4, (1.0, 0.01, 5e4), 2.0),  # on Mars, a longer pendulum
])
def test_one_mass_servo_design_matches_a_hand_built_lqr(length, g, w, q_tilde, r_tilde):
    design = one_mass_servo_design(length=length, g=g, W=w, q_tilde=q_tilde, r_tilde=r_tilde)
    assert design.K.shape == (1, 3)
    assert design.servo.v_index is None
    k_ref, poles_ref = _hand_built_one_mass_gain(length, g, w, q_tilde, r_tilde)
    assert design.K == pytest.approx(k_ref, rel=1e-10, abs=1e-12)
    assert np.sort_complex(design.closed_loop_poles) == pytest.approx(
        np.sort_complex(poles_ref), rel=1e-9)
    assert np.all(design.closed_loop_poles.real < 0.0)
    assert riccati_residual(design) < 1e-9


def test_errors_name_the_violated_condition():
    with pytest.raises(LqDesignError, match="R = D\\^T W D \\+ R_tilde must be positive definite"):
        two_mass_servo_design(ROBOT, LqWeights(W=0.0, R_tilde=[0.0, 0.0]))
    with pytest.raises(LqDesignError, match="Q_tilde must be 6x6"):
        two_mass_servo_design(ROBOT, LqWeights(Q_tilde=[1.0, 1.0, 1.0]))
    with pytest.raises(LqDesignError, match="R_tilde must be 2x2"):
        two_mass_servo_design(ROBOT, LqWeights(R_tilde=[1.0, 1.0, 1.0]))
    # Nothing weights z, v or the output: the integrators are undetectable at s = 0.
    with pytest.raises(LqDesignError, match=r"Riccati|stable"):
        two_mass_servo_design(ROBOT, LqWeights(W=0.0, Q_tilde=[1, 1, 1, 1, 0, 0]))
    with pytest.raises(ValueError, match="rate_hz"):
        two_mass_servo_design(ROBOT, rate_hz=0.0)


RATES = (100.0, 200.0, 500.0, 1000.0, 2000.0)


def test_discrete_design_converges_to_the_continuous_one_linearly_in_the_period(paper_design):
    k_c = paper_design.K
    changes = []
    for rate in RATES:
        design = two_mass_servo_design(ROBOT, rate_hz=rate)
        assert design.is_stable and np.all(np.abs(design.closed_loop_poles) < 1.0)
        assert riccati_residual(design) < 1e-9
        changes.append(np.linalg.norm(design.K - k_c) / np.linalg.norm(k_c))
    changes = np.array(changes)
    assert np.all(np.diff(changes) < 0.0)
    # First order in the period h = 1/rate: change × rate is about constant.
    scaled = changes * np.array(RATES)
    assert scaled.max() / scaled.min() < 1.05
    assert changes[-1] < 2e-3


def test_discrete_poles_map_to_the_continuous_ones(paper_design):
    design = two_mass_servo_design(ROBOT, rate_hz=1000.0)
    got = np.sort_complex(design.poles_s)
    want = np.sort_complex(paper_design.closed_loop_poles)
    assert np.max(np.abs(got - want)) < 0.02


def test_van_loan_cost_matches_a_fine_quadrature():
    rate = 50.0
    h = 1.0 / rate
    design = two_mass_servo_design(ROBOT, rate_hz=rate)
    a, b = design.servo.system.A, design.servo.system.B
    n, m = b.shape
    f = np.zeros((n + m, n + m))
    f[:n, :n], f[:n, n:] = a, b
    z = np.block([[design.Q, design.S], [design.S.T, design.R]])
    # ∫₀^h Φ(t)ᵀ Z Φ(t) dt, Φ(t) = e^{F t}: [x(t); u] from [x_k; u_k] under a held input.
    nodes, weights = np.polynomial.legendre.leggauss(40)
    t = 0.5 * h * (nodes + 1.0)
    integral = sum(0.5 * h * w * scipy.linalg.expm(f * ti).T @ z @ scipy.linalg.expm(f * ti)
                   for ti, w in zip(t, weights, strict=True))
    scale = np.max(np.abs(integral))
    assert np.max(np.abs(design.Qd - integral[:n, :n])) < 1e-10 * scale
    assert np.max(np.abs(design.Sd - integral[:n, n:])) < 1e-10 * scale
    assert np.max(np.abs(design.Rd - integral[n:, n:])) < 1e-10 * scale
    phi = scipy.linalg.expm(f * h)
    assert design.Ad == pytest.approx(phi[:n, :n], abs=1e-12)
    assert design.Bd == pytest.approx(phi[:n, n:], abs=1e-12)


def test_discrete_gain_is_the_one_step_optimum_of_its_own_cost():
    # K_d minimises x'Qd x + 2x'Sd u + u'Rd u + (Ad x + Bd u)' P (Ad x + Bd u) over u.
    design = two_mass_servo_design(ROBOT, rate_hz=200.0)
    ad, bd, p = design.Ad, design.Bd, design.P
    hessian = design.Rd + bd.T @ p @ bd
    rng = np.random.default_rng(5)
    x = rng.normal(size=6)
    u_star = -design.K @ x
    gradient = 2.0 * (design.Sd.T @ x + hessian @ u_star + bd.T @ p @ ad @ x)
    assert np.max(np.abs(gradient)) < 1e-8 * max(1.0, np.max(np.abs(hessian)))
    assert math.isfinite(float(x @ p @ x)) and float(x @ p @ x) > 0.0
