"""Offline speed of the control core: design, one control-law step, nonlinear simulation.

Run: ``python -m benchmarks.offline [--json FILE] [--quick]`` from the repository root.

Each figure is the median of several repeats (best in brackets) and is also given as a ratio
to a baseline measured in the same run, so a slower or busier machine shows in both:

* design (continuous, discrete ZOH at 500 Hz): target < 5 ms; baseline one scipy
  ``solve_continuous_are`` on the same 6-state problem.
* one control-law step, ``ServoController.step`` as the controller node calls it (integrator
  update, u = −K x, anti-windup, clipping): target < 5 µs; baseline a bare numpy 2×6 matvec.
* 10 s of nonlinear simulation at 1 kHz (``simulate_sampled``, controller and plant at
  1 kHz): target < 0.2 s; baseline an empty Python loop of the same length.

Then how the simulation grows with the simulated duration (1, 10, 60 s) and with the control
rate (100..2000 Hz, plant at the smallest multiple of the rate >= 1 kHz), and how the discrete
design time grows with the rate.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import scipy
import scipy.linalg

from zmp_balance.analysis.comparison import physics_rate_for
from zmp_balance.analysis.simulation import Reference, simulate_sampled
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import RobotParameters

TARGETS = {"design_continuous": 5e-3, "design_discrete": 5e-3, "law_step": 5e-6,
           "sim_10s_1khz": 0.2}


def _time(call: Callable[[], object], repeats: int, number: int = 1) -> tuple[float, float]:
    """(median, best) seconds per call over ``repeats`` batches of ``number`` calls."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            call()
        samples.append((time.perf_counter() - start) / number)
    return statistics.median(samples), min(samples)


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _law_step_time(design, number: int, repeats: int) -> tuple[float, float]:
    controller = ServoController(design.K, (10.0, 30.0))
    step = controller.step
    samples = []
    for _ in range(repeats):
        controller.reset()
        start = time.perf_counter()
        for _ in range(number):
            step(0.01, -0.02, 0.1, -0.2, 0.003, 0.1, 0.002)
        samples.append((time.perf_counter() - start) / number)
    return statistics.median(samples), min(samples)


def _matvec_time(design, number: int, repeats: int) -> tuple[float, float]:
    k = np.ascontiguousarray(design.K)
    x = np.array([0.01, -0.02, 0.1, -0.2, 0.003, 0.0])
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            k @ x
        samples.append((time.perf_counter() - start) / number)
    return statistics.median(samples), min(samples)


def _empty_loop_time(length: int, repeats: int) -> tuple[float, float]:
    def loop():
        for _ in range(length):
            pass

    return _time(loop, repeats)


