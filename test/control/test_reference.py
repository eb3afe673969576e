"""ZMP reference profiles of the setpoint node (ROS-free)."""

from __future__ import annotations

import math

import pytest

from zmp_balance.config import setpoint_config
from zmp_balance.control.reference import ReferenceProfile
from zmp_balance.errors import ParameterError


def test_constant_and_step():
    assert ReferenceProfile("constant", value=0.07)(123.0) == 0.07
    step = ReferenceProfile("step", amplitude=0.1, offset=0.02, step_time=1.5)
    assert [step(t) for t in (0.0, 1.49, 1.5, 9.0)] == pytest.approx([0.02, 0.02, 0.12, 0.12])


def test_square_alternates_around_the_offset_each_half_period():
    square = ReferenceProfile("square", amplitude=0.05, offset=0.05, period=2.0)
    assert [square(t) for t in (0.0, 0.99, 1.0, 1.99, 2.0, 3.5)] == pytest.approx(
        [0.1, 0.1, 0.0, 0.0, 0.1, 0.0])


def test_sine_has_the_period_amplitude_and_offset():
    sine = ReferenceProfile("sine", amplitude=0.04, offset=0.01, period=4.0)
    assert sine(0.0) == pytest.approx(0.01)
    assert sine(1.0) == pytest.approx(0.05)
    assert sine(3.0) == pytest.approx(-0.03)
    assert sine(5.0) == pytest.approx(sine(1.0))
    samples = [sine(k * 0.001) for k in range(4000)]
    assert max(samples) == pytest.approx(0.05, abs=1e-9)
    assert sum(samples) / len(samples) == pytest.approx(0.01, abs=1e-9)


@pytest.mark.parametrize(("kind", "bounds", "outside"), [
    ("constant", (0.3, 0.3), True), ("step", (0.0, 0.1), False), ("square", (-0.1, 0.1), True),
    ("sine", (-0.1, 0.1), True)])
def test_bounds_and_outside(kind, bounds, outside):
    profile = ReferenceProfile(kind, value=0.3, amplitude=0.1, offset=0.0)
    assert profile.bounds() == pytest.approx(bounds)
    sampled = [profile(k * 0.01) for k in range(1000)]
    assert min(sampled) >= bounds[0] - 1e-12 and max(sampled) <= bounds[1] + 1e-12
    assert profile.outside((-0.05, 0.2)) is outside


def test_from_config_and_validation():
    config = setpoint_config({"profile": "sine", "amplitude": 0.02,
                                             "period": 2.0})
    profile = ReferenceProfile.from_config(config)
    assert profile(0.5) == pytest.approx(0.02)
    assert not profile.outside(config.support_interval)
    with pytest.raises(ParameterError, match="'profile' = 'triangle'"):
        ReferenceProfile("triangle")
    with pytest.raises(ParameterError, match="'period'"):
        ReferenceProfile("sine", period=0.0)
    with pytest.raises(ParameterError, match="'amplitude'"):
        ReferenceProfile("sine", amplitude=math.nan)


def test_ramp_profile_for_simulations():
    ramp = ReferenceProfile("ramp", amplitude=0.02, offset=0.01, step_time=1.0)
    assert ramp(0.5) == pytest.approx(0.01)
    assert ramp(3.0) == pytest.approx(0.01 + 0.02 * 2.0)
    assert ramp.outside((-0.05, 0.2))  # it runs off any foot eventually
    with pytest.raises(ParameterError, match="'profile' = 'ramp'"):
        setpoint_config({"profile": "ramp"})  # the node does not offer it
