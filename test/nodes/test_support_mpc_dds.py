"""balance_mode mpc over DDS, real processes, on the point-mass engine with a tipping foot
(``point_mass.tipping``): a hip push the LQ servo loses (the foot tips, foot/fallen) and the
MPC recovers; a reference beyond the foot settles at the clamp with the foot flat; injected
solver failures fall back to the LQ law, counted in the diagnostics, with every command finite
and within the limits; mpc with a continuous design stops in one line with status 2.

Expected values come from the physics, not from the controller: the ankle-strategy
capture-point limit of a hip push, J = (m1 + m2) ω x_toe with ω = sqrt(g / z_com), the toe and
heel of ``support_interval``, the clamp ``support_interval`` less ``reference_margin``."""

from __future__ import annotations

import math
import time

import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_harness import diagnostic_values, point, stamp
from std_msgs.msg import Bool, Float64, Float64MultiArray

pytest.importorskip("daqp")
pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

TIPPING = {"point_mass.tipping": True}
MPC = {"balance_mode": "mpc"}
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
# config/zmp_balance.yaml, written out: the default robot and foot.
M1, M2, L1, L2, G = 30.0, 40.0, 1.0, 0.5, 9.81
HEEL, TOE = -0.05, 0.2
LIMITS = (10.0, 30.0)
REFERENCE_MARGIN = 0.01


def capture_point_limit_forward() -> float:
    """J [N·s] of the largest forward hip push the ankle alone can stop (LIPM, ZMP at the
    toe): the CoM gets J / (m1 + m2) and must stay below ω (x_toe − 0)."""
    z_com = (M1 * L1 + M2 * (L1 + L2)) / (M1 + M2)
    return (M1 + M2) * math.sqrt(G / z_com) * TOE


def start_loop(launcher, observer, controller_parameters: dict):
    topics = {
        "zmp": observer.collect(PointStamped, "zmp/measured"),
        "commands": observer.collect(Float64MultiArray, "joint_acceleration_command"),
        "control": observer.collect(DiagnosticArray, "diagnostics"),
        "foot": observer.collect(DiagnosticArray, "plant_simulator/diagnostics"),
        "fallen": observer.collect(Bool, "foot/fallen", LATCHED),
    }
    plant = launcher.start("plant_simulator", parameters=TIPPING)
    controller = launcher.start("controller", parameters=controller_parameters)
    live = [plant, controller]
    topics["commands"].wait_for(count=50, processes=live, what="the loop to be live")
    topics["zmp"].wait_for(count=50, processes=live)
    return live, topics


def foot_after(topics, t: float, live) -> dict[str, str]:
    """The plant's foot diagnostics published after plant time stamp ``t``."""
    items = topics["foot"].wait_for(lambda items: stamp(items[-1][1]) > t, processes=live,
                                    what="foot diagnostics")
    return diagnostic_values(items[-1][1])


def control_after(topics, t: float, live) -> dict[str, str]:
    items = topics["control"].wait_for(lambda items: stamp(items[-1][1]) > t, processes=live,
                                       what="controller diagnostics")
    return diagnostic_values(items[-1][1])


def push_hip(observer, live, impulse: float) -> float:
    publisher = observer.publisher(Float64, "push/hip")
    observer.wait_for_subscribers("push/hip", processes=live)
    pushed = time.time()
    publisher.publish(Float64(data=impulse))
    return pushed


def check_commands(commands) -> int:
    """Every command finite and within acceleration_limits; how many there were."""
    messages = commands.messages()
    for msg in messages:
        u = list(msg.data)
        assert len(u) == 2 and all(math.isfinite(x) for x in u), u
        assert abs(u[0]) <= LIMITS[0] and abs(u[1]) <= LIMITS[1], u
    return len(messages)


PUSH = 24.0
"""N·s forward at the hip: 62 % of the capture-point limit (the ankle alone could stop it), yet
the LQ servo, which drives the ZMP past the toe, tips the foot (offline: it falls from
23 N·s, the MPC recovers up to 32 N·s; docs/support_constraints.md)."""
PUSH_BACK = -12.5
"""N·s backward: 129 % of the backward limit (the heel is 5 cm behind the ankle), which only
the upper body can add to (offline: the LQ servo falls from −12.5, the MPC up to −15.5 N·s)."""
TILT = {PUSH: 0.25, PUSH_BACK: 2.0}
"""Largest foot tilt [deg] the MPC's recovery may show over DDS (state and command up to
~1 ms late): forward a touch of the toe; backward a brief tip on the heel that lands again
(offline 0.27 deg; 0.3-0.4 deg measured over DDS). The LQ servo's foot passes 11.5 deg."""


