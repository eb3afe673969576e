"""Stale data over DDS: a relay between plant and controller stops forwarding the joint states
(or the measured ZMP) and then resumes. The controller enters safe mode within state_timeout
(diagnostics ERROR, integrators frozen), damps the joints to rest, and on resume blends back
into the LQ command without a jump."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
import ros_harness
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from reliability_support import (
    LIMITS,
    PLANT_UPSTREAM,
    assert_commands_safe,
    set_forwarding,
    start_relay,
)
from ros_harness import diagnostic_values, parse_gain, point, stamp
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

pytestmark = [pytest.mark.dds, pytest.mark.slow]
domain_id = ros_harness.domain_id
launcher = ros_harness.launcher
observer = ros_harness.observer

STATE_TIMEOUT = 0.2  # not the default 0.1: a loaded machine can starve a process that long
BLEND = 0.5
DAMPING = 4.0
RATE = 500.0
DIAG_PERIOD = 0.1


def _level(msg) -> int:
    level = msg.status[0].level
    return level[0] if isinstance(level, bytes) else int(level)


def _start(launcher, observer):
    commands = observer.collect(Float64MultiArray, "joint_acceleration_command")
    states = observer.collect(JointState, "upstream/joint_states")  # the plant's own output
    zmp = observer.collect(PointStamped, "upstream/zmp/measured")
    diagnostics = observer.collect(DiagnosticArray, "diagnostics")
    plant = launcher.start("plant_simulator", *PLANT_UPSTREAM,
                           parameters={"publish_rate_hz": 500.0})
    relay = start_relay(launcher)
    controller = launcher.start("controller", parameters={
        "diagnostics_rate_hz": 1.0 / DIAG_PERIOD, "resume_blend_time": BLEND,
        "state_timeout": STATE_TIMEOUT, "safe_mode_damping": DAMPING, "control_rate_hz": RATE})
    live = [plant, relay, controller]
    diagnostics.wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                         == "active", processes=live, what="the loop to be active")
    reference = observer.publisher(PointStamped, "zmp/reference", 10)
    observer.wait_for_subscribers("zmp/reference", processes=live)
    return commands, states, zmp, diagnostics, reference, live


def _label_stamp(msg) -> float:
    """System time [s] of the joint state a command was computed from (its layout label
    ``joints@<sec>.<nanosec>``, the plant's header stamp)."""
    sec, nanosec = msg.layout.dim[0].label.split("@")[1].split(".")
    return int(sec) + 1e-9 * int(nanosec)


def _step_bounds(gain: np.ndarray, spans: np.ndarray, rates: np.ndarray,
                 accelerations: np.ndarray, theta2_max: float, error_max: float) -> np.ndarray:
    """Largest change of the command from one received command to the next, per joint
    (rows: the pairs; columns: θ̈1, θ̈2), when the pair's ticks lie at most ``spans`` apart.

    The blend of supervisor.py is u = h + α (L − h) with α = (t − t0)/T, t the controller's
    clock. Ticks Δ apart (one tick or several whose commands the observer never saw) change u
    by (Δ/T)|L − h| + α|ΔL| <= 2·lim·Δ/T + |ΔL| (h and L both within the limits); the LQ
    command L = −K x changes by |ΔL| <= Σ_j |K_ij| |Δx_j|, and x moves by at most
    Δ·max|ẋ| with ẋ = [θ̇1, θ̇2, θ̈1, θ̈2, p_ref − p, θ2] measured over the window (θ̈ is the
    command, which the plant applies) over the time between the two joint states used, which
    lies within the same span (see the caller)."""
    x_dot = np.array([rates[0], rates[1], accelerations[0], accelerations[1], error_max,
                      theta2_max])
    spans = np.asarray(spans, dtype=float)[:, None]
    return spans * (2.0 * np.array(LIMITS) / BLEND + np.abs(gain) @ x_dot)


def decay_rate(times, values, limit: float, floor: float = 1e-4) -> tuple[float, int]:
    """λ of |value| ≈ A exp(−λ t) by least squares on log|value| over the samples below
    0.95·``limit`` (where the clip does not hold) and above ``floor``; and how many."""
    t = np.asarray(times, dtype=float)
    v = np.abs(np.asarray(values, dtype=float))
    keep = (v < 0.95 * limit) & (v > floor)
    assert keep.sum() >= 20, (keep.sum(), v[:5])
    slope = np.polyfit(t[keep] - t[keep][0], np.log(v[keep]), 1)[0]
    return -float(slope), int(keep.sum())


def _rest_decay(v0: float, limit: float, duration: float, damping: float = DAMPING) -> float:
    """|v(duration)| of v' = clip(−damping v, −limit, limit) from v0 (closed form)."""
    v = abs(v0)
    knee = limit / damping  # above it the limit holds: v falls linearly at `limit`
    if v > knee:
        t_lin = (v - knee) / limit
        if duration <= t_lin:
            return v - limit * duration
        v, duration = knee, duration - t_lin
    return v * math.exp(-damping * duration)


@pytest.mark.parametrize("lane", ["joint_states", "zmp"])
def test_stale_input_gives_safe_mode_and_a_bumpless_resume(launcher, observer, lane):
    commands, states, zmp, diagnostics, reference, live = _start(launcher, observer)
    # System time minus monotonic time: maps the plant's stamps onto the arrival clock.
    clock_offset = time.time() - time.monotonic()
    gain = np.array(parse_gain(diagnostic_values(diagnostics.latest())["gain_K"]))
    reference.publish(point(0.1))
    moved_at = time.monotonic()
    states.wait_for(lambda items: items[-1][0] > moved_at
                    and max(abs(v) for v in items[-1][1].velocity) > 0.1, processes=live,
                    what="the joints moving after the step")
    baseline = diagnostic_values(diagnostics.latest())
    set_forwarding(observer, lane, False, live)
    t_off = time.monotonic()
    safe = diagnostics.wait_for(lambda items: diagnostic_values(items[-1][1]).get("watchdog")
                                == "safe", timeout=5.0, processes=live, what="safe mode")
    t_safe = safe[-1][0]
    assert t_safe - t_off < STATE_TIMEOUT + DIAG_PERIOD + 0.4, "safe mode came late"
    assert _level(safe[-1][1]) == DiagnosticStatus.ERROR[0]
    assert "safe mode" in safe[-1][1].status[0].message
    decay_from = t_off + 0.2
    if lane == "zmp":
        # A push in safe mode: the rest command damps it with the measured rates, leaving the
        # joints at rest away from where the LQ law wants them, so the resume has a real gap
        # to bridge. (Not with the joint states stopped: the dead-reckoned damping cannot see
        # the push; see docs/safety.md.)
        push = observer.publisher(Float64MultiArray, "push", 10)
        observer.wait_for_subscribers("push", processes=live)
        pushed_at = time.monotonic()
        before = states.wait_for(processes=live)[-1][1].velocity[1]
        push.publish(Float64MultiArray(data=[0.4, 1.2]))  # comes to rest within the limits
        states.wait_for(lambda items: items[-1][0] > pushed_at
                        and items[-1][1].velocity[1] > before + 0.8, processes=live,
                        what="the push")
        decay_from = time.monotonic() + 0.02
    reference.publish(point(-0.03))  # the reference moves while the data is stale
    time.sleep(1.5)
    t_on_request = time.monotonic()
    set_forwarding(observer, lane, True, live)
    resumed = diagnostics.wait_for(
        lambda items: items[-1][0] > t_on_request + BLEND + 0.3
        and diagnostic_values(items[-1][1]).get("watchdog") == "active",
        timeout=5.0, processes=live, what="active again after the blend")
    values = diagnostic_values(resumed[-1][1])
    # At least this outage (a starved controller on a loaded machine may add its own).
    for key in ("safe_mode_entries", "resumes"):
        assert int(values[key]) >= int(baseline[key]) + 1, (key, values[key], baseline[key])
    assert any(diagnostic_values(m).get("watchdog") == "resuming"
               for t, m in resumed if t > t_on_request)

    # Integrators frozen in safe mode: every report of one safe-mode episode (one value of
    # safe_mode_entries) shows the same z and v. Grouped by episode: a controller starved past
    # state_timeout on a loaded machine has a short episode of its own, and the LQ law rightly
    # moves the integrators between the two.
    episodes: dict[str, set] = {}
    for t, m in resumed:
        v = diagnostic_values(m)
        if t_safe <= t < t_on_request and v["watchdog"] == "safe":
            episodes.setdefault(v["safe_mode_entries"], set()).add(
                (v["integrator_z"], v["integrator_v"]))
    assert episodes, "no safe-mode report"
    assert all(len(pairs) == 1 for pairs in episodes.values()), episodes
    outage = [v for t, m in resumed if t_safe <= t < t_on_request
              and (v := diagnostic_values(m))["watchdog"] == "safe"
              and v["safe_mode_entries"] == max(episodes, key=int)]
    assert len(outage) >= 5, outage  # the 1.5 s outage itself: 15 reports at 10 Hz

    # Joints brought to rest: θ̈ = clip(−d θ̇) (dead-reckoned when the joint states are
    # missing) makes each plant rate decay like v' = clip(−d v, ±lim): linearly while the
    # limit holds, then like exp(−d t).
    plant_states = [(t, m) for t, m in states.items() if decay_from <= t <= t_on_request]
    span = plant_states[-1][0] - plant_states[0][0]
    for joint in (0, 1):
        early = plant_states[0][1].velocity[joint]
        late = abs(plant_states[-1][1].velocity[joint])
        # At half the nominal rate at least: each command acts on a rate a few ms old and a
        # loaded machine loses some; without damping the rate would not decay at all.
        expected = _rest_decay(early, LIMITS[joint], span, DAMPING / 2.0)
        # Without joint states the rate is dead-reckoned from the commands sent: an open-loop
        # estimate whose error is not damped (5-35 % of the rate measured here, more on a
        # loaded machine where the plant misses commands). Without any damping the rate would
        # stay (or, pushed by a stale rate, reverse): at least half of it must be gone.
        slack = 0.5 * abs(early) if lane == "joint_states" else 0.0
        assert late <= 3.0 * expected + slack + 2e-3, (joint, early, late, expected, span)
    assert max(abs(v) for v in plant_states[0][1].velocity) > 0.02, "joints must be moving"

    # The rest command against safe_mode_damping d itself: u = −d v̂, v̂ the rate
    # dead-reckoned with the commands sent since the last joint state (v̂' = u).
    # (From the diagnostics' report of safe mode on: before it, an LQ command may still
    # come through.)
    rest = [(t, m) for t, m in commands.items() if max(decay_from, t_safe) <= t <= t_on_request]
    if lane == "zmp":
        # Joint states flow: each command carries the stamp of the one it used, whose rate v
        # the observer saw too. v̂ = v + u δ (δ: since that state arrived, one tick, 2 ms),
        # so −u/v = d (1 − d δ): 1 % under d, more when a starved controller ticks late.
        # The median over the window: from 0.85 d to 1.01 d (timing-free: a gain check).
        by_stamp = {stamp(m): m.velocity for _, m in states.items()}
        for joint in (0, 1):
            ratios = [-m.data[joint] / by_stamp[_label_stamp(m)][joint] for _, m in rest
                      if _label_stamp(m) in by_stamp
                      and abs(by_stamp[_label_stamp(m)][joint]) > 1e-3
                      and abs(m.data[joint]) < 0.95 * LIMITS[joint]]
            assert len(ratios) >= 20, len(ratios)
            gain_seen = float(np.median(ratios))
            print(f"lane {lane}: safe-mode command {joint} = -{gain_seen:.4g} x rate "
                  f"({len(ratios)} commands)")
            assert 0.85 * DAMPING <= gain_seen <= 1.01 * DAMPING, (joint, gain_seen)
    else:
        # No joint states: u_{k+1} = u_k (1 − d Δ_k), so once below the limits |u| decays
        # like exp(−d t) on the controller's clock (within 1 % of d for ticks up to 5 ms
        # apart), timed here by arrival: 4.02 to 4.33 /s measured for d = 4 with two busy
        # loops on the two cores (load average 14 to 17): 0.85 d to 1.2 d.
        for joint in (0, 1):
            rate, used = decay_rate([t for t, _ in rest], [m.data[joint] for _, m in rest],
                                    LIMITS[joint])
            print(f"lane {lane}: safe-mode command {joint} decays at {rate:.4g}/s "
                  f"({used} commands)")
            assert 0.85 * DAMPING <= rate <= 1.2 * DAMPING, (joint, rate, used)
    # (The damping 13x weaker that the rest check above lets through fails both by 10x.)

    # Bumpless: no step across the resume larger than the blend allows for the time that
    # passed. The ticks of two received commands i, i+1 lie at most r[i+1] − σ[i] apart
    # (arrival r of the second, stamp σ of the joint state the first was computed from):
    # a tick comes after the joint state it uses and before its command arrives. A shared
    # machine starves processes for tens of ms, and the observer may miss commands (depth 1),
    # so this span, not one control period, is what the blend law is held to. The joint
    # states the two ticks used are no further apart than their ticks, so the same span.
    # A safe-mode tick without joint states carries the last stamp before the outage: its
    # tick is then placed no earlier than its arrival less the longest stamp-to-arrival time
    # of a command with a fresh stamp (the observer's own lag).
    window = [(t, m) for t, m in commands.items()
              if t_on_request - 0.05 <= t <= t_on_request + BLEND + 0.2]
    arrivals = np.array([t + clock_offset for t, _ in window])
    stamps = np.array([_label_stamp(m) for _, m in window])
    fresh = stamps >= arrivals - STATE_TIMEOUT
    assert np.all(arrivals - stamps > 0.0)  # the clocks line up: a tick follows its state
    lag = np.max(arrivals[fresh] - stamps[fresh])
    earliest_tick = np.where(fresh, stamps, arrivals - lag)
    spans = arrivals[1:] - earliest_tick[:-1]
    steps = np.array([np.abs(np.subtract(b.data, a.data)) for (_, a), (_, b) in
                      itertools.pairwise(window)])
    moving = [(t, m) for t, m in states.items() if t_on_request - 0.05 <= t]
    rates = np.max([np.abs(m.velocity) for _, m in moving], axis=0)
    theta2 = max(abs(m.position[1]) for _, m in moving)
    error = max(abs(-0.03 - m.point.x) for t, m in zmp.items() if t >= t_on_request - 0.05)
    accelerations = np.max([np.abs(m.data) for t, m in commands.items()
                            if t >= t_on_request - 0.05], axis=0)
    bounds = _step_bounds(gain, spans, rates, accelerations, theta2, error)
    ratio = steps / bounds
    worst_at = int(np.argmax(ratio.max(axis=1)))
    worst, bound = steps[worst_at], bounds[worst_at]
    # The gap the blend bridges: the last safe command to the LQ command at the resume,
    # u = clip(−K x) with the plant's state then and the integrators frozen in safe mode.
    # (the last command before the request, however long a loaded machine held it back)
    before = [list(m.data) for t, m in commands.items() if t < t_on_request]
    state = [m for t, m in states.items() if t <= t_on_request][-1]
    frozen = outage[-1]
    x = np.array([*state.position, *state.velocity, float(frozen["integrator_z"]),
                  float(frozen["integrator_v"])])
    lq = np.clip(-gain @ x, -np.array(LIMITS), np.array(LIMITS))
    gap = np.abs(lq - before[-1])
    # One nominal step of the blend: the median spacing of the joint-state stamps (the
    # sample timing, 2 ms) plus a control period; the spans above also hold the observer's
    # lag, which on a starved machine (165 ms seen) says nothing about the controller.
    nominal = float(np.median(np.diff(stamps[fresh]))) + 1.0 / RATE
    typical = _step_bounds(gain, [nominal], rates, accelerations, theta2, error)[0]
    print(f"lane {lane}: worst step {worst} against {bound} (span {spans[worst_at] * 1e3:.1f} "
          f"ms), typical bound {typical}, gap {gap}, rates {rates}, spans max "
          f"{spans.max() * 1e3:.1f} ms, observer lag {lag * 1e3:.1f} ms")
    assert np.all(steps <= bounds), (worst, bound, spans[worst_at])
    if lane == "zmp":
        # (so a resume without the blend, which jumps by the gap, would break the bound)
        assert np.max(gap / typical) > 1.2, "the resume must bridge a gap larger than a step"
    assert assert_commands_safe(commands.messages()) > 0
