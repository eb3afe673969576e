"""Bad messages into a running controller + plant over DDS: NaN/inf, missing joints, arrays of
mismatched length, out-of-range values, references outside the support interval, reordered
joints with extras. Every command received is checked; the diagnostics count each kind; the
warnings are throttled."""

from __future__ import annotations

import math
import time

import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from reliability_support import (
    PLANT_UPSTREAM,
    assert_commands_safe,
    count_lines,
    start_relay,
    wait_settled,
)
from ros_harness import diagnostic_values, point
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from zmp_balance.control.controller import WARN_PERIOD

pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

NAMES = ["ankle_pitch", "waist_pitch"]
STEP = 0.1
SUPPORT = (-0.05, 0.2)
MARGIN = 0.01


def joint_state(names, positions, velocities) -> JointState:
    msg = JointState()
    msg.name, msg.position, msg.velocity = list(names), list(positions), list(velocities)
    return msg


# kind -> (topic, message, diagnostics counter it must raise, warning fragment)
GARBAGE = {
    "nan_position": ("joint_states", joint_state(NAMES, [math.nan, 0.0], [0.0, 0.0]),
                     "rejected_joint_states.non_finite", "(non_finite:"),
    "inf_velocity": ("joint_states", joint_state(NAMES, [0.0, 0.0], [0.0, -math.inf]),
                     "rejected_joint_states.non_finite", "(non_finite:"),
    "missing_joint": ("joint_states", joint_state(["ankle_pitch", "hip"], [0.0, 0.0], [0.0, 0.0]),
                      "rejected_joint_states.missing_joint", "(missing_joint:"),
    "short_positions": ("joint_states", joint_state(NAMES, [0.0], [0.0, 0.0]),
                        "rejected_joint_states.length_mismatch", "(length_mismatch:"),
    "no_velocities": ("joint_states", joint_state(NAMES, [0.0, 0.0], []),
                      "rejected_joint_states.length_mismatch", "(length_mismatch:"),
    "huge_angle": ("joint_states", joint_state(NAMES, [0.0, 1e200], [0.0, 0.0]),
                   "rejected_joint_states.out_of_range", "(out_of_range:"),
    "nan_zmp": ("zmp/measured", point(math.nan), "rejected_zmp", "non-finite zmp/measured"),
    "inf_zmp": ("zmp/measured", point(math.inf), "rejected_zmp", "non-finite zmp/measured"),
    "nan_reference": ("zmp/reference", point(math.nan), "rejected_references",
                      "non-finite zmp/reference"),
    "inf_reference": ("zmp/reference", point(-math.inf), "rejected_references",
                      "non-finite zmp/reference"),
}


def test_garbage_into_a_running_loop_is_ignored_counted_and_warned_about(launcher, observer):
    zmp = observer.collect(PointStamped, "zmp/measured")
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    plant = launcher.start("plant_simulator")
    controller = launcher.start("controller", parameters={"diagnostics_rate_hz": 10.0})
    live = [plant, controller]
    commands.wait_for(count=20, processes=live, what="the loop to be live")
    publishers = {topic: observer.publisher(type(msg), topic, 10)
                  for topic, msg, _, _ in GARBAGE.values()}
    for topic in publishers:
        observer.wait_for_subscribers(topic, processes=live)
    publishers["zmp/reference"].publish(point(STEP))
    t_ref = time.monotonic()

    sent = dict.fromkeys(GARBAGE, 0)
    kinds = list(GARBAGE)
    duration = 4.0
    k = 0
    while time.monotonic() < t_ref + duration:  # ~100 bad messages a second, all kinds
        kind = kinds[k % len(kinds)]
        topic, msg, _, _ = GARBAGE[kind]
        publishers[topic].publish(msg)
        sent[kind] += 1
        k += 1
        time.sleep(0.01)
    garbage_end = time.monotonic()
    wait_settled(zmp, STEP, 0.05 * STEP, t_ref, timeout=20.0, processes=live)

    # A reference beyond the toe: clamped to the support interval less the margin, warned.
    publishers["zmp/reference"].publish(point(0.5))
    t_far = time.monotonic()
    clamped_to = SUPPORT[1] - MARGIN
    done = diagnostics.wait_for(
        lambda items: items[-1][0] > t_far + 0.3
        and float(diagnostic_values(items[-1][1])["reference"]) == pytest.approx(clamped_to),
        processes=live, what="the clamped reference in the diagnostics")
    values = diagnostic_values(done[-1][1])
    assert int(values["references_clamped"]) >= 1
    zmp.wait_for(lambda items: items[-1][0] > t_far + 3.0, timeout=15.0, processes=live)
    after = [m.point.x for t, m in zmp.items() if t > t_far]
    assert max(after) < SUPPORT[1], "the clamped reference keeps the ZMP inside the support"

    # Every command the controller published was finite and within the limits.
    assert assert_commands_safe(commands.messages()) > 1000
    # Each kind of bad message was ignored and counted under its own key (best-effort depth-1
    # subscriptions may lose some, so between 1 and the number sent).
    values = diagnostic_values(diagnostics.latest())
    for key in {counter for _, _, counter, _ in GARBAGE.values()}:
        total = sum(sent[kind] for kind, (_, _, c, _) in GARBAGE.items() if c == key)
        assert 1 <= int(values[key]) <= total, (key, values[key], total)
    assert values["unsafe_commands"] == "0"
    assert values["watchdog"] == "active"
    # Warned about, at most once per WARN_PERIOD and kind, and the clamp was warned about.
    log = controller.stderr
    allowed = math.ceil((garbage_end - t_ref) / WARN_PERIOD) + 1
    for fragment in {f for _, _, _, f in GARBAGE.values()}:
        lines = count_lines(log, fragment)
        assert 1 <= lines <= allowed, (fragment, lines, allowed)
    assert count_lines(log, f"clamped to [{SUPPORT[0] + MARGIN:.4g}, {clamped_to:.4g}] m") == 1


def test_joints_are_found_by_name_whatever_the_order_and_extra_joints(launcher, observer):
    """The relay reverses the joint order and adds two joints whose values are NaN: the loop
    still tracks the step, and nothing is rejected (the extra joints are not read)."""
    zmp = observer.collect(PointStamped, "zmp/measured")
    states = observer.collect(JointState, "joint_states")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    plant = launcher.start("plant_simulator", *PLANT_UPSTREAM,
                           parameters={"publish_rate_hz": 500.0})
    relay = start_relay(launcher, "--reorder")
    controller = launcher.start("controller", parameters={"diagnostics_rate_hz": 10.0})
    live = [plant, relay, controller]
    first = states.wait_for(processes=live, what="relayed joint states")[0][1]
    assert list(first.name) == ["hip_roll", "waist_pitch", "ankle_pitch", "finger"]
    reference = observer.publisher(PointStamped, "zmp/reference", 10)
    observer.wait_for_subscribers("zmp/reference", processes=live)
    diagnostics.wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                         == "active", processes=live)
    reference.publish(point(STEP))
    t_ref = time.monotonic()
    wait_settled(zmp, STEP, 0.05 * STEP, t_ref, timeout=20.0, processes=live)
    values = diagnostic_values(diagnostics.latest())
    assert values["rejected_joint_states"] == "0" and values["watchdog"] == "active"
