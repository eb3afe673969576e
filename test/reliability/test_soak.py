"""A 45 s soak of plant, controller and setpoint at 1 kHz (benchmarks/soak.py runs the 10
minute version): resident memory flat after warm-up, the missed-period rate not growing."""

from __future__ import annotations

import pytest
import ros_harness

from benchmarks.soak import run_soak

pytestmark = [pytest.mark.dds, pytest.mark.slow]

LEAK_BOUND_KB_PER_MIN = 1024.0
"""A leak of one 64-byte object per message at 1 kHz is ~3.8 MB/min; the processes measure
< 30 kB/min here (allocator noise)."""


def test_a_soak_at_one_kilohertz_leaves_memory_and_timing_flat(tmp_path):
    # 45 s (9 s of warm-up, thirds of 12 s: 12000 periods each) keeps the CI run short; the
    # 10 minute version is benchmarks/soak.py.
    summary = run_soak(45.0, domain_id=ros_harness.RUN_DOMAIN, warmup=9.0, log_dir=tmp_path)
    assert all(status == 0 for status in summary["exit_status"].values()), summary
    for name, rss in summary["rss_kb"].items():
        assert rss["slope_kb_per_min"] < LEAK_BOUND_KB_PER_MIN, (name, rss)
        assert rss["last"] - rss["after_warmup"] < LEAK_BOUND_KB_PER_MIN, (name, rss)
    first = summary["missed_periods"]["first_third"]
    last = summary["missed_periods"]["last_third"]
    assert first["expected"] > 10000 and last["expected"] > 10000, summary
    assert last["commands"] > 0.5 * last["expected"], summary  # the loop ran all along
    # Not growing: a loop that slows as it runs (a list that grows, a leak of timers) would
    # miss more and more periods. The rate is noisy on a shared machine, hence the slack.
    assert last["missed_rate"] <= max(2.0 * first["missed_rate"], first["missed_rate"] + 0.10), \
        summary
