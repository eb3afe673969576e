"""``python -m benchmarks``: the control loop over DDS and the offline tools, one report.

Runs :mod:`benchmarks.loop` (plant_simulator ⇄ controller as separate processes against a
bare relay, at each control rate, both loop modes, every variant), :mod:`benchmarks.offline`
(design time, one control-law step, nonlinear simulation) and :mod:`benchmarks.callbacks`
(the controller's and the relay's callbacks in-process), writes
everything to one JSON file and prints the markdown tables. Every process it starts gets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` of 70..79 of its own.

Not a test: pytest collects only ``test/``. Examples::

    python -m benchmarks                       # the full run of docs/performance.md
    python -m benchmarks --quick               # 1 kHz, 3 s, one repeat; offline --quick
    python -m benchmarks --rates 1000 --duration 20 --repeats 5 --variant tuned:executor=events
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from benchmarks import callbacks, loop, offline

DEFAULT_VARIANTS = (
    loop.Variant("default"),
    loop.Variant("tuned", {"executor": "events", "thread_priority": 50}),
)
"""The package defaults, and the settings docs/performance.md recommends at >= 500 Hz."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks",
                                     description=__doc__.splitlines()[0])
    loop.add_arguments(parser)
    parser.add_argument("--json", metavar="FILE", default="results/benchmarks.json",
                        help="write every figure here (default: %(default)s)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 1 kHz only, 3 s, 1 repeat; offline --quick")
    parser.add_argument("--no-loop", action="store_true", help="skip the DDS loop benchmark")
    parser.add_argument("--no-offline", action="store_true",
                        help="skip the offline benchmarks (control core; node callbacks)")
    args = parser.parse_args(argv)
    if args.quick:
        args.rates, args.duration, args.repeats = [loop.TARGET_RATE], 3.0, 1
    # Nothing here talks DDS itself, but keep the hygiene for anything that might.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(loop.DOMAIN_IDS[0])
    command = "python -m benchmarks " + " ".join(sys.argv[1:] if argv is None else argv)
    results: dict = {"command": command.strip(), "machine": loop.machine(),
                     "started": time.strftime("%Y-%m-%d %H:%M:%S %z")}
    sections = []
    if not args.no_loop:
        def progress(r):
            print(f"  {r['rate_hz']:g} Hz {r['variant']} {r['node']:8s} rep {r['repeat']}: "
                  f"{r['achieved_rate_hz']:.1f} Hz, ±20 % {100 * r['periods_within_20pct']:.2f}"
                  f" %, latency p50/p99 {r['latency_us']['p50']:.0f}/"
                  f"{r['latency_us']['p99']:.0f} µs, CPU {r['cpu_percent']:.1f} %, "
                  f"load {r['loadavg_start'][0]:.2f}", file=sys.stderr, flush=True)

        print("loop over DDS ...", file=sys.stderr, flush=True)
        results["loop"] = loop.run(args.rates, args.duration, args.repeats, args.nodes,
                                   args.variants or DEFAULT_VARIANTS, log_dir=args.log_dir,
                                   progress=progress)
        results["loop"]["targets"] = loop.targets(results["loop"]["summary"])
        sections.append(loop.markdown(results["loop"]))
    if not args.no_offline:
        print("offline ...", file=sys.stderr, flush=True)
        results["offline"] = offline.run(quick=args.quick)
        sections.append(offline.markdown(results["offline"]))
        results["callbacks"] = callbacks.run(number=4000 if args.quick else 20_000,
                                             repeats=3 if args.quick else 5)
        sections.append(callbacks.markdown(results["callbacks"]))
    results["machine"]["loadavg_end"] = loop.loadavg()
    m = results["machine"]
    header = (f"Machine: {m['cpu']}, {m['cores']} cores, Linux {m['kernel']}; Python "
              f"{m['python']}, rclpy {m['rclpy']}, Fast DDS {m['fastdds']} (rmw_fastrtps_cpp "
              f"{m['rmw_fastrtps_cpp']}); load average {m['loadavg'][0]:.2f} at the start, "
              f"{m['loadavg_end'][0]:.2f} at the end.\nCommand: `{results['command']}`")
    if args.json:
        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=2) + "\n")
    print("\n\n".join([header, *sections]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
