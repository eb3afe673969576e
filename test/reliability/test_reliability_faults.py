"""Process faults over DDS: the plant crashes and restarts under a running controller (safe
mode, then resume and tracking again); the controller crashes and restarts under a running
plant (the plant's command timeout brings the joints to rest, then the new controller takes
over)."""

from __future__ import annotations

import math
import time

import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from reliability_support import assert_commands_safe, count_lines, wait_settled
from ros_harness import diagnostic_values, point, stamp
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

STEP = 0.1
COMMAND_TIMEOUT = 0.2
TIMEOUT_DAMPING = 4.0
LIMITS = (10.0, 30.0)


def watchdog_is(state: str):
    return lambda items: diagnostic_values(items[-1][1]).get("watchdog") == state


def test_plant_restart_under_a_running_controller(launcher, observer):
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    zmp = observer.collect(PointStamped, "zmp/measured")
    first = launcher.start("plant_simulator", expect_failure=True)  # killed below
    controller = launcher.start("controller", parameters={"diagnostics_rate_hz": 10.0})
    diagnostics.wait_for(watchdog_is("active"), processes=[first, controller])
    reference = observer.publisher(PointStamped, "zmp/reference", 10)
    observer.wait_for_subscribers("zmp/reference", processes=[controller])
    reference.publish(point(STEP))
    time.sleep(1.0)

    first.kill()  # SIGKILL: a crash, no goodbye on DDS
    killed = time.monotonic()
    safe = diagnostics.wait_for(lambda items: items[-1][0] > killed and watchdog_is("safe")(
        items), timeout=5.0, processes=[controller], what="safe mode after the plant died")
    assert safe[-1][0] - killed < 1.0
    second = launcher.start("plant_simulator")
    live = [second, controller]
    restarted = time.monotonic()
    diagnostics.wait_for(lambda items: items[-1][0] > restarted and watchdog_is("active")(
        items), processes=live, what="active with the new plant")
    values = diagnostic_values(diagnostics.latest())
    assert int(values["safe_mode_entries"]) >= 1 and int(values["resumes"]) >= 1
    # The new plant starts upright at rest; the loop tracks the reference on it again (after
    # a large transient: the integrators resume with the old plant's values).
    wait_settled(zmp, STEP, 0.05 * STEP, restarted, timeout=30.0, processes=live)
    assert assert_commands_safe(commands.messages()) > 100
    assert "Traceback" not in controller.stderr


def _rest_decay(v0: float, limit: float, duration: float) -> float:
    """|v(duration)| of v' = clip(−d v, ±limit) from v0: linear at the limit, then exp(−d t)."""
    v = abs(v0)
    knee = limit / TIMEOUT_DAMPING
    if v > knee:
        t_lin = (v - knee) / limit
        if duration <= t_lin:
            return v - limit * duration
        v, duration = knee, duration - t_lin
    return v * math.exp(-TIMEOUT_DAMPING * duration)


def test_controller_restart_under_a_running_plant(launcher, observer):
    states = observer.collect(JointState, "joint_states")
    zmp = observer.collect(PointStamped, "zmp/measured")
    plant = launcher.start("plant_simulator")
    first = launcher.start("controller", expect_failure=True)  # killed below
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    commands.wait_for(count=20, processes=[plant, first])
    reference = observer.publisher(PointStamped, "zmp/reference", 10)
    observer.wait_for_subscribers("zmp/reference", processes=[first])
    reference.publish(point(STEP))
    # Mid-transient (not a fixed sleep: a loaded machine delivers the reference late).
    states.wait_for(lambda items: max(abs(v) for v in items[-1][1].velocity) > 0.1,
                    timeout=10.0, processes=[plant, first], what="the joints moving")

    first.kill()
    killed = time.monotonic()
    # The plant holds the last command for command_timeout, then θ̈ = clip(−d θ̇).
    states.wait_for(lambda items: items[-1][0] > killed + 2.0, timeout=10.0, processes=[plant])
    after = [(t, m) for t, m in states.items() if t > killed + COMMAND_TIMEOUT + 0.15]
    m0 = after[0][1]
    m1 = [m for t, m in after if t <= killed + 2.0][-1]
    assert max(abs(v) for v in m0.velocity) > 0.01, "the test needs the joints moving"
    # Timed by the plant's own stamps (its clock integrates the damping; arrival jitters): the
    # end rate lies on the closed-form decay from the start rate, from both sides. The
    # plant integrates v' = −d v in 1 ms steps (v_{n+1} = v_n (1 − d h): a rate 0.2 % above
    # d, 1.3 % less at the end of these 1.65 s; 0.9868 measured) and stamps a sample up to
    # one physics step from its integration time (exp(±2 d h): 0.8 %): within 2.5 %.
    span = stamp(m1) - stamp(m0)
    for joint in (0, 1):
        expected = _rest_decay(m0.velocity[joint], LIMITS[joint], span)
        late = abs(m1.velocity[joint])
        assert expected / 1.025 - 1e-9 <= late <= expected * 1.025 + 1e-9, (
            joint, m0.velocity[joint], late, expected, span)
        print(f"joint {joint}: {m0.velocity[joint]:.6g} -> {late:.6g} rad/s over {span:.4f} s, "
              f"closed form {expected:.6g} (ratio {late / expected:.5f})")
    assert count_lines(plant.stderr, f"no joint_acceleration_command for {COMMAND_TIMEOUT:g} s"
                                     f": bringing the joints to rest") >= 1

    second = launcher.start("controller")
    live = [plant, second]
    restarted = time.monotonic()
    commands.wait_for(lambda items: items[-1][0] > restarted, processes=live)
    observer.wait_for_subscribers("zmp/reference", processes=live)
    reference.publish(point(STEP))  # volatile topic: the new controller needs it again
    wait_settled(zmp, STEP, 0.05 * STEP, restarted, timeout=30.0, processes=live)
    # (more than twice only if a loaded machine starved the new controller for 0.2 s)
    # The plant logs that it follows the new controller; on a loaded machine the line can land
    # after the loop has settled, so wait for it (it must come).
    observer.wait_for(lambda: count_lines(plant.stderr, "joint_acceleration_command arriving: "
                                                        "following it") >= 2,
                      timeout=10.0, what="the plant to log that it follows the new controller",
                      processes=[plant])
    assert assert_commands_safe(commands.messages()) > 100
