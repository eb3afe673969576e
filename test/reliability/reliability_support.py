"""Shared helpers of the reliability tests (test_reliability_*.py): the relay process, checks
on every published command, SetBool calls, log-line counting."""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from ros_harness import Launcher, node_environment

from zmp_balance.tooling.processes import NodeProcess

HERE = Path(__file__).resolve().parent
RELAY = HERE / "reliability_relay.py"

LIMITS = (10.0, 30.0)  # acceleration_limits of config/zmp_balance.yaml

PLANT_UPSTREAM = ("-r", "joint_states:=upstream/joint_states",
                  "-r", "zmp/measured:=upstream/zmp/measured",
                  "-r", "joint_acceleration_command:=upstream/joint_acceleration_command")
"""ros_args that put the plant behind the relay."""


def start_relay(launcher: Launcher, *options: str, ros_args: Sequence[str] = ()) -> NodeProcess:
    """The relay (test/reliability/reliability_relay.py) as one of ``launcher``'s processes."""
    log_dir = launcher.log_dir / f"{len(launcher.processes):02d}_relay"
    command = [sys.executable, str(RELAY), *options]
    process = NodeProcess("relay", list(ros_args) if ros_args else [],
                          node_environment(launcher.domain_id), log_dir, executable=command)
    process.start()
    launcher.processes.append((process, False))
    return process


def assert_commands_safe(messages: Iterable[Any], limits: Sequence[float] = LIMITS) -> int:
    """Every Float64MultiArray command has 2 finite values within ``limits``; returns count."""
    count = 0
    for msg in messages:
        u = list(msg.data)
        assert len(u) == 2 and all(math.isfinite(x) for x in u), u
        assert abs(u[0]) <= limits[0] and abs(u[1]) <= limits[1], u
        count += 1
    return count


def set_forwarding(observer, lane: str, on: bool, processes=()) -> None:
    """Switch the relay's ``lane`` (joint_states, zmp, commands) on or off."""
    from std_srvs.srv import SetBool

    response = observer.call(SetBool, f"relay/forward_{lane}", SetBool.Request(data=on),
                             processes=processes)
    assert response.success, response.message


def count_lines(text: str, fragment: str) -> int:
    return sum(fragment in line for line in text.splitlines())


def wait_settled(collector, target: float, tolerance: float, since: float, timeout: float,
                 processes=(), hold: float = 0.5) -> float:
    """Block until every ZMP sample (PointStamped) of the last ``hold`` s, all after
    ``since``, lies within ``tolerance`` of ``target``; returns when that held (s after
    ``since``). A step response, not a fixed time: a loaded machine slows the loop down."""
    settled_at: list[float] = []

    def settled(items) -> bool:
        t_last = items[-1][0]
        if t_last - since < hold:
            return False
        count = 0
        for t, msg in reversed(items):
            if t < t_last - hold:
                break
            if abs(msg.point.x - target) > tolerance:
                return False
            count += 1
        if count < 10:
            return False
        settled_at.append(t_last - since)
        return True

    collector.wait_for(settled, timeout=timeout, processes=processes,
                       what=f"the ZMP to settle within {tolerance:g} m of {target:g} m")
    return settled_at[-1]
