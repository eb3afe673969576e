"""Plant and controller in two network namespaces joined by a veth pair (see
test/reliability/reliability_netns.py): the loop stays stable with message delay and loss on
the link, and a partition (veth down) gives safe mode on the controller and the command timeout
on the plant, then recovery.

They need root and iproute2 (+ iptables for loss); scripts/test.sh installs the tools when it
runs as root. Where something is missing they are skipped with a reason that names it and how
to get it, except under CI=true (as .ci/run is run), where that is a failure: CI must prove
they ran. ROS_DOMAIN_ID 54 inside the namespaces only (ZMP_NETNS_DOMAIN overrides it)."""

from __future__ import annotations

import math
import os
from typing import NoReturn

import pytest
from reliability_netns import (
    PLANT_FOLLOWING,
    SUPPORT_INTERVAL,
    NetnsPair,
    NetnsUnavailableError,
    excursion,
    missing_requirement,
    run_loop,
    tracking_error,
)
from reliability_support import LIMITS, count_lines

pytestmark = [pytest.mark.netns, pytest.mark.dds, pytest.mark.slow]

DOMAIN = int(os.environ.get("ZMP_NETNS_DOMAIN", "54"))
STEP = 0.1
PUSH = (0.5, -1.5)
"""Joint velocity impulse [rad/s] of a 15 N·s hip push on the point masses (Δθ̇1 = J / (m1 l1),
Δθ̇2 = −3 Δθ̇1; control.model.hip_push_velocity): offline at 250 Hz it takes the LQ servo's ZMP
24 mm past the toe."""


def _unavailable(reason: str) -> NoReturn:
    """Skip, but fail under CI=true: there a skipped namespace test would hide that it never
    ran."""
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true and this test must run there, but {reason}", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="module")
def pair():
    missing = missing_requirement()
    if missing is not None:
        _unavailable(missing)
    try:
        namespaces = NetnsPair.create()
    except NetnsUnavailableError as error:  # e.g. a container that forbids namespaces
        reason = f"network namespaces unavailable: {error}"
    else:
        reason = None
    if reason is not None:
        _unavailable(reason)
    try:
        yield namespaces
    finally:
        namespaces.destroy()


@pytest.fixture
def iptables() -> None:
    missing = missing_requirement(loss=True)
    if missing is not None:
        _unavailable(missing)


def _commands_safe(record: dict) -> int:
    for _, u1, u2 in record["commands"]:
        assert math.isfinite(u1) and math.isfinite(u2) and abs(u1) <= LIMITS[0] \
            and abs(u2) <= LIMITS[1], (u1, u2)
    return len(record["commands"])


def _clean_exits(run) -> None:
    for process in run.processes:
        assert process.process.returncode == 0 and "Traceback" not in process.stderr, (
            process.node, process.process.returncode, process.stderr[-800:])


def test_the_loop_tracks_a_step_across_a_delayed_lossy_link(iptables, pair, tmp_path):
    # Each way. Before run_loop waited for the plant to follow, this case could step while
    # the command path was still matching and send the ZMP 0.27 m off its reference (off the
    # foot); the sweep in docs/safety.md goes further. The link takes ~6-9 s to come up.
    delay, loss = 0.02, 0.2
    duration = 9.0
    run = run_loop(pair, tmp_path, DOMAIN, duration=duration, reference=STEP, delay=delay,
                   loss=loss)
    _clean_exits(run)
    assert _commands_safe(run.record) > 500
    # The mechanisms did what they say: measured delay and loss.
    for lane, stats in run.relay_stats.items():
        assert 1e3 * delay <= stats["delay_mean_ms"] <= 1e3 * delay + 3.0, (lane, stats)
    for side, (received, dropped) in run.loss.items():
        assert received > 1000 and 0.12 <= dropped / received <= 0.28, (side, received, dropped)
    # The step went out only once the plant followed the commands (run_loop): the loop was
    # closed, so the ZMP never leaves the foot on the way (it did, to −0.43 m, when the step
    # could go out before the command path had matched across the lossy link).
    path = excursion(run.record, STEP, 0.0, duration - 0.5)
    low, high = SUPPORT_INTERVAL
    assert path["outside_support_s"] == 0.0 and low <= path["zmp_range_m"][0] \
        and path["zmp_range_m"][1] <= high, path
    error = tracking_error(run.record, STEP, duration - 1.5, duration - 0.5)  # settled
    assert error < 0.05 * STEP, f"ZMP error {error:.4g} m with {delay * 1e3:g} ms, {loss:.0%}"


