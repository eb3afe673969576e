"""Zero analysis: numeric transmission zeros and the Smith–McMillan form of eq. (8)-(9)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import sympy as sp

from zmp_balance.analysis.zeros import (
    common_root_condition,
    invariant_zeros,
    smith_mcmillan_one_mass,
    smith_mcmillan_two_mass,
    symbolic_two_mass_coefficients,
    transmission_zeros,
    zero_case_table,
)
from zmp_balance.control.model import LinearSystem, RobotParameters, one_mass_model, two_mass_model
from zmp_balance.control.model import two_mass_output_matrices as output_matrices


def _random_robots(count: int, seed: int, l2_zero: bool = False) -> list[RobotParameters]:
    rng = np.random.default_rng(seed)
    return [RobotParameters(m1=float(rng.uniform(1, 80)), m2=float(rng.uniform(1, 80)),
                            l1=float(rng.uniform(0.2, 1.5)),
                            l2=0.0 if l2_zero else float(rng.uniform(0.05, 1.0)),
                            g=float(rng.uniform(1.0, 25.0))) for _ in range(count)]


def _squared_down_zeros(system: LinearSystem, seed: int) -> list[np.ndarray]:
    """Zeros of G(s) v for random v: each contains the transmission zeros of the fat G."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        v = rng.normal(size=(system.n_inputs, 1))
        square = LinearSystem(A=system.A, B=system.B @ v, C=system.C, D=system.D @ v)
        out.append(transmission_zeros(square))  # square path: scipy.linalg.eig on the pencil
    return out


@pytest.mark.parametrize(("length", "g"), [(1.0, 9.81), (0.5, 9.81), (0.9, 1.62), (2.0, 24.8)])
def test_one_mass_zeros_are_plus_minus_sqrt_g_over_l(length, g):
    zeros = transmission_zeros(one_mass_model(length, g))
    assert zeros == pytest.approx([-math.sqrt(g / length), math.sqrt(g / length)], rel=1e-10)
    form = smith_mcmillan_one_mass(length, g)
    assert form.numeric_zeros() == pytest.approx(zeros, rel=1e-12)


def test_one_mass_symbolic_form():
    form = smith_mcmillan_one_mass()
    l, g, s = sp.Symbol("l", positive=True), sp.Symbol("g", positive=True), sp.Symbol("s")
    assert sp.simplify(form.epsilon - (s**2 - g / l)) == 0
    assert sp.simplify(form.psi - s**2) == 0
    assert set(form.zeros) == {sp.sqrt(g / l), -sp.sqrt(g / l)}


def test_symbolic_linearisation_matches_the_numeric_model():
    for robot in _random_robots(5, seed=1):
        co = symbolic_two_mass_coefficients(robot.m1, robot.m2, robot.l1, robot.l2, robot.g)
        c1, d = output_matrices(robot)
        assert [float(co["c1"]), float(co["c2"])] == pytest.approx(c1[0].tolist(), rel=1e-12)
        assert [float(co["d1"]), float(co["d2"])] == pytest.approx(d[0].tolist(), rel=1e-12)
        assert co["velocity_terms"] == [0, 0]


def test_two_mass_has_no_finite_zeros_for_l2_nonzero_numerically():
    for seed, robot in enumerate([RobotParameters(), *_random_robots(25, seed=2)]):
        system = two_mass_model(robot)
        assert transmission_zeros(system).size == 0
        assert invariant_zeros(system).size == 0
        # Independent: squaring down by two random input directions gives zero sets whose
        # intersection holds every transmission zero; here they share none.
        first, second = _squared_down_zeros(system, seed)
        shared = [z for z in first if np.min(np.abs(second - z), initial=np.inf) < 1e-6]
        assert shared == []


def test_two_mass_has_no_finite_zeros_for_l2_nonzero_symbolically():
    rng = np.random.default_rng(3)
    for _ in range(8):
        args = [sp.Rational(int(rng.integers(1, 90)), int(rng.integers(1, 9))) for _ in range(5)]
        form = smith_mcmillan_two_mass(*args)
        s = sp.Symbol("s")
        assert form.epsilon == 1 and sp.simplify(form.psi - s**2) == 0 and form.zeros == ()
    general = smith_mcmillan_two_mass()  # all symbols
    assert general.epsilon == 1 and general.zeros == ()
    assert general.text.startswith("[1/s^2, 0]")


