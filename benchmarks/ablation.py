"""What each optimisation bought: the loop benchmark on the package as it was before each
change, interleaved with the package after it, same machine, same run.

Run: ``python -m benchmarks.ablation [--rate 1000] [--duration 8] [--repeats 5]
[--json FILE]`` from a git checkout. Each step is a commit of this repository (checked out
as a detached worktree under a temporary directory) plus node parameters; the measuring
tools (benchmarks/*.py of this checkout: observer, relay) are the same for every step, so only
the package changes. Rows are cumulative: each adds one change to the row above.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from benchmarks import loop

REPO = loop.REPO


@dataclass(frozen=True)
class Step:
    name: str
    commit: str
    parameters: dict
    change: str


FIFO = {"executor": "events", "thread_priority": 50}
STEPS = (
    Step("baseline", "4be97de", {},
         "SingleThreadedExecutor, normal scheduling, zmp/measured deserialized, joint_states "
         "published before zmp/measured"),
    Step("events", "c2e54a2", {"executor": "events"},
         "executor: events (rclpy.experimental.EventsExecutor, spun with spin_once(0.1 s))"),
    Step("events+fifo", "c2e54a2", FIFO,
         "thread_priority: 50 (SCHED_FIFO for every thread of plant, controller and relay)"),
    Step("raw zmp", "d069252", FIFO,
         "zmp/measured as a raw subscription, x read from the CDR bytes"),
    Step("zmp first", "88e4eac", FIFO,
         "the plant publishes zmp/measured before joint_states"),
)


def worktree(commit: str, root: Path) -> Path:
    """A detached worktree of ``commit`` with this checkout's measuring tools."""
    path = root / commit
    if not path.exists():
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(path),
                        commit], check=True, capture_output=True)
        for tool in ("observer.py", "relay.py"):
            shutil.copy(REPO / "benchmarks" / tool, path / "benchmarks" / tool)
    return path


def remove_worktrees(paths: list[Path]) -> None:
    for path in paths:
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(path)],
                       check=False, capture_output=True)


def markdown(results: dict) -> str:
    rows = {(r["variant"], r["node"]): r for r in results["loop"]["summary"]}
    lines = [f"Ablation at {results['rate_hz']:g} Hz: {results['repeats']} interleaved repeats × "
             f"{results['duration_s']:g} s, medians [min–max]; CPU in % of one core; periods "
             f"at the receiver.", "",
             "| step | change | node | CPU % | CPU / relay | latency p50/p99 µs | "
             "latency p99 / relay | periods ±20 % | sender ±20 % |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for step in results["steps"]:
        for node in loop.LOOP_NODES:
            r = rows.get((step["name"], node))
            if r is None:
                continue
            f = loop._f
            lines.append(
                f"| {step['name']} | {step['change'] if node == 'relay' else ''} | {node} | "
                f"{f(r['cpu_percent'], '.1f')} [{loop._range(r['cpu_percent_spread'], '.1f')}] | "
                f"{'1' if node == 'relay' else f(r.get('cpu_ratio'), '.2f')} | "
                f"{f(r['latency_us']['p50'])} / {f(r['latency_us']['p99'])} | "
                f"{'1' if node == 'relay' else f(r.get('latency_p99_ratio'), '.2f')} | "
                f"{f(100 * r['periods_within_20pct'], '.2f')} % | "
                f"{f(100 * r['sender_periods_within_20pct'], '.2f')} % |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.ablation",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--duration", type=float, default=8.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--nodes", nargs="+", default=list(loop.LOOP_NODES),
                        choices=loop.LOOP_NODES)
    parser.add_argument("--steps", nargs="+", default=[s.name for s in STEPS],
                        choices=[s.name for s in STEPS])
    parser.add_argument("--json", metavar="FILE", help="write the figures to this file")
    parser.add_argument("--log-dir", type=Path)
    args = parser.parse_args(argv)
    steps = [s for s in STEPS if s.name in args.steps]
    root = Path(tempfile.mkdtemp(prefix="zmp_ablation_"))
    trees = {s.commit: worktree(s.commit, root) for s in steps}
    try:
        variants = [loop.Variant(s.name, dict(s.parameters), repo=trees[s.commit])
                    for s in steps]

        def progress(r):
            print(f"  {r['variant']:12s} {r['node']:8s} rep {r['repeat']}: CPU "
                  f"{r['cpu_percent']:.1f} %, latency p99 {r['latency_us']['p99']:.0f} µs, "
                  f"±20 % {100 * r['periods_within_20pct']:.2f} %, load "
                  f"{r['loadavg_start'][0]:.2f}", file=sys.stderr, flush=True)

        measured = loop.run([args.rate], args.duration, args.repeats, args.nodes, variants,
                            log_dir=args.log_dir, progress=progress)
    finally:
        remove_worktrees(list(trees.values()))
        shutil.rmtree(root, ignore_errors=True)
    results = {"rate_hz": args.rate, "duration_s": args.duration, "repeats": args.repeats,
               "steps": [{"name": s.name, "commit": s.commit, "parameters": s.parameters,
                          "change": s.change} for s in steps],
               "loop": measured, "machine": loop.machine()}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
