"""command_interface velocity / position under bad inputs and stale data, over DDS with real
processes: a setpoint never leaves its limits whatever comes in (the garbage of
test_reliability_messages.py, a reference far beyond the toe, limits tight enough to bite),
and a safe-mode episode is bumpless on position commands: the first setpoint after the resume
continues from the last one, although the joint is then far from it (a push the controller
could not see), which is where re-initialising from the measured joints would have jumped."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from reliability_support import PLANT_UPSTREAM, set_forwarding, start_relay, wait_settled
from ros_harness import diagnostic_values, point, stamp
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_reliability_messages import GARBAGE

pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

STEP = 0.1
# Tight enough that the 0.1 m step (θ1 ≈ 0.078 rad at rest there, rates ~0.1 rad/s) and the
# reference beyond the toe run into them.
TIGHT = {"joint_position_limits": [-0.06, 0.06, -0.3, 0.3], "velocity_limits": [0.05, 0.2]}
BANDWIDTH = {"velocity": 10.0, "position": 2.0}
STATE_TIMEOUT = 0.2  # not the default 0.1: a loaded machine can starve a process that long
OMEGA = 2.0 * math.pi * BANDWIDTH["position"]


def _label_stamp(msg) -> float:
    """Stamp [s] of the joint state a command was computed from (``joints@<sec>.<nanosec>``)."""
    sec, nanosec = msg.layout.dim[0].label.split("@")[1].split(".")
    return int(sec) + 1e-9 * int(nanosec)


def _within(values, interface: str, position, velocity) -> bool:
    if len(values) != 2 or not all(math.isfinite(x) for x in values):
        return False
    if interface == "position":
        return all(position[2 * j] <= x <= position[2 * j + 1] for j, x in enumerate(values))
    return all(abs(x) <= velocity[j] for j, x in enumerate(values))


@pytest.mark.parametrize("interface", ["velocity", "position"])
def test_a_setpoint_never_leaves_its_limits_under_bad_inputs(launcher, observer, interface):
    setpoints = observer.collect(Float64MultiArray, f"joint_{interface}_command")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    shared = {"command_interface": interface,
              "servo.bandwidth_hz": [BANDWIDTH[interface]] * 2}
    plant = launcher.start("plant_simulator", parameters={**shared,
                                                          "servo.interpolation_period": 0.002})
    controller = launcher.start("controller", parameters={**shared, **TIGHT,
                                                          "diagnostics_rate_hz": 10.0})
    live = [plant, controller]
    setpoints.wait_for(count=20, processes=live, what="the loop to be live")
    publishers = {topic: observer.publisher(type(msg), topic, 10)
                  for topic, msg, _, _ in GARBAGE.values()}
    for topic in publishers:
        observer.wait_for_subscribers(topic, processes=live)
    publishers["zmp/reference"].publish(point(STEP))
    sent = dict.fromkeys(GARBAGE, 0)
    kinds = list(GARBAGE)
    end = time.monotonic() + 4.0
    k = 0
    while time.monotonic() < end:  # ~100 bad messages a second, all kinds
        kind = kinds[k % len(kinds)]
        topic, msg, _, _ = GARBAGE[kind]
        publishers[topic].publish(msg)
        sent[kind] += 1
        k += 1
        if k % 50 == 0:  # and a good reference now and then: far beyond the toe, or the step
            publishers["zmp/reference"].publish(point(0.5 if k % 100 else STEP))
        time.sleep(0.01)
    publishers["zmp/reference"].publish(point(0.5))
    t_far = time.monotonic()
    done = diagnostics.wait_for(lambda items: items[-1][0] > t_far + 2.0, timeout=15.0,
                                processes=live, what="2 s at the far reference")
    values = diagnostic_values(done[-1][1])

    bad = [list(m.data) for m in setpoints.messages()
           if not _within(list(m.data), interface, TIGHT["joint_position_limits"],
                          TIGHT["velocity_limits"])]
    assert not bad, bad[:5]
    assert setpoints.count > 1000
    # The limits did bite, and were counted; the garbage was rejected and counted.
    clipped = "setpoint_position_clipped" if interface == "position" else \
        "setpoint_velocity_clipped"
    print(f"{interface}: {setpoints.count} setpoints, clipped in "
          f"{values['setpoint_clipped_commands']} ticks ({clipped} {values[clipped]}), "
          f"rejected {values['rejected_messages']}")
    assert int(values["setpoint_clipped_commands"]) > 0 and int(values[clipped]) > 0
    assert values["setpoint_unsafe"] == "0" and values["unsafe_commands"] == "0"
    for key in {counter for _, _, counter, _ in GARBAGE.values()}:
        assert int(values[key]) >= 1, key
    # A position at its limit sits there: the setpoint of joint 1 pinned at 0.06 rad.
    if interface == "position":
        last = list(setpoints.latest().data)
        assert last[0] == pytest.approx(TIGHT["joint_position_limits"][1], abs=1e-12), last


def test_safe_mode_and_resume_are_bumpless_on_position_commands(launcher, observer):
    setpoints = observer.collect(Float64MultiArray, "joint_position_command")
    states = observer.collect(JointState, "upstream/joint_states")  # the plant's own output
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    shared = {"command_interface": "position", "servo.bandwidth_hz": [2.0, 2.0]}
    plant = launcher.start("plant_simulator", *PLANT_UPSTREAM, parameters={
        **shared, "publish_rate_hz": 500.0, "servo.interpolation_period": 0.002})
    relay = start_relay(launcher)
    controller = launcher.start("controller", parameters={
        **shared, "diagnostics_rate_hz": 10.0, "state_timeout": STATE_TIMEOUT})
    live = [plant, relay, controller]
    diagnostics.wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                         == "active", processes=live, what="the loop to be active")
    push = observer.publisher(Float64MultiArray, "push", 10)
    observer.wait_for_subscribers("push", processes=live)

    set_forwarding(observer, "joint_states", False, live)
    t_off = time.time()  # the stamps are this host's system clock
    diagnostics.wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                         == "safe", timeout=5.0, processes=live, what="safe mode")
    time.sleep(0.3)
    # The controller cannot see this push (no joint states): its setpoint stays where it was,
    # while the 2 Hz drive lets the waist swing out (up to 29 mrad) before it brings it back.
    pushed = time.monotonic()
    push.publish(Float64MultiArray(data=[0.0, 0.8]))
    states.wait_for(lambda items: items[-1][0] > pushed and items[-1][1].position[1] > 0.01,
                    processes=live, what="the waist swinging out")
    set_forwarding(observer, "joint_states", True, live)
    t_on = time.monotonic()
    done = diagnostics.wait_for(lambda items: items[-1][0] > t_on + 1.0 and diagnostic_values(
        items[-1][1]).get("watchdog") == "active", timeout=10.0, processes=live,
        what="active again after the blend")
    values = diagnostic_values(done[-1][1])
    assert int(values["resumes"]) >= 1 and values["setpoint_resyncs"] == "0"

    # The last setpoint of safe mode (computed from the last joint state before the outage)
    # and the first after the resume (the first from a fresh joint state).
    items = setpoints.messages()
    first = next(i for i, m in enumerate(items) if _label_stamp(m) > t_off + STATE_TIMEOUT)
    last_safe, resumed = list(items[first - 1].data), list(items[first].data)
    assert _label_stamp(items[first - 1]) < t_off
    by_stamp = {stamp(m): m for m in states.messages()}
    joint = by_stamp[_label_stamp(items[first])]
    # What a re-initialisation would have jumped by: r − θ (and the lead's (2ζ/ω) θ̇).
    error = np.abs(np.subtract(last_safe, joint.position))
    lead = np.abs(2.0 * 0.7 / OMEGA * np.asarray(joint.velocity))
    step = np.abs(np.subtract(resumed, last_safe))
    print(f"resume: setpoint step {step} rad, joint off its setpoint by {error} rad, "
          f"lead term of its rate {lead} rad")
    assert error.max() > 0.005, "the push must have moved the joint off its setpoint"
    # Bumpless: the blend starts at the last safe command (Δa = 0), the controller's w is ~0 (it
    # saw no motion), and the leak moves r by dt/τ·(θ − r) = 0.002·error: a 20th of the error
    # is generous, a re-initialisation moves by the whole of it.
    assert np.all(step <= 0.05 * error + 1e-4), (step, error)
    # And no step anywhere around it larger than the drive's rate limit over the period.
    around = np.array([list(m.data) for m in items[max(0, first - 50): first + 250]])
    assert np.all(np.abs(np.diff(around, axis=0)) <= np.array([2.0, 4.0]) * 0.002 + 1e-12)
    assert all(_within(list(m.data), "position", (-0.5, 0.5, -1.5, 1.5), ()) for m in items)


def test_a_restarted_plant_gets_setpoints_from_where_it_stands(launcher, observer):
    """The plant crashes while leaning into the step and comes back upright at rest: the
    position setpoints restart from the new plant's joints (setpoint_resyncs), not from where
    the old plant's joints were (0.07 rad away: a 2 Hz drive would lunge at 10 rad/s² for it),
    and the loop takes the new plant through the step again."""
    setpoints = observer.collect(Float64MultiArray, "joint_position_command")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    zmp = observer.collect(PointStamped, "zmp/measured")
    shared = {"command_interface": "position", "servo.bandwidth_hz": [2.0, 2.0]}
    plant_parameters = {**shared, "servo.interpolation_period": 0.002}
    first = launcher.start("plant_simulator", parameters=plant_parameters, expect_failure=True)
    controller = launcher.start("controller", parameters={**shared, "diagnostics_rate_hz": 10.0})
    diagnostics.wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                         == "active", processes=[first, controller])
    reference = observer.publisher(PointStamped, "zmp/reference", 10)
    observer.wait_for_subscribers("zmp/reference", processes=[controller])
    reference.publish(point(STEP))
    setpoints.wait_for(lambda items: items[-1][1].data[0] > 0.07, timeout=20.0,
                       processes=[first, controller], what="the ankle leaning into the step")
    first.kill()  # SIGKILL: a crash
    killed = time.time()
    diagnostics.wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                         == "safe", timeout=5.0, processes=[controller], what="safe mode")
    second = launcher.start("plant_simulator", parameters=plant_parameters)
    live = [second, controller]
    restarted = time.monotonic()
    diagnostics.wait_for(lambda items: items[-1][0] > restarted and diagnostic_values(
        items[-1][1]).get("watchdog") == "active", processes=live, what="active again")
    values = diagnostic_values(diagnostics.latest())
    assert values["setpoint_resyncs"] == "1", values["setpoint_resyncs"]

    items = setpoints.messages()
    first_new = next(i for i, m in enumerate(items) if _label_stamp(m) > killed)
    last_old, resumed = list(items[first_new - 1].data), list(items[first_new].data)
    # The joint state it came from: the new plant just started upright at rest (initial_state
    # 0), its drives holding it until setpoints arrive; the safe-mode setpoints that reach it
    # before its first joint state reaches the controller (a few ms) move it by at most
    # 10 rad/s² (5 ms)²/2 ≈ 0.1 mrad. (The observer, discovering the new publisher late, may
    # not have that state itself.)
    print(f"restart: last setpoint {last_old}, first on the new plant {resumed}")
    assert last_old[0] > 0.05  # the old plant's lean
    # From the new joints: r = θ + dt θ̇ + dt²/2 a plus the lead's (2ζ/ω) w + a/ω², a within
    # the controller's limits [10, 30] rad/s², w = θ̇ + dt a ≈ 0.
    for j, limit in enumerate((10.0, 30.0)):
        bound = limit / OMEGA**2 + 1.4 / OMEGA * 0.002 * limit + 1e-3
        assert abs(resumed[j]) <= bound, (j, resumed, bound)
    assert abs(resumed[0] - last_old[0]) > 0.05
    wait_settled(zmp, STEP, 0.05 * STEP, restarted, timeout=30.0, processes=live)