def test_common_root_only_when_l2_is_zero():
    m1, m2, l1, l2, g = (sp.Symbol(k, positive=True) for k in ("m1", "m2", "l1", "l2", "g"))
    resultant = common_root_condition()
    # The resultant vanishes iff n1, n2 share a root; it is a monomial in l2 (and positive).
    assert resultant.subs(l2, 0) == 0
    assert sp.Poly(resultant, l2).monoms() == [(4,)]
    value = resultant.subs({m1: 30, m2: 40, l1: 1, l2: sp.Rational(1, 2), g: sp.Rational(981, 100)})
    assert value > 0
    # The lead's derivation: c1/d1 = c2/d2 reduces to m1 l1 l2 = 0.
    co = symbolic_two_mass_coefficients()
    difference = sp.factor(sp.together(co["c1"] / co["d1"] - co["c2"] / co["d2"]))
    numerator = sp.fraction(difference)[0]
    assert sp.simplify(numerator / (m1 * l1 * l2)).free_symbols <= {g}


@pytest.mark.parametrize(("m1", "m2"), [(30.0, 40.0), (5.0, 70.0), (60.0, 2.0), (35.0, 35.0)])
def test_l2_zero_gives_plus_minus_sqrt_g_over_l1_for_any_masses(m1, m2):
    robot = RobotParameters(m1=m1, m2=m2, l1=0.8, l2=0.0)
    q = math.sqrt(robot.g / robot.l1)
    assert transmission_zeros(two_mass_model(robot)) == pytest.approx([-q, q], rel=1e-9)
    form = smith_mcmillan_two_mass(m1, m2, 0.8, 0.0, robot.g)
    assert form.numeric_zeros() == pytest.approx([-q, q], rel=1e-12)
    # P(q) = 0 at the zero; the paper's row 2 numerator, (m1+m2) g l1 − m1 l1² s², is
    # m2 g l1 there, not 0: it would put the zeros at ±√((m1+m2) g / (m1 l1)) instead.
    assert np.abs(two_mass_model(robot).frequency_response(q)).max() < 1e-12
    paper_row_2 = (m1 + m2) * robot.g * robot.l1 - m1 * robot.l1**2 * q**2
    assert paper_row_2 == pytest.approx(m2 * robot.g * robot.l1)
    assert abs(paper_row_2) > 1.0


def test_l2_zero_symbolic_form_is_mass_independent():
    form = smith_mcmillan_two_mass(l2=0)
    l1, g, s = sp.Symbol("l1", positive=True), sp.Symbol("g", positive=True), sp.Symbol("s")
    assert sp.simplify(form.epsilon - (s**2 - g / l1)) == 0
    assert not ({sp.Symbol("m1", positive=True), sp.Symbol("m2", positive=True)}
                & form.epsilon.free_symbols)


def test_zero_case_table_against_the_paper():
    rows = zero_case_table()
    assert [r.case for r in rows] == ["m1 != m2, l2 != 0", "m1 != m2, l2 = 0",
                                      "m1 = m2, l2 != 0", "m1 = m2, l2 = 0"]
    assert [r.paper_correct for r in rows] == [True, False, True, True]
    q = math.sqrt(9.81 / 1.0)
    for r in rows:
        if r.example["l2"] == 0.0:
            assert np.real(r.numeric_zeros) == pytest.approx([-q, q])
        else:
            assert r.numeric_zeros == ()


def test_general_square_system_against_python_control():
    rng = np.random.default_rng(9)
    for _ in range(10):
        n, m = 4, 2
        a, b = rng.normal(size=(n, n)), rng.normal(size=(n, m))
        c, d = rng.normal(size=(m, n)), rng.normal(size=(m, m))
        ours = invariant_zeros(LinearSystem(a, b, c, d)).astype(complex)
        ref = np.asarray(control.ss(a, b, c, d).zeros(), dtype=complex)
        assert ours.size == ref.size
        assert max(np.min(np.abs(ours - z)) for z in ref) < 1e-7 * max(1.0, np.abs(ref).max())


def test_known_diagonal_system_and_a_cancelled_zero():
    # G = diag((s − 1)/(s + 2), (s + 3)/(s + 4)): zeros {1, −3}.
    sys = LinearSystem(A=np.diag([-2.0, -4.0]), B=np.eye(2), C=np.diag([-3.0, -1.0]),
                       D=np.eye(2))
    assert transmission_zeros(sys) == pytest.approx([-3.0, 1.0])
    # (s − 1)/((s − 1)(s + 2)) realised with the unobservable mode at 1: the invariant zeros of
    # this realisation include 1; the transfer function 1/(s + 2) has no zeros.
    non_minimal = LinearSystem(A=np.array([[1.0, 0.0], [0.0, -2.0]]), B=[[1.0], [1.0]],
                               C=[[0.0, 1.0]], D=[[0.0]])
    assert invariant_zeros(non_minimal) == pytest.approx([1.0])
    assert transmission_zeros(non_minimal).size == 0