def test_the_pushes_are_measured_against_the_capture_point_limit():
    forward = capture_point_limit_forward()
    assert forward == pytest.approx(38.67, abs=0.01)
    assert 0.6 * forward < PUSH < 0.65 * forward
    backward = forward * -HEEL / TOE  # the same LIPM bound with the ZMP at the heel
    assert backward == pytest.approx(9.67, abs=0.01)
    assert 1.25 * backward < -PUSH_BACK < 1.3 * backward


@pytest.mark.parametrize("impulse", [PUSH, PUSH_BACK])
@pytest.mark.parametrize("mode", ["lq", "mpc"])
def test_a_hip_push_the_lq_servo_loses_and_the_mpc_recovers(launcher, observer, mode, impulse):
    live, topics = start_loop(launcher, observer, {"balance_mode": mode})
    zmp = topics["zmp"]
    assert topics["fallen"].wait_for(processes=live)[-1][1].data is False
    pushed = push_hip(observer, live, impulse)
    edge = TOE if impulse > 0 else HEEL
    if mode == "lq":
        topics["fallen"].wait_for(lambda items: items[-1][1].data is True, timeout=10.0,
                                  processes=live, what="foot/fallen true")
        items = topics["foot"].wait_for(
            lambda items: diagnostic_values(items[-1][1])["fallen"] == "true", processes=live,
            what="foot diagnostics: fallen")
        values = diagnostic_values(items[-1][1])
        assert values["tipping"] == "true"
        assert float(values["max_tilt_deg"]) > math.degrees(0.2)  # past the fall tilt
        # (Offline the foot first tips about the toe, then the LQ servo's swing back tips it
        # over the heel: max_tilt is the largest |tilt|.)
        # While it rotated, the ZMP was the edge itself (the physics of an edge contact).
        xs = [m.point.x for _, m in zmp.items()]
        assert (max(xs) if impulse > 0 else min(xs)) == pytest.approx(edge, abs=1e-9)
        assert control_after(topics, pushed, live)["balance_mode"] == "lq"
        check_commands(topics["commands"])
        return
    items = zmp.wait_for(lambda items: stamp(items[-1][1]) > pushed + 6.0, timeout=30.0,
                         processes=live, what="6 s after the push")
    after = [(stamp(m), m.point.x) for _, m in items if stamp(m) > pushed]
    if impulse > 0:
        assert max(x for _, x in after) > 0.1, "the push must load the toe"
    else:
        assert min(x for _, x in after) < -0.03, "the push must load the heel"
    # Not fallen, and the foot stayed flat up to at most a touch of the toe: offline (no
    # delay) it never reaches the toe; over DDS the state and command arrive up to ~1 ms late
    # and the foot may tilt by a few 0.01 deg (the LQ servo's tips past 11.5 deg).
    values = foot_after(topics, pushed + 6.0, live)
    assert values["fallen"] == "false" and float(values["max_tilt_deg"]) < TILT[impulse], values
    assert topics["fallen"].latest().data is False
    # Back at the reference (the start, 0) in the sixth second.
    tail = [x for t, x in after if t > pushed + 5.0]
    assert len(tail) > 100 and max(abs(x) for x in tail) < 0.005
    control = control_after(topics, pushed + 6.0, live)
    assert control["balance_mode"] == "mpc"
    # The constraints were active: QPs ran (only a predicted violation runs one) for tens of
    # periods (30 seen when a loaded machine starved the controller, against > 50 unloaded).
    assert int(control["mpc_solves"]) > 10, control
    assert control["unsafe_commands"] == "0"
    check_commands(topics["commands"])


def test_a_reference_beyond_the_toe_settles_clamped_with_the_foot_flat(launcher, observer):
    live, topics = start_loop(launcher, observer, MPC)
    zmp = topics["zmp"]
    reference = observer.publisher(PointStamped, "zmp/reference")
    observer.wait_for_subscribers("zmp/reference", processes=live)
    sent = time.time()
    reference.publish(point(0.3))  # 0.1 m beyond the toe
    items = zmp.wait_for(lambda items: stamp(items[-1][1]) > sent + 8.0, timeout=40.0,
                         processes=live, what="8 s after the reference")
    after = [(stamp(m), m.point.x) for _, m in items if stamp(m) > sent]
    clamp = TOE - REFERENCE_MARGIN
    # The eighth second (offline the 2 % settling time of the clamped step is ~4 s, the MPC's
    # ZMP then creeps the last mm from its own bound 5 mm inside the toe).
    tail = [x for t, x in after if t > sent + 7.0]
    assert len(tail) > 100
    assert max(abs(x - clamp) for x in tail) < 1e-3, "settled at the clamp"
    assert max(x for _, x in after) < TOE, "never at the toe: no tip"
    values = foot_after(topics, sent + 8.0, live)
    assert values["fallen"] == "false" and float(values["max_tilt_deg"]) == 0.0, values
    control = control_after(topics, sent + 8.0, live)
    assert control["references_clamped"] == "1"
    assert control["mpc_failures"] == "0", control  # (overruns: a busy machine may have some)
    check_commands(topics["commands"])


