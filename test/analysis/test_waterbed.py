"""Waterbed bound (Theorem 1, eq. 6) and the sensitivity of designed loops."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate

from zmp_balance.analysis.waterbed import (
    band_below_one,
    band_edge,
    loop_transfer_system,
    poisson_integral,
    reference_to_zmp,
    sensitivity,
    sensitivity_peak,
    waterbed_exponent,
    waterbed_lower_bound_db,
)
from zmp_balance.control.design import one_mass_servo_design, two_mass_servo_design

G = 9.81
ONE_MASS_DESIGNS = [
    dict(W=1000.0, q_tilde=(1.0, 0.01, 5000.0)),
    dict(W=10.0, q_tilde=(1.0, 0.01, 500.0)),
    dict(W=100.0, q_tilde=(1.0, 0.01, 50000.0)),
    dict(W=1e4, q_tilde=(10.0, 1.0, 5e4), r_tilde=0.1),
    dict(W=0.0, q_tilde=(1.0, 0.1, 100.0), r_tilde=0.01),
]


def test_paper_check_more_than_4_db():
    bound = waterbed_lower_bound_db(10.0, -1.0, 1.0)
    assert bound > 4.0
    # θ = 2 arctan(ω_max/q), bound = θ/(π − θ) × 1 dB, q = √(g/l).
    theta = 2.0 * math.atan(10.0 / math.sqrt(G))
    assert bound == pytest.approx(theta / (math.pi - theta), rel=1e-12)
    assert bound == pytest.approx(4.175, abs=1e-3)


@pytest.mark.parametrize(("omega_max", "band_db", "length"),
                         [(10.0, -1.0, 1.0), (2.0, -6.0, 0.7), (0.5, -0.5, 1.3)])
def test_bound_is_where_the_weighted_log_integral_balances(omega_max, band_db, length):
    # An |S| equal to the band level on [0, ω_max] and to the bound above makes the Poisson
    # integral ∫ log|S| 2q/(q² + ω²) dω exactly zero: the bound is tight for that profile.
    q = math.sqrt(G / length)
    bound_db = waterbed_lower_bound_db(omega_max, band_db, length)

    def weighted(lo, hi, level_db):
        value, _ = scipy.integrate.quad(lambda w: 2 * q / (q * q + w * w), lo, hi)
        return value * level_db

    total = weighted(0.0, omega_max, band_db) + weighted(omega_max, np.inf, bound_db)
    assert total == pytest.approx(0.0, abs=1e-9)


def test_bound_grows_with_the_band_and_its_depth():
    omegas = np.geomspace(0.1, 100.0, 30)
    bounds = [waterbed_lower_bound_db(w, -1.0, 1.0) for w in omegas]
    assert np.all(np.diff(bounds) > 0.0)
    deeper = [waterbed_lower_bound_db(10.0, level, 1.0) for level in (-0.5, -1.0, -3.0, -6.0)]
    assert np.all(np.diff(deeper) > 0.0)
    # A longer pendulum has a slower zero: the same band costs more.
    assert waterbed_lower_bound_db(5.0, -1.0, 2.0) > waterbed_lower_bound_db(5.0, -1.0, 0.5)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_argument_checks(bad):
    with pytest.raises(ValueError, match="omega_max"):
        waterbed_lower_bound_db(bad, -1.0, 1.0)
    with pytest.raises(ValueError, match="length"):
        waterbed_lower_bound_db(10.0, -1.0, bad)
    with pytest.raises(ValueError, match="zero"):
        waterbed_exponent(1.0, bad)


@pytest.mark.parametrize("level", [0.0, 0.5, math.nan])
def test_band_level_must_be_below_0_db(level):
    with pytest.raises(ValueError, match="s_band_db"):
        waterbed_lower_bound_db(10.0, level, 1.0)


@pytest.mark.parametrize("kwargs", ONE_MASS_DESIGNS)
def test_designed_one_mass_loops_obey_the_bound(kwargs):
    design = one_mass_servo_design(1.0, G, **kwargs)
    q = math.sqrt(G)
    # The plant's zero is a zero of T, so S(q) = 1 whatever the controller.
    assert abs(reference_to_zmp(design).frequency_response(q)[0, 0, 0]) < 1e-9
    edge = band_edge(design)
    assert 0.0 < edge < math.inf
    peak = sensitivity_peak(design)
    dense = np.abs(sensitivity(design, np.geomspace(1e-3, 1e3, 20000))).max()
    assert peak.peak >= dense * (1 - 1e-9)
    for fraction in (0.3, 0.6, 0.9):
        omega_max = fraction * edge
        band = np.abs(sensitivity(design, np.linspace(0.0, omega_max, 4001))).max()
        bound_db = waterbed_lower_bound_db(omega_max, 20 * math.log10(band), 1.0, G)
        assert peak.peak_db >= bound_db


@pytest.mark.parametrize("kwargs", ONE_MASS_DESIGNS[:3])
def test_poisson_integral_identity_holds_for_one_mass_loops(kwargs):
    design = one_mass_servo_design(1.0, G, **kwargs)
    integral, rhs = poisson_integral(design, math.sqrt(G))
    assert rhs >= 0.0
    assert integral == pytest.approx(rhs, abs=1e-6)


def test_the_two_mass_loop_escapes_the_one_mass_identity():
    # T(√(g/l1)) ≠ 0 for the two-mass loop, so the identity need not hold there (and does not).
    design = two_mass_servo_design()
    integral, rhs = poisson_integral(design, math.sqrt(G))
    assert abs(integral - rhs) > 1e-3


@pytest.mark.parametrize("design", [one_mass_servo_design(), two_mass_servo_design()],
                         ids=["one-mass", "two-mass"])
def test_sensitivity_is_one_over_one_plus_the_loop_broken_at_the_error(design):
    omegas = np.geomspace(1e-2, 1e2, 50)
    loop = loop_transfer_system(design).frequency_response(1j * omegas)[:, 0, 0]
    s = sensitivity(design, omegas)
    assert s == pytest.approx(1.0 / (1.0 + loop), rel=1e-9)
    # Integral action: S → 0 at low frequency; S → 1 at high frequency.
    assert abs(sensitivity(design, 1e-4)[0]) < 1e-3
    assert abs(sensitivity(design, 1e5)[0] - 1.0) < 1e-3
    below = band_below_one(design)
    assert below.size and np.all(np.abs(sensitivity(design, below)) < 1.0)
    assert below.max() < sensitivity_peak(design).omega


def test_discrete_design_is_rejected():
    with pytest.raises(ValueError, match="continuous"):
        sensitivity(two_mass_servo_design(rate_hz=200.0), [1.0])


@pytest.mark.parametrize("ratio", [1e-6, 0.1, 1.0, 3.19, 1e3, 1e6])
def test_exponent_is_theta_over_pi_minus_theta(ratio):
    theta = 2.0 * math.atan(ratio)  # where π − θ is not yet lost to rounding
    assert waterbed_exponent(ratio * 3.0, 3.0) == pytest.approx(theta / (math.pi - theta),
                                                                rel=1e-9)


def test_exponent_of_a_far_band_is_finite_or_a_one_line_error():
    # π − θ = 2 arctan(q/ω) → 2q/ω: the exponent tends to πω/(2q); π/2 − arctan(ω/q) is 0 in
    # double precision from ω/q ≈ 1e16 on (it was a ZeroDivisionError).
    assert waterbed_exponent(1e20, 1.0) == pytest.approx(math.pi / 2 * 1e20, rel=1e-12)
    assert waterbed_lower_bound_db(10.0, -1.0, 1e300) > 1e150  # a 1e300 m pendulum
    with pytest.raises(ValueError, match="omega_max / zero"):
        waterbed_exponent(1e300, 1e-10)