def run(quick: bool = False) -> dict:
    robot = RobotParameters()
    reps = 3 if quick else 7
    results: dict = {"machine": {
        "cpu": _cpu_model(), "cores": _cores(), "python": platform.python_version(),
        "numpy": np.__version__, "scipy": scipy.__version__, "platform": platform.platform()},
        "command": "python -m benchmarks.offline" + (" --quick" if quick else "")}
    design = two_mass_servo_design(robot)  # warm caches and imports
    two_mass_servo_design(robot, rate_hz=500.0)
    a, b = design.servo.system.A, design.servo.system.B
    rows = []

    def add(name, label, value, baseline_label, baseline):
        rows.append({"name": name, "label": label, "median_s": value[0], "best_s": value[1],
                     "baseline": baseline_label, "baseline_s": baseline[0],
                     "ratio": value[0] / baseline[0], "target_s": TARGETS.get(name)})

    care = _time(lambda: scipy.linalg.solve_continuous_are(a, b, design.Q, design.R,
                                                           s=design.S), reps * 10, 5)
    add("design_continuous", "design, continuous (two_mass_servo_design)",
        _time(lambda: two_mass_servo_design(robot), reps * 10, 5),
        "scipy solve_continuous_are, same problem", care)
    add("design_discrete", "design, discrete ZOH at 500 Hz",
        _time(lambda: two_mass_servo_design(robot, rate_hz=500.0), reps * 10, 5),
        "scipy solve_continuous_are, same problem", care)
    number = 20_000 if quick else 100_000
    add("law_step", "one control-law step (ServoController.step)",
        _law_step_time(design, number, reps), "bare numpy 2x6 matvec K @ x",
        _matvec_time(design, number, reps))
    sim = two_mass_servo_design(robot, rate_hz=1000.0)

    def simulate(duration, rate=1000.0, d=sim):
        return simulate_sampled(d, robot, Reference("step", 0.1), duration=duration,
                                rate_hz=rate, physics_rate_hz=physics_rate_for(rate),
                                zmp_model="nonlinear", limits=(10.0, 30.0))

    add("sim_10s_1khz", "10 s nonlinear simulation at 1 kHz",
        _time(lambda: simulate(10.0), reps), "empty Python loop, 10001 iterations",
        _empty_loop_time(10_001, reps))
    results["rows"] = rows
    durations = []
    for duration in (1.0, 10.0, 60.0):
        value = _time(lambda duration=duration: simulate(duration), max(2, reps // 2))
        durations.append({"duration_s": duration, "median_s": value[0], "best_s": value[1],
                          "per_simulated_s": value[0] / duration})
    results["by_duration"] = durations
    by_rate = []
    for rate in (100.0, 200.0, 500.0, 1000.0, 2000.0):
        d = two_mass_servo_design(robot, rate_hz=rate)
        design_time = _time(lambda rate=rate: two_mass_servo_design(robot, rate_hz=rate),
                            reps * 5, 5)
        sim_time = _time(lambda rate=rate, d=d: simulate(10.0, rate, d), max(2, reps // 2))
        by_rate.append({"rate_hz": rate, "physics_rate_hz": physics_rate_for(rate),
                        "design_median_s": design_time[0], "sim_10s_median_s": sim_time[0]})
    results["by_rate"] = by_rate
    return results


def _cores() -> int:
    import os

    return os.cpu_count() or 0


def _si(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.2f} µs"
    if seconds < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.3f} s"


def markdown(results: dict) -> str:
    m = results["machine"]
    lines = [f"Machine: {m['cpu']}, {m['cores']} cores; Python {m['python']}, numpy {m['numpy']}, "
             f"scipy {m['scipy']}", f"Command: `{results['command']}`", "",
             "| what | median (best) | target | baseline | ratio to baseline |",
             "| --- | --- | --- | --- | --- |"]
    for r in results["rows"]:
        target = r["target_s"]
        verdict = "n/a" if target is None else (
            f"< {_si(target)} {'met' if r['median_s'] < target else 'MISSED'}")
        lines.append(f"| {r['label']} | {_si(r['median_s'])} ({_si(r['best_s'])}) | {verdict} | "
                     f"{r['baseline']}: {_si(r['baseline_s'])} | {r['ratio']:.1f}x |")
    lines += ["", "| simulated duration (nonlinear, 1 kHz) | wall time | per simulated second |",
              "| --- | --- | --- |"]
    for r in results["by_duration"]:
        lines.append(f"| {r['duration_s']:g} s | {_si(r['median_s'])} | "
                     f"{_si(r['per_simulated_s'])} |")
    lines += ["", "| control rate | plant rate | discrete design | 10 s nonlinear simulation |",
              "| --- | --- | --- | --- |"]
    for r in results["by_rate"]:
        lines.append(f"| {r['rate_hz']:g} Hz | {r['physics_rate_hz']:g} Hz | "
                     f"{_si(r['design_median_s'])} | {_si(r['sim_10s_median_s'])} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.offline",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--json", metavar="FILE", help="also write the figures to this file")
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    args = parser.parse_args(argv)
    results = run(quick=args.quick)
    if args.json:
        results["command"] += f" --json {args.json}"
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(markdown(results))
    missed = [r["name"] for r in results["rows"]
              if r["target_s"] is not None and not math.isnan(r["median_s"])
              and r["median_s"] >= r["target_s"]]
    if missed:
        print(f"\ntargets missed: {', '.join(missed)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