EVERY = 2


def test_injected_solver_failures_fall_back_to_the_lq_law(launcher, observer):
    live, topics = start_loop(launcher, observer, {**MPC, "mpc.inject_failure_every": EVERY})
    # Backward, 83 % of the ankle-strategy limit: either law recovers it (the LQ servo up to
    # −12 N·s) and the MPC's constraints are active for ~0.4 s (about 180 QPs offline).
    pushed = push_hip(observer, live, -8.0)
    topics["zmp"].wait_for(lambda items: stamp(items[-1][1]) > pushed + 5.0, timeout=30.0,
                           processes=live, what="5 s after the push")
    control = control_after(topics, pushed + 5.0, live)
    active = int(control["mpc_active"])
    failures = int(control["mpc_failures"])
    fallbacks = int(control["mpc_fallbacks"])
    solves = int(control["mpc_solves"])
    overruns = int(control["mpc_overruns"])
    assert active >= 50, control
    # Every second solve raises: exactly half the QPs (rounded down) failed, each fell back to
    # the LQ law; the rest were solved or (a busy machine) overran the time budget.
    assert failures == active // EVERY, control
    assert fallbacks == failures + overruns
    assert solves + fallbacks == active
    assert control["unsafe_commands"] == "0"
    assert check_commands(topics["commands"]) > 1000
    values = foot_after(topics, pushed + 5.0, live)
    assert values["fallen"] == "false", values
    # The window after the push reported the fallbacks (WARN with the reason).
    messages = [m.status[0] for _, m in topics["control"].items()
                if stamp(m) > pushed and "fell back" in m.status[0].message]
    assert messages and "InjectedFailureError" in messages[0].message


def test_mpc_needs_the_discrete_design(launcher):
    controller = launcher.start("controller", parameters={**MPC, "design": "continuous"},
                                expect_failure=True)
    assert launcher.wait_exit(controller) == 2
    fatal = [line for line in controller.stderr.splitlines() if "FATAL" in line]
    assert len(fatal) == 1, controller.stderr
    assert "'balance_mode' = 'mpc'" in fatal[0] and "design: discrete" in fatal[0]
    assert "Traceback" not in controller.stderr


def test_the_mode_switches_at_run_time_and_the_mpc_rebuilds_off_the_control_path(
        launcher, observer):
    live, topics = start_loop(launcher, observer, {"balance_mode": "lq"})
    node = "controller"

    def diagnostics_after(t: float, **expected: str) -> dict[str, str]:
        def match(items) -> bool:
            values = diagnostic_values(items[-1][1])
            return stamp(items[-1][1]) > t and all(values[k] == v for k, v in expected.items())
        items = topics["control"].wait_for(match, processes=live, what=str(expected))
        return diagnostic_values(items[-1][1])

    # Stand at a reference the integrators hold (z, v != 0), so a swap that lost them shows.
    target = 0.05
    reference = observer.publisher(PointStamped, "zmp/reference")
    observer.wait_for_subscribers("zmp/reference", processes=live)
    reference.publish(point(target))
    zmp = topics["zmp"]

    def settled(items) -> bool:
        recent = [m.point.x for _, m in items[-300:]]
        return len(recent) == 300 and max(abs(x - target) for x in recent) < 5e-4

    zmp.wait_for(settled, timeout=30.0, processes=live, what="settled at the reference")
    start = len(zmp.items())
    (result,) = observer.set_parameters(node, {"balance_mode": "mpc"}, processes=live)
    assert result.successful, result.reason
    diagnostics_after(time.time(), balance_mode="mpc", mpc_rebuilds="1")
    (result,) = observer.set_parameters(node, {"design": "continuous"}, processes=live)
    assert not result.successful and "design: discrete" in result.reason
    (result,) = observer.set_parameters(node, {"mpc.zmp_margin": 0.002}, processes=live)
    assert result.successful, result.reason
    diagnostics_after(time.time(), mpc_rebuilds="2")
    (result,) = observer.set_parameters(node, {"mpc.zmp_margin": 0.009}, processes=live)
    assert not result.successful and "reference_margin - 0.002" in result.reason
    (result,) = observer.set_parameters(node, {"balance_mode": "lq"}, processes=live)
    assert result.successful, result.reason
    values = diagnostics_after(time.time(), balance_mode="lq")
    assert values["watchdog"] == "active" and values["unsafe_commands"] == "0"
    time.sleep(0.5)
    # The robot stood still through three swaps: each carried the integrators over (no bump).
    after = [m.point.x for _, m in zmp.items()[start:]]
    assert len(after) > 500 and max(abs(x - target) for x in after) < 1e-3
    check_commands(topics["commands"])
