"""Soak: plant, controller and a square-wave setpoint at 1 kHz for a long time.

    python -m benchmarks.soak --duration 600        # 10 minutes (the benchmark)
    python -m benchmarks.soak --duration 60 --json  # what test/reliability/test_soak.py runs

Samples every process's resident memory (VmRSS from /proc/<pid>/status) and reads the
controller's diagnostics (commands published per window) to count missed control periods:
expected = window_s × control_rate_hz, missed = expected − commands_in_window. Reports the RSS
slope in kB/min (least squares after a warm-up) and the missed-period rate of the first and
last thirds of the run. A leak shows as a slope; a loop that degrades as a growing miss rate.
Not collected by pytest (benchmarks/ is not a test path).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

from zmp_balance.tooling.processes import NodeProcess, dds_environment, repo_config

RATE_HZ = 1000.0
DOMAIN_ID = 56


def rss_kb(pid: int) -> int:
    """Resident set size of ``pid`` in kB (VmRSS)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for pid {pid}")


def slope_per_minute(samples: list[tuple[float, float]]) -> float:
    """Least-squares slope of (t [s], value) samples, per minute."""
    n = len(samples)
    if n < 2:
        return float("nan")
    mt = sum(t for t, _ in samples) / n
    mv = sum(v for _, v in samples) / n
    num = sum((t - mt) * (v - mv) for t, v in samples)
    den = sum((t - mt) ** 2 for t, _ in samples)
    return 60.0 * num / den if den > 0 else float("nan")


class _DiagnosticsReader:
    """Collects (time, commands_in_window, window_s) from the controller's diagnostics."""

    def __init__(self, domain_id: int) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("soak_observer", context=self.context)
        self.windows: list[tuple[float, int, float, str]] = []
        self.node.create_subscription(DiagnosticArray, "diagnostics", self._take,
                                      QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:
            pass

    def _take(self, msg) -> None:
        if not msg.status:
            return
        values = {kv.key: kv.value for kv in msg.status[0].values}
        self.windows.append((time.monotonic(), int(values["commands_in_window"]),
                             float(values["window_s"]), values["watchdog"]))

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
        self.thread.join(timeout=5.0)


def run_soak(duration: float, domain_id: int = DOMAIN_ID, rate_hz: float = RATE_HZ,
             sample_period: float = 1.0, warmup: float | None = None,
             log_dir: Path | None = None) -> dict:
    """Run the three nodes for ``duration`` s; the summary dict (see the module docstring)."""
    warmup = min(30.0, 0.2 * duration) if warmup is None else warmup
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="zmp_soak_"))
    env = dds_environment(domain_id)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    overlay = log_dir / "soak.yaml"
    overlay.write_text(
        "/**/controller:\n  ros__parameters:\n"
        f"    control_rate_hz: {rate_hz}\n    diagnostics_rate_hz: 2.0\n"
        "/**/plant_simulator:\n  ros__parameters:\n"
        f"    physics_rate_hz: {rate_hz}\n    publish_rate_hz: {rate_hz}\n"
        "/**/setpoint:\n  ros__parameters:\n"
        "    profile: square\n    amplitude: 0.04\n    offset: 0.06\n    period: 6.0\n")
    args = ["--params-file", str(repo_config()), "--params-file", str(overlay)]
    reader = _DiagnosticsReader(domain_id)
    nodes = [NodeProcess(name, args, env, log_dir / name)
             for name in ("plant_simulator", "controller", "setpoint")]
    rss: dict[str, list[tuple[float, float]]] = {n.node: [] for n in nodes}
    try:
        for node in nodes:
            node.start()
        start = time.monotonic()
        while time.monotonic() - start < duration:
            now = time.monotonic() - start
            for node in nodes:
                if not node.running:
                    raise RuntimeError(f"{node.node} exited: {node.stderr[-800:]}")
                rss[node.node].append((now, float(rss_kb(node.process.pid))))
            time.sleep(sample_period)
    finally:
        statuses = {node.node: node.stop() for node in nodes if node.process is not None}
        reader.close()
    windows = [(t - start, c, w, mode) for t, c, w, mode in reader.windows
               if t - start >= warmup and mode == "active"]
    thirds = []
    span = (duration - warmup) / 3.0
    for k in range(3):
        low, high = warmup + k * span, warmup + (k + 1) * span
        part = [(c, w) for t, c, w, _ in windows if low <= t < high]
        expected = sum(w for _, w in part) * rate_hz
        commands = sum(c for c, _ in part)
        thirds.append({"expected": round(expected), "commands": commands,
                       "missed_rate": max(0.0, expected - commands) / expected if expected else
                       float("nan")})
    summary = {
        "duration_s": duration, "rate_hz": rate_hz, "warmup_s": warmup,
        "exit_status": statuses,
        "rss_kb": {name: {"first": s[0][1], "after_warmup": next(v for t, v in s if t >= warmup),
                          "last": s[-1][1],
                          "slope_kb_per_min": round(slope_per_minute(
                              [(t, v) for t, v in s if t >= warmup]), 1)}
                   for name, s in rss.items()},
        "missed_periods": {"first_third": thirds[0], "middle_third": thirds[1],
                           "last_third": thirds[2]},
        "diagnostics_windows": len(windows),
        "log_dir": str(log_dir),
    }
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=600.0, help="seconds (default 600)")
    parser.add_argument("--rate", type=float, default=RATE_HZ, help="control and plant rate")
    parser.add_argument("--domain-id", type=int, default=DOMAIN_ID)
    parser.add_argument("--json", action="store_true", help="print the summary as JSON only")
    options = parser.parse_args(argv)
    summary = run_soak(options.duration, options.domain_id, options.rate)
    if options.json:
        print(json.dumps(summary))
        return 0
    print(f"soak: {summary['duration_s']:g} s at {summary['rate_hz']:g} Hz "
          f"(warm-up {summary['warmup_s']:g} s excluded)")
    for name, r in summary["rss_kb"].items():
        print(f"  {name:16s} RSS {r['after_warmup']:.0f} -> {r['last']:.0f} kB, slope "
              f"{r['slope_kb_per_min']:+.1f} kB/min")
    for part, m in summary["missed_periods"].items():
        print(f"  {part:13s} missed {m['missed_rate']:.2%} of {m['expected']} periods")
    print(f"  exit status {summary['exit_status']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