def test_a_partition_gives_safe_mode_then_recovery(pair, tmp_path):
    start, length = 2.0, 1.0  # s after the reference
    duration = 10.0
    run = run_loop(pair, tmp_path, DOMAIN, duration=duration, reference=STEP,
                   partition=(start, length))
    _clean_exits(run)
    assert _commands_safe(run.record) > 500
    diagnostics = run.record["diagnostics"]
    # (diagnostics are published in namespace b, next to the controller: the probe sees them
    # through the partition). Windows from when the link was down for sure until it was asked
    # to come up, in the probe's clock: safe mode within state_timeout + a diagnostics period
    # (0.1 + 0.1 s) + margin 0.1 s.
    down, up = run.record["link"]["down"], run.record["link"]["up_requested"]
    assert up - down >= 0.8 * length, run.record["link"]
    during = [v["watchdog"] for t, v in diagnostics if down + 0.3 <= t <= up]
    assert during and all(w == "safe" for w in during), during
    asked = run.record["link"]["down_requested"]
    before = [v["watchdog"] for t, v in diagnostics if asked - 0.5 <= t < asked]
    after = [v for t, v in diagnostics if t > up + 1.0]
    assert before and before[-1] == "active", before
    assert after and after[-1]["watchdog"] == "active", after[-1]
    assert int(after[-1]["safe_mode_entries"]) >= 1 and int(after[-1]["resumes"]) >= 1
    plant = next(p for p in run.processes if p.node == "plant_simulator")
    assert count_lines(plant.stderr, "no joint_acceleration_command for 0.2 s") >= 1
    assert count_lines(plant.stderr, PLANT_FOLLOWING) >= 2
    error = tracking_error(run.record, STEP, duration - 1.5, duration - 0.5)
    assert error < 0.05 * STEP, f"ZMP error {error:.4g} m after the partition healed"


@pytest.mark.parametrize("mode", ["lq", "mpc"])
def test_a_push_across_the_delayed_lossy_link(iptables, pair, tmp_path, mode):
    # 20 ms + 20 % each way, standing at 0, a 15 N·s hip push 2 s after the loop closed: the
    # LQ servo drives the ZMP past the toe (44-51 mm in the runs of docs/support_constraints.md),
    # the MPC keeps it inside the foot (toe 0.197, heel -0.047 m at worst there) and both come
    # back. mpc.time_budget 1 (the whole 4 ms period): a preempted solve on this shared machine
    # would otherwise be an LQ period right after the push (the fallback has its own test);
    # where one still overran and the ZMP left the foot, the test says xfail (below).
    delay, loss = 0.02, 0.2
    duration = 7.0
    parameters = {"balance_mode": mode} | ({"mpc": {"time_budget": 1.0}} if mode == "mpc" else {})
    run = run_loop(pair, tmp_path, DOMAIN, duration=duration, reference=0.0, delay=delay,
                   loss=loss, controller_parameters=parameters, push=PUSH, push_after=2.0)
    _clean_exits(run)
    assert _commands_safe(run.record) > 500
    assert "push_sent" in run.record["link"]
    plant = next(p for p in run.processes if p.node == "plant_simulator")
    assert count_lines(plant.stderr, "push: joint velocities changed by") == 1
    diagnostics = run.record["diagnostics"]
    assert diagnostics and diagnostics[-1][1]["balance_mode"] == mode
    path = excursion(run.record, 0.0, 0.0, duration - 0.5)
    low, high = SUPPORT_INTERVAL
    last = diagnostics[-1][1]
    if mode == "lq":
        assert path["zmp_range_m"][1] > high + 0.02, path
    else:
        assert int(last["mpc_active"]) > 0
        assert float(last["mpc_time_budget_us"]) == pytest.approx(4000.0)
        fallbacks = int(last["mpc_fallbacks"])
        assert fallbacks == int(last["mpc_overruns"]) + int(last["mpc_failures"])
        if fallbacks and not (path["outside_support_s"] == 0.0
                              and low < path["zmp_range_m"][0] < path["zmp_range_m"][1] < high):
            # Seen in 2 of ~25 runs on the shared 2-core machine: the first solve after the
            # push preempted for > 4 ms (an overrun: that period is the LQ law, the ZMP goes
            # past the toe), the QP then infeasible on the delayed state, the loop diverged.
            # Not a pass: reported as xfail with the numbers (docs/support_constraints.md).
            pytest.xfail(f"the MPC fell back to the LQ law in {fallbacks} period(s) "
                         f"({last['mpc_last_fallback']}) and the ZMP left the foot: {path}")
        assert path["outside_support_s"] == 0.0 and low < path["zmp_range_m"][0] \
            and path["zmp_range_m"][1] < high, path
    error = tracking_error(run.record, 0.0, duration - 1.5, duration - 0.5)
    assert error < 0.005, f"ZMP error {error:.4g} m after the push"
