"""Offline speed of the MuJoCo engine in the closed loop, against real time and the point mass.

Run: ``python -m benchmarks.mujoco_offline [--duration 10] [--repeats 5] [--json FILE]`` from
the repository root.

Both runs are :func:`zmp_balance.analysis.rigid_body.closed_loop`: the controller core
(ServoController, the node's discrete gain at 500 Hz) against the plant engine at 1 kHz, the
paper's 0.1 m ZMP step, ``duration`` s of simulated time. Reported per engine: the median and
best wall time and the median CPU time of this process over ``repeats`` runs (plant
construction, with MuJoCo's settling, excluded), the real-time factors (simulated / median
wall, simulated / median CPU) and the MuJoCo run's cost as a ratio to the point mass's in the
same run. Target: MuJoCo at least 10x faster than real time in CPU time, the engine's own cost;
the wall-time factor is printed with the load average, since on a shared machine it also
counts the time spent waiting for a core.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

from zmp_balance.analysis.rigid_body import closed_loop, controller_design, mujoco_factory
from zmp_balance.analysis.simulation import DEFAULT_STEP
from zmp_balance.config import plant_config
from zmp_balance.plants.plant import make_plant

TARGET_REAL_TIME_FACTOR = 10.0


def _time(make, design, duration: float, repeats: int) -> tuple[float, float, float, bool]:
    """(median wall, best wall, median CPU) seconds of one closed loop, and whether it fell."""
    wall, cpu = [], []
    fell = False
    for _ in range(repeats):
        plant = make()
        start, start_cpu = time.perf_counter(), time.process_time()
        run = closed_loop(plant, design, DEFAULT_STEP, duration)
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        fell = fell or run.fell
    return statistics.median(wall), min(wall), statistics.median(cpu), fell


def measure(duration: float = 10.0, repeats: int = 5) -> dict[str, float]:
    design = controller_design()
    point_mass = lambda: make_plant(plant_config({}))  # noqa: E731
    mujoco = mujoco_factory(plant_config({"engine": "mujoco"}))
    load_before = os.getloadavg()[0]
    pm_median, pm_best, pm_cpu, _ = _time(point_mass, design, duration, repeats)
    mj_median, mj_best, mj_cpu, fell = _time(mujoco, design, duration, repeats)
    return {
        "duration": duration, "repeats": repeats,
        "load_average": 0.5 * (load_before + os.getloadavg()[0]), "cores": os.cpu_count(),
        "point_mass_median_s": pm_median, "point_mass_best_s": pm_best,
        "point_mass_cpu_s": pm_cpu,
        "mujoco_median_s": mj_median, "mujoco_best_s": mj_best, "mujoco_cpu_s": mj_cpu,
        "point_mass_real_time_factor": duration / pm_median,
        "mujoco_real_time_factor": duration / mj_median,
        "mujoco_real_time_factor_cpu": duration / mj_cpu,
        "mujoco_to_point_mass": mj_median / pm_median,
        "mujoco_to_point_mass_cpu": mj_cpu / pm_cpu,
        "mujoco_fell": fell,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.mujoco_offline",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", metavar="FILE", help="also write the figures here")
    args = parser.parse_args(argv)
    r = measure(args.duration, args.repeats)
    print(f"closed loop, {r['duration']:g} s simulated (500 Hz control, 1 kHz physics), "
          f"median of {r['repeats']} [best], load average {r['load_average']:.1f} on "
          f"{r['cores']} cores:")
    print(f"  point mass: wall {r['point_mass_median_s']:.3f} s [{r['point_mass_best_s']:.3f}]"
          f", CPU {r['point_mass_cpu_s']:.3f} s = {r['point_mass_real_time_factor']:.0f}x real "
          f"time (wall)")
    print(f"  mujoco:     wall {r['mujoco_median_s']:.3f} s [{r['mujoco_best_s']:.3f}], CPU "
          f"{r['mujoco_cpu_s']:.3f} s = {r['mujoco_real_time_factor']:.1f}x real time (wall), "
          f"{r['mujoco_real_time_factor_cpu']:.1f}x (CPU); {r['mujoco_to_point_mass']:.1f}x "
          f"the point mass's wall time, {r['mujoco_to_point_mass_cpu']:.1f}x its CPU time")
    ok = r["mujoco_real_time_factor_cpu"] >= TARGET_REAL_TIME_FACTOR and not r["mujoco_fell"]
    wall_ok = r["mujoco_real_time_factor"] >= TARGET_REAL_TIME_FACTOR
    print(f"  target >= {TARGET_REAL_TIME_FACTOR:g}x real time (CPU): {'met' if ok else 'MISSED'}"
          f"; in wall time: {'met' if wall_ok else 'missed'}")
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(r, indent=2))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
