"""``zmp_source: wrench`` in the core: Supervisor.on_wrench validates foot wrenches, combines
them into the measured ZMP (expected values worked out by hand from moment balance), drops
the ZMP when no foot is in contact (safe mode at the next tick) and needs every foot fresh."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.one_plane import OnePlane

from zmp_balance.config import controller_config
from zmp_balance.control.law import ServoController
from zmp_balance.control.supervisor import Mode, Rejection
from zmp_balance.errors import ParameterError

NAMES = ["ankle_pitch", "waist_pitch"]
K = np.array([[40.0, 9.0, 19.0, 3.7, -40.0, -0.7], [-118.0, -20.0, -41.0, -6.3, 123.0, 3.3]])
TWO_FEET = {"zmp_source": "wrench", "wrench.topics": ["left/wrench", "right/wrench"],
            "wrench.frame_ids": ["l_ft", "r_ft"], "wrench.positions": [0.02, 0.1, -0.01, -0.1],
            "wrench.heights": [0.05, 0.03], "wrench.min_normal_force": 20.0}


def make(**overrides) -> OnePlane:
    values = {"state_timeout": 0.1, "zmp_source": "wrench", **overrides}
    config = controller_config(values)
    return OnePlane(config, ServoController(K, config.sagittal.acceleration_limits))


def test_one_foot_zmp_is_the_centre_of_pressure_on_the_sole():
    sup = make(**{"wrench.heights": [0.04], "wrench.positions": [0.01, -0.02]})
    # A 500 N load at (0.07, 0.005) on the sole plus a 30 N forward, 10 N leftward friction,
    # all at the sole (z = 0); sensor at (0.01, -0.02, 0.04). Moment about the sensor:
    # r = (0.06, 0.025, -0.04), f = (30, 10, 500): tau = r x f
    # = (0.025*500 - (-0.04)*10, (-0.04)*30 - 0.06*500, 0.06*10 - 0.025*30)
    # = (12.9, -31.2, -0.15).
    assert sup.on_wrench(0, "foot_ft", (30.0, 10.0, 500.0), (12.9, -31.2, -0.15), 0.0) is None
    assert sup.zmp == pytest.approx(0.07, abs=1e-12)
    assert sup.zmp_y == pytest.approx(0.005, abs=1e-12)
    assert sup.zmp_time == 0.0 and sup.counters.zmp_measurements == 1


def test_two_feet_give_the_normal_force_weighted_centre_of_pressure():
    sup = make(**TWO_FEET)
    # Left: 300 N at (0.05, 0.12) on the floor, sensor at (0.02, 0.1, 0.05), no friction:
    # r = (0.03, 0.02, -0.05), tau = r x (0, 0, 300) = (0.02*300, -0.03*300, 0) = (6, -9, 0).
    # Right: 100 N at (0.0, -0.1) plus 20 N forward friction; sensor (-0.01, -0.1, 0.03):
    # r = (0.01, 0, -0.03), tau = r x (20, 0, 100) = (0, -0.03*20 - 0.01*100, 0) = (0, -1.6, 0).
    # Combined: x = (300*0.05 + 100*0) / 400 = 0.0375, y = (300*0.12 - 100*0.1) / 400 = 0.065.
    assert sup.on_wrench(0, "l_ft", (0.0, 0.0, 300.0), (6.0, -9.0, 0.0), 0.0) is None
    assert sup.counters.zmp_measurements == 0  # the right foot is still unknown: no ZMP
    assert sup.on_wrench(1, "r_ft", (20.0, 0.0, 100.0), (0.0, -1.6, 0.0), 0.001) is None
    assert (sup.zmp, sup.zmp_y) == pytest.approx((0.0375, 0.065), abs=1e-12)
    assert sup.feet_in_contact == 2
    # The right foot lifts (10 N <= 20 N): only the left foot's CoP remains.
    sup.on_wrench(1, "r_ft", (0.0, 0.0, 10.0), (0.5, 0.5, 0.0), 0.002)
    assert (sup.zmp, sup.zmp_y) == pytest.approx((0.05, 0.12), abs=1e-12)
    assert sup.feet_in_contact == 1 and sup.in_contact


def test_a_silent_foot_makes_the_zmp_unknown():
    sup = make(**TWO_FEET)
    sup.on_wrench(0, "l_ft", (0.0, 0.0, 300.0), (6.0, -9.0, 0.0), 0.0)
    sup.on_wrench(1, "r_ft", (0.0, 0.0, 300.0), (0.0, 0.0, 0.0), 0.0)
    n = sup.counters.zmp_measurements
    sup.on_wrench(0, "l_ft", (0.0, 0.0, 300.0), (6.0, -9.0, 0.0), 0.15)  # right 0.15 s old
    assert sup.counters.zmp_measurements == n and sup.zmp_time == 0.0


@pytest.mark.parametrize(("frame", "force", "torque", "reason"), [
    ("foot_ft", (math.nan, 0.0, 500.0), (0.0, 0.0, 0.0), Rejection.NON_FINITE),
    ("foot_ft", (0.0, 0.0, 500.0), (0.0, math.inf, 0.0), Rejection.NON_FINITE),
    ("foot_ft", (0.0, 0.0, 500.0), (0.0, 0.0, -math.nan), Rejection.NON_FINITE),
    ("base_link", (0.0, 0.0, 500.0), (0.0, 0.0, 0.0), Rejection.WRONG_FRAME),
    ("", (0.0, 0.0, 500.0), (0.0, 0.0, 0.0), Rejection.WRONG_FRAME),
    ("foot_ft", (0.0, 0.0, -20.5), (0.0, 0.0, 0.0), Rejection.NEGATIVE_NORMAL_FORCE),
])
def test_bad_wrenches_are_rejected_counted_and_leave_the_zmp(frame, force, torque, reason):
    sup = make()
    sup.on_wrench(0, "foot_ft", (0.0, 0.0, 500.0), (0.0, -25.0, 0.0), 0.0)  # CoP x = 0.05
    assert sup.on_wrench(0, frame, force, torque, 0.01) is reason
    assert sup.wrench_counters.wrench_rejected[reason.value] == 1
    assert sup.wrench_counters.rejected == 1
    assert sup.zmp == pytest.approx(0.05) and sup.zmp_time == 0.0


def test_no_foot_in_contact_drops_the_zmp_and_the_next_tick_is_safe_mode():
    sup = make()
    for i in range(20):
        t = 0.002 * i
        sup.on_joint_state(NAMES, [0.0, 0.0], [0.0, 0.0], t)
        sup.on_wrench(0, "foot_ft", (0.0, 0.0, 686.7), (0.0, 0.0, 0.0), t)
        sup.tick(t)
    assert sup.mode is Mode.ACTIVE
    # A hanging foot reads minus its own weight: out of contact, not a fault.
    assert sup.on_wrench(0, "foot_ft", (0.0, 0.0, -15.0), (0.0, 0.0, 0.0), 0.04) is None
    assert not sup.in_contact and sup.wrench_counters.no_contact == 1
    assert sup.counters.rejected == 0
    sup.on_joint_state(NAMES, [0.0, 0.0], [0.0, 0.0], 0.041)
    sup.tick(0.041)  # 1 ms later, well within state_timeout: safe at once
    assert sup.mode is Mode.SAFE and sup.counters.safe_mode_entries == 1
    # Back on the floor: resumes.
    sup.on_wrench(0, "foot_ft", (0.0, 0.0, 686.7), (0.0, 0.0, 0.0), 0.05)
    sup.on_joint_state(NAMES, [0.0, 0.0], [0.0, 0.0], 0.05)
    sup.tick(0.05)
    assert sup.in_contact and sup.mode is Mode.RESUMING


def test_point_source_defaults_are_todays():
    config = controller_config({})
    assert config.zmp_source == "point"
    assert [s.topic for s in config.wrench.sensors] == ["foot/wrench"]
    assert config.wrench.sensors[0].frame_id == "foot_ft"  # plant_simulator's wrench_frame_id


@pytest.mark.parametrize(("overrides", "name"), [
    ({"wrench.topics": []}, "wrench.topics"),
    ({"wrench.topics": ["a", "b", "c"]}, "wrench.topics"),
    ({"wrench.topics": ["a", "a"]}, "wrench.topics"),
    ({"wrench.topics": ["foot wrench"]}, "wrench.topics"),
    ({"wrench.topics": ["a", "b"]}, "wrench.frame_ids"),
    ({"wrench.positions": [0.0]}, "wrench.positions"),
    ({"wrench.positions": [0.0, math.nan]}, "wrench.positions"),
    ({"wrench.heights": [-0.01]}, "wrench.heights"),
    ({"wrench.heights": [0.0, 0.0]}, "wrench.heights"),
    ({"wrench.min_normal_force": -1.0}, "wrench.min_normal_force"),
    ({"zmp_source": "force"}, "zmp_source"),
])
def test_bad_wrench_parameters_name_the_parameter(overrides, name):
    with pytest.raises(ParameterError) as error:
        controller_config(overrides)
    assert error.value.name == name
    assert "\n" not in str(error.value)
