"""The controller's validation and safety logic without ROS: name matching, rejection,
reference clamping, watchdog, bumpless resume, the last check before publishing."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from support.one_plane import OnePlane

from zmp_balance.config import controller_config
from zmp_balance.control.joints import JointGroup, PlaneJoints
from zmp_balance.control.law import ControlOutput, ServoController
from zmp_balance.control.supervisor import (
    JointStateReader,
    LoopStats,
    Mode,
    Rejection,
    Throttle,
)

NAMES = ("ankle_pitch", "waist_pitch")
DT = 0.002  # 500 Hz
# A gain with every entry non-zero (not a design: these tests are about the logic around it).
K = np.array([[40.0, 9.0, 19.0, 3.7, -40.0, -0.7], [-118.0, -20.0, -41.0, -6.3, 123.0, 3.3]])


def make(**overrides) -> OnePlane:
    values = {"state_timeout": 0.1, "safe_mode_damping": 4.0, "resume_blend_time": 0.2,
              "support_interval": [-0.05, 0.2], "reference_margin": 0.01,
              "acceleration_limits": [10.0, 30.0]}
    values.update(overrides)
    config = controller_config(values)
    return OnePlane(config, ServoController(K, config.sagittal.acceleration_limits))


def feed(sup: OnePlane, now: float, state=(0.0, 0.0, 0.0, 0.0), zmp: float = 0.0) -> None:
    t1, t2, w1, w2 = state
    assert sup.on_joint_state(list(NAMES), [t1, t2], [w1, w2], now) is None
    assert sup.on_zmp(zmp, now) is None


# -- joint states by name ----------------------------------------------------------------------


def test_joints_are_found_by_name_in_any_order_with_extra_joints():
    reader = JointStateReader(PlaneJoints.single(*NAMES))
    assert reader.read(["waist_pitch", "ankle_pitch"], [0.2, 0.1], [2.0, 1.0]) == (
        0.1, 0.2, 1.0, 2.0, 0.0)
    assert reader.read(["hip_roll", "waist_pitch", "neck", "ankle_pitch"],
                       [9.0, 0.4, 8.0, 0.3], [9.0, 4.0, 8.0, 3.0]) == (0.3, 0.4, 3.0, 4.0, 0.0)
    # The cached lookup follows a change of order back.
    assert reader.read(["ankle_pitch", "waist_pitch"], [0.5, 0.6], [5.0, 6.0]) == (
        0.5, 0.6, 5.0, 6.0, 0.0)


def test_a_group_is_the_mean_of_its_signed_joints_about_their_offsets():
    # theta1 = -(l_ankle - 0.1) = -(r_ankle - 0.1); theta2 = -(l_hip + 0.2) = -(r_hip + 0.2)
    joints = PlaneJoints(JointGroup(("l_ankle", "r_ankle"), (-1.0, -1.0), (0.1, 0.1)),
                         JointGroup(("l_hip", "r_hip"), (-1.0, -1.0), (-0.2, -0.2)))
    reader = JointStateReader(joints)
    names = ["r_hip", "knee", "l_ankle", "l_hip", "r_ankle"]
    # l_ankle 0.05, r_ankle 0.07: theta1 = mean(0.05, 0.03) = 0.04, spread 0.01;
    # l_hip -0.25, r_hip -0.27: theta2 = mean(0.05, 0.07) = 0.06, spread 0.01.
    positions = [-0.27, 0.6, 0.05, -0.25, 0.07]
    velocities = [0.3, 9.0, 0.1, 0.5, 0.3]
    t1, t2, w1, w2, spread = reader.read(names, positions, velocities)
    assert (t1, t2) == pytest.approx((0.04, 0.06), abs=1e-15)
    assert (w1, w2) == pytest.approx((-0.2, -0.4), abs=1e-15)  # -(0.1 + 0.3)/2, -(0.5 + 0.3)/2
    assert spread == pytest.approx(0.01, abs=1e-15)
    # One missing member is a missing joint.
    assert reader.read(names[:-1], positions[:-1], velocities[:-1]) is Rejection.MISSING_JOINT


def test_a_group_that_disagrees_puts_the_robot_in_safe_mode_and_back():
    config = controller_config({
        "joint_names": ["l_ankle", "r_ankle", "waist_pitch"], "joint_groups": [2, 1],
        "joint_signs": [1.0, 1.0, 1.0], "joint_offsets": [0.0, 0.0, 0.0],
        "joint_group_tolerance": 0.02})
    sup = OnePlane(config, ServoController(K, config.sagittal.acceleration_limits))
    names = ["l_ankle", "r_ankle", "waist_pitch"]
    sup.on_joint_state(names, [0.01, 0.01, 0.0], [0.0, 0.0, 0.0], 0.0)
    sup.on_zmp(0.0, 0.0)
    sup.tick(0.0)
    assert sup.mode is Mode.ACTIVE
    # 0.05 rad apart: each is 0.025 from the mean, past 0.02.
    sup.on_joint_state(names, [0.0, 0.05, 0.0], [0.0, 0.0, 0.0], DT)
    sup.on_zmp(0.0, DT)
    sup.tick(DT)
    assert sup.mode is Mode.SAFE and sup.plane.disagreement == pytest.approx(0.025)
    assert sup.counters.group_disagreements == 1
    sup.on_joint_state(names, [0.02, 0.02, 0.0], [0.0, 0.0, 0.0], 2 * DT)
    sup.on_zmp(0.0, 2 * DT)
    sup.tick(2 * DT)
    assert sup.mode is Mode.RESUMING


def test_shuffled_joint_order_gives_the_same_command():
    commands = []
    for names, pos, vel in ((["ankle_pitch", "waist_pitch"], [0.02, -0.03], [0.1, 0.2]),
                            (["waist_pitch", "x", "ankle_pitch"], [-0.03, 7.0, 0.02],
                             [0.2, 7.0, 0.1])):
        sup = make()
        assert sup.on_joint_state(names, pos, vel, 0.0) is None
        sup.on_zmp(0.01, 0.0)
        sup.on_reference(0.05)
        sup.tick(0.0)
        commands.append(sup.tick(DT))
    assert commands[0] == commands[1]
    # and it is the law of joint 1 = ankle: -K x with x = [0.02, -0.03, 0.1, 0.2, z, 0]
    z = DT * (0.05 - 0.01)
    v = DT * -0.03
    x = np.array([0.02, -0.03, 0.1, 0.2, z, v])
    assert commands[0] == pytest.approx(tuple(np.clip(-K @ x, [-10, -30], [10, 30])), rel=1e-12)


@pytest.mark.parametrize(("names", "pos", "vel", "reason"), [
    (["ankle_pitch"], [0.0], [0.0], Rejection.MISSING_JOINT),
    (["ankle", "waist"], [0.0, 0.0], [0.0, 0.0], Rejection.MISSING_JOINT),
    (["ankle_pitch", "waist_pitch"], [0.0], [0.0, 0.0], Rejection.LENGTH_MISMATCH),
    (["ankle_pitch", "waist_pitch"], [0.0, 0.0], [], Rejection.LENGTH_MISMATCH),
    (["ankle_pitch", "waist_pitch", "neck"], [0.0, 0.0], [0.0, 0.0], Rejection.LENGTH_MISMATCH),
    (["ankle_pitch", "waist_pitch"], [math.nan, 0.0], [0.0, 0.0], Rejection.NON_FINITE),
    (["ankle_pitch", "waist_pitch"], [0.0, 0.0], [0.0, math.inf], Rejection.NON_FINITE),
    (["waist_pitch", "ankle_pitch"], [0.0, -math.inf], [0.0, 0.0], Rejection.NON_FINITE),
])
def test_bad_joint_states_are_ignored_and_counted(names, pos, vel, reason):
    sup = make()
    feed(sup, 0.0, (0.1, 0.2, 0.3, 0.4))
    assert sup.on_joint_state(names, pos, vel, 0.01) is reason
    assert sup.counters.joint_state_rejected[reason.value] == 1
    assert sup.counters.rejected == 1
    assert (sup.theta1, sup.theta2, sup.dtheta1, sup.dtheta2) == (0.1, 0.2, 0.3, 0.4)
    assert sup.state_time == 0.0  # the bad message does not refresh the watchdog
    assert sup.reader.last_detail


def test_nan_in_a_joint_we_do_not_read_is_accepted():
    sup = make()
    assert sup.on_joint_state(["finger", *NAMES], [math.nan, 0.1, 0.2],
                              [math.nan, 0.0, 0.0], 0.0) is None


def test_non_finite_zmp_and_reference_are_ignored():
    sup = make()
    assert sup.on_zmp(math.nan, 0.0) is Rejection.NON_FINITE
    assert sup.on_reference(math.inf) is Rejection.NON_FINITE
    assert sup.counters.zmp_rejected == 1 and sup.counters.reference_rejected == 1
    assert sup.reference is None and math.isnan(sup.zmp)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_reference_leaves_the_last_one_and_the_command_alone(bad):
    sup = make()
    feed(sup, 0.0, (0.01, 0.02, 0.0, 0.0), zmp=0.0)
    assert sup.on_reference(0.05) is None
    sup.tick(0.0)
    assert sup.on_reference(bad) is Rejection.NON_FINITE
    assert sup.reference == 0.05 and sup.reference_requested == 0.05
    assert sup.counters.reference_rejected == 1 and sup.counters.references == 1
    # The loop integrates the old error: z = dt (0.05 − 0), v = dt θ2 (by hand).
    feed(sup, DT, (0.01, 0.02, 0.0, 0.0), zmp=0.0)
    u = sup.tick(DT)
    x = np.array([0.01, 0.02, 0.0, 0.0, DT * 0.05, DT * 0.02])
    assert u == pytest.approx(tuple(-K @ x), rel=1e-12)
    assert math.isfinite(sup.controller.z) and sup.controller.z == pytest.approx(DT * 0.05)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_zmp_keeps_the_last_one_and_does_not_refresh_the_watchdog(bad):
    sup = make()
    feed(sup, 0.0, zmp=0.02)
    assert sup.on_zmp(bad, 0.05) is Rejection.NON_FINITE
    assert sup.zmp == 0.02 and sup.zmp_time == 0.0 and sup.counters.zmp_rejected == 1
    sup.on_joint_state(list(NAMES), [0.0, 0.0], [0.0, 0.0], 0.14)
    sup.tick(0.14)  # only bad ZMPs since t = 0: stale after state_timeout = 0.1 s
    assert sup.mode is Mode.SAFE


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("field", range(4))
def test_a_non_finite_value_of_either_joint_is_rejected(field, bad):
    sup = make()
    feed(sup, 0.0, (0.1, 0.2, 0.3, 0.4))
    values = [0.0, 0.0, 0.0, 0.0]
    values[field] = bad  # position 1, position 2, velocity 1, velocity 2
    assert sup.on_joint_state(list(NAMES), values[:2], values[2:], 0.01) is Rejection.NON_FINITE
    assert (sup.theta1, sup.theta2, sup.dtheta1, sup.dtheta2) == (0.1, 0.2, 0.3, 0.4)
    assert sup.state_time == 0.0


# -- references ----------------------------------------------------------------------------


@pytest.mark.parametrize(("requested", "expected", "clamped"), [
    (0.1, 0.1, 0), (0.19, 0.19, 0), (0.5, 0.19, 1), (-0.3, -0.04, 1), (-0.04, -0.04, 0)])
def test_references_are_clamped_to_the_support_interval_less_the_margin(requested, expected,
                                                                           clamped):
    sup = make()  # support [-0.05, 0.2], margin 0.01
    sup.on_reference(requested)
    assert sup.reference == pytest.approx(expected)
    assert sup.counters.reference_clamped == clamped


def test_a_new_margin_reclamps_the_requested_reference():
    sup = make()
    sup.on_reference(0.185)
    assert sup.reference == pytest.approx(0.185)
    sup.configure(controller_config({"reference_margin": 0.03}))
    assert sup.reference == pytest.approx(0.17)


def test_before_any_reference_the_first_measured_zmp_is_held():
    sup = make()
    feed(sup, 0.0, zmp=0.03)
    assert sup.tick(0.0) == (0.0, 0.0)  # x = 0 and zero error: nothing moves
    assert sup.reference == pytest.approx(0.03)
    sup.on_zmp(0.03, DT)
    assert sup.tick(DT) == (0.0, 0.0)
    sup2 = make()
    feed(sup2, 0.0, zmp=0.5)  # outside the support: the held reference is clamped
    sup2.tick(0.0)
    assert sup2.reference == pytest.approx(0.19)


# -- watchdog --------------------------------------------------------------------------------


def test_nothing_is_commanded_until_a_joint_state_and_a_zmp_arrived():
    sup = make()
    assert sup.tick(0.0) is None and sup.mode is Mode.WAITING
    sup.on_joint_state(list(NAMES), [0.0, 0.0], [0.0, 0.0], 0.0)
    assert sup.tick(DT) is None and sup.mode is Mode.WAITING
    sup.on_zmp(0.0, 2 * DT)
    assert sup.tick(2 * DT) == (0.0, 0.0) and sup.mode is Mode.ACTIVE
    assert sup.counters.commands == 1


def test_stale_data_enters_safe_mode_with_frozen_integrators_and_the_rest_command():
    sup = make()
    feed(sup, 0.0, (0.01, 0.02, 0.3, -0.2), zmp=0.0)
    sup.on_reference(0.1)
    t = 0.0
    while t < 0.05:  # active, integrating z and v
        feed(sup, t, (0.01, 0.02, 0.3, -0.2), zmp=0.0)
        sup.tick(t)
        t += DT
    assert sup.mode is Mode.ACTIVE and sup.controller.z > 0.0
    # Only the ZMP stops: the joint state stays fresh, so the rest command damps the
    # measured velocity.
    last_zmp = t - DT
    while t <= last_zmp + 0.1 + DT / 2:
        sup.on_joint_state(list(NAMES), [0.01, 0.02], [0.3, -0.2], t)
        u = sup.tick(t)
        t += DT
    assert sup.mode is Mode.SAFE and sup.counters.safe_mode_entries == 1
    assert u == pytest.approx((-4.0 * 0.3, -4.0 * -0.2))
    z_frozen, v_frozen = sup.controller.z, sup.controller.v
    assert z_frozen > 0.0
    for _ in range(20):
        sup.on_joint_state(list(NAMES), [0.01, 0.02], [0.3, -0.2], t)
        sup.tick(t)
        t += DT
    assert (sup.controller.z, sup.controller.v) == (z_frozen, v_frozen)


def test_safe_mode_without_joint_states_damps_a_dead_reckoned_velocity():
    sup = make(safe_mode_damping=5.0)
    feed(sup, 0.0, (0.0, 0.0, 0.4, -0.6))
    sup.tick(0.0)
    t, commands = DT, []
    while t < 1.2:  # no input at all from t = 0 on
        commands.append((t, sup.tick(t)))
        t += DT
    safe = [(t, u) for t, u in commands if t > 0.1 + DT]
    assert sup.mode is Mode.SAFE
    # θ̈ = u = −d θ̇ with θ̇ dead-reckoned: the commanded rate decays like exp(−d t) (explicit
    # Euler at dt: (1 − d dt)^n), instead of pushing the last measured rate forever.
    t1, u1 = safe[0]
    t2, u2 = safe[-1]
    ratio = u2[0] / u1[0]
    assert ratio == pytest.approx(math.exp(-5.0 * (t2 - t1)), rel=0.03)
    assert u2[1] / u1[1] == pytest.approx(ratio, rel=1e-9)
    assert abs(u2[0]) < 0.05 * abs(u1[0])


def test_resume_is_bumpless_and_blends_over_the_documented_time():
    blend = 0.2
    sup = make(resume_blend_time=blend)
    state = (0.05, -0.1, 0.2, 0.5)
    feed(sup, 0.0, state, zmp=0.0)
    sup.on_reference(0.15)
    sup.tick(0.0)
    t = DT
    while sup.mode is not Mode.SAFE:  # inputs stop
        sup.tick(t)
        t += DT
    for _ in range(10):
        last_safe = sup.tick(t)
        t += DT
    # Inputs return: a state far from the one the safe command was damping.
    outputs = []
    resume_at = t
    while t < resume_at + blend + 0.05:
        feed(sup, t, state, zmp=0.0)
        outputs.append((t, sup.tick(t), sup.mode))
        t += DT
    assert outputs[0][2] is Mode.RESUMING and sup.counters.resumes == 1
    assert outputs[0][1] == pytest.approx(last_safe, abs=1e-12)  # no jump at the switch
    # LQ command the blend heads for (same state every tick; only z, v move slowly).
    gap = max(abs(a - b) for a, b in zip(outputs[-1][1], last_safe, strict=True))
    assert gap > 1.0, "the test needs a real gap between the safe and the LQ command"
    steps = [max(abs(a - b) for a, b in zip(u, w, strict=True))
             for (_, u, _), (_, w, _) in itertools.pairwise(outputs)]
    assert max(steps) <= gap * DT / blend * 1.05 + 0.05
    switched = [t for t, _, mode in outputs if mode is Mode.ACTIVE]
    assert switched[0] - resume_at == pytest.approx(blend, abs=1.5 * DT)

    # Without blending, the frozen integrators would jump by most of the gap (so the bound
    # above is not vacuous); the bumpless re-initialisation of z, v alone keeps it small.
    sharp = make(resume_blend_time=0.0)
    feed(sharp, 0.0, state, zmp=0.0)
    sharp.on_reference(0.15)
    sharp.tick(0.0)
    t = DT
    while sharp.mode is not Mode.SAFE:
        last = sharp.tick(t)
        t += DT
    last = sharp.tick(t)
    frozen = sharp.controller.law(*state, sharp.controller.z, sharp.controller.v)
    feed(sharp, t + DT, state, zmp=0.0)
    jump = sharp.tick(t + DT)
    assert max(abs(a - b) for a, b in zip(frozen, last, strict=True)) > 0.5 * gap
    assert max(abs(a - b) for a, b in zip(jump, last, strict=True)) < 0.05 * gap


# -- the last check ------------------------------------------------------------------------


class _BrokenController(ServoController):
    """Returns what a broken law might: out of limits, then NaN."""

    __slots__ = ("outputs",)

    def step(self, *args, **kwargs):
        return self.outputs.pop(0)


@pytest.mark.parametrize("bad", [ControlOutput(50.0, 0.0, False, True),
                                 ControlOutput(0.0, math.nan, False, True),
                                 ControlOutput(-math.inf, 0.0, False, True)])
def test_an_unsafe_command_is_replaced_by_the_safe_one_and_counted(bad):
    config = controller_config({"acceleration_limits": [10.0, 30.0]})
    controller = _BrokenController(K, config.sagittal.acceleration_limits)
    controller.outputs = [bad]
    sup = OnePlane(config, controller)
    feed(sup, 0.0, (0.0, 0.0, 0.5, -0.25))
    u = sup.tick(0.0)
    assert sup.counters.unsafe_commands == 1
    damping = config.supervisor.safe_mode_damping
    assert u == pytest.approx((-damping * 0.5, damping * 0.25))


def test_new_limits_reach_the_control_law():
    sup = make()
    sup.configure(controller_config({"acceleration_limits": [1.0, 2.0]}))
    assert sup.controller.limits == (1.0, 2.0)
    feed(sup, 0.0, (0.3, 0.3, 0.0, 0.0))
    u = sup.tick(0.0)
    assert abs(u[0]) <= 1.0 and abs(u[1]) <= 2.0 and sup.saturated


# -- helpers for the node --------------------------------------------------------------------


def test_throttle_allows_one_event_per_period_and_key():
    throttle = Throttle(1.0)
    assert throttle.due("a", 0.0) and not throttle.due("a", 0.5) and throttle.due("b", 0.5)
    assert throttle.due("a", 1.0)


def test_loop_stats_measure_rate_and_compute_time_per_window():
    stats = LoopStats()
    for k in range(101):
        stats.record(k * 0.002, 1e-4 if k != 50 else 5e-4)
    rate, mean, peak, ticks = stats.take()
    assert rate == pytest.approx(500.0) and ticks == 101
    assert mean == pytest.approx((100 * 1e-4 + 5e-4) / 101) and peak == pytest.approx(5e-4)
    rate, mean, _, ticks = stats.take()
    assert ticks == 0 and math.isnan(rate) and math.isnan(mean)
