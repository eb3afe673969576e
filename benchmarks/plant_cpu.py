"""The plant simulator's CPU: each engine in closed loop with the controller, one run.

Run: ``python -m benchmarks.plant_cpu [--engines point_mass mujoco] [--rate 1000]
[--duration 10] [--repeats 3] [--tree NAME=DIR ...] [--tick] [--spin] [--domain-id N]
[--json FILE]`` from the
repository root.

Two measurements:

* **Process CPU** (the figure that counts): ``plant_simulator`` (``engine`` = each of
  ``--engines``, physics and publishing at ``--rate``) and ``controller`` (the package's
  config) as separate processes over DDS (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, a
  ``ROS_DOMAIN_ID`` of 80..89). Once the plant logs that commands arrive, after a warm-up,
  utime+stime of the plant process (/proc/<pid>/stat, every thread: executor, DDS, physics)
  over ``--duration`` s, in % of one core, and per published sample (CPU µs per
  ``joint_states`` message, counted by a subscriber in this process: a plant starved of CPU
  publishes fewer samples and so takes less CPU, which the per-sample figure corrects). The
  configurations run interleaved ``--repeats`` times (point_mass, mujoco, point_mass, ...)
  so drifting load from other work hits all alike; the ratio to the first configuration (of
  the same ``--tree``) is taken per repeat, and its median is reported. The same CPU split by thread
  (/proc/<pid>/task/*/stat): the main thread (rclpy's executor and the callbacks) and the
  rest (DDS), per sample.
* **Tick time** (``--tick``): the node's timer callback in-process (no executor, no DDS
  peer), ``time.perf_counter`` around 20 000 calls, per engine: what the callback itself
  costs, apart from the executor and the middleware (caches hot: it runs alone).
* **Executor thread** (``--spin``): the node spun by its executor (its ``executor``
  parameter: rclpy's EventsExecutor by default) in this process for ``--duration`` s, in
  closed loop with the controller (a separate process); CPU of the executor's thread alone
  (getrusage RUSAGE_THREAD), per engine, and for the point mass also with the command taken
  by its own callback (``callback``: one more executor wake-up per command) instead of by
  the tick: what the node's Python costs, without the middleware's threads; and of that,
  the CPU of the tick callback itself, of the engine's ``advance_to`` (the physics steps)
  and of its ``sample`` (time.thread_time around each):
  the tick with the caches the executor and DDS leave it, unlike ``--tick``.

``--variant NAME:PARAM=VALUE,...`` (repeatable) sets plant parameters per configuration
(e.g. ``single:executor=single --variant events:executor=events``). ``--tree NAME=DIR``
(repeatable) runs the nodes of other source trees (e.g. ``git archive
<commit> | tar -x -C DIR``) interleaved with each other, for before/after figures in one run;
the default is this checkout alone.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import threading
import time
from pathlib import Path

from benchmarks import loop
from zmp_balance.tooling.processes import NodeProcess

DOMAIN_IDS = tuple(range(80, 90))
READY = "joint_acceleration_command arriving"
"""The plant's log line once commands arrive (the loop is closed)."""


def _wait_ready(plant: NodeProcess, others: list[NodeProcess], timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while READY not in plant.stderr + plant.stdout:
        for p in (plant, *others):
            if not p.running:
                raise RuntimeError(f"{p.node} exited ({p.process.returncode}): "
                                   f"{p.stderr.strip()[-600:]}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"no command reached the plant within {timeout:g} s")
        time.sleep(0.05)


class SampleCounter:
    """Counts ``joint_states`` messages (raw, best effort) on ``domain_id``, in a thread."""

    def __init__(self, domain_id: int) -> None:
        import os

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("plant_cpu_counter", context=self.context)
        self.count = 0
        self.node.create_subscription(
            JointState, "joint_states", self._add,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _add(self, raw: bytes) -> None:
        self.count += 1

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.1)
        except Exception:
            pass

    def close(self) -> None:
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=2.0)


def thread_cpu(pid: int) -> dict[str, tuple[str, float]]:
    """utime + stime [s] of each thread of ``pid``: {tid: (name, seconds)}."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            text = (task / "stat").read_text()
        except OSError:  # the thread ended
            continue
        fields = text[text.rindex(")") + 2:].split()
        out[task.name] = (text[text.index("(") + 1:text.rindex(")")],
                          (int(fields[11]) + int(fields[12])) / loop.CLOCK_TICKS)
    return out


def run_once(engine: str, rate: float, duration: float, warmup: float, domain_id: int,
             repo: Path, log_dir: Path, extra: dict | None = None) -> dict:
    log_dir.mkdir(parents=True, exist_ok=True)
    env = loop.benchmark_environment(domain_id, repo)  # PYTHONSAFEPATH: the tree's own code
    env.setdefault("MUJOCO_GL", "egl")
    overlay = loop.write_overlay(log_dir / "overlay.yaml", {
        "plant_simulator": {"engine": engine, "publish_rate_hz": rate, "physics_rate_hz": rate,
                            **(extra or {})}})
    params = ["--params-file", str(loop.CONFIG), "--params-file", str(overlay)]
    plant = NodeProcess("plant_simulator", params, env, log_dir)
    controller = NodeProcess("controller", ["--params-file", str(loop.CONFIG)], env, log_dir)
    counter = SampleCounter(domain_id)
    try:
        plant.start()
        controller.start()
        _wait_ready(plant, [controller])
        time.sleep(warmup)
        load = loop.loadavg()
        pid = plant.process.pid
        threads0 = thread_cpu(pid)
        n0, c0, p0, t0 = counter.count, loop.cpu_seconds(pid), \
            loop.cpu_seconds(controller.process.pid), time.monotonic()
        time.sleep(duration)
        n1, c1, p1, t1 = counter.count, loop.cpu_seconds(pid), \
            loop.cpu_seconds(controller.process.pid), time.monotonic()
        threads1 = thread_cpu(pid)
        for p in (plant, controller):
            if not p.running:
                raise RuntimeError(f"{p.node} died during the run: {p.stderr.strip()[-600:]}")
    finally:
        statuses = {p.node: p.stop(timeout=15.0) for p in (controller, plant)
                    if p.process is not None}
        counter.close()
    samples = n1 - n0
    main = threads1.get(str(pid), ("", 0.0))[1] - threads0.get(str(pid), ("", 0.0))[1]
    others = sum(cpu - threads0.get(tid, ("", 0.0))[1] for tid, (_, cpu) in threads1.items()
                 if tid != str(pid))
    per = 1e6 / samples if samples else float("nan")
    return {"main_thread_us_per_sample": main * per, "other_threads_us_per_sample": others * per,
            "engine": engine, "rate_hz": rate, "plant_cpu_percent": 100 * (c1 - c0) / (t1 - t0),
            "samples_per_s": samples / (t1 - t0),
            "plant_cpu_us_per_sample": 1e6 * (c1 - c0) / samples if samples else float("nan"),
            "controller_cpu_percent": 100 * (p1 - p0) / (t1 - t0), "loadavg": load,
            "exit_status": statuses}


def tick_time(engine: str, rate: float, calls: int = 20_000) -> dict:
    """Mean and median of the plant node's timer callback [µs], in-process."""
    import rclpy

    from zmp_balance.config.schema import SCHEMA_BY_NAME  # noqa: F401  (the schema must import)
    from zmp_balance.nodes.plant_simulator import PlantSimulatorNode

    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "-p", f"engine:={engine}",
                                      "-p", f"publish_rate_hz:={rate}",
                                      "-p", f"physics_rate_hz:={rate}",
                                      "--log-level", "warn"])
    node = PlantSimulatorNode(context=context)
    try:
        node.setup()
        plant = node._plant
        h = 1.0 / rate
        times = []
        # Drive the plant's clock by hand: one physics step per call, as at rate in real time.
        clock = [plant.time]
        node._now = lambda: clock[0]
        for _ in range(calls):
            clock[0] += h
            plant.command(0.0, 0.0, clock[0])
            t0 = time.perf_counter()
            node._tick()
            times.append(time.perf_counter() - t0)
        times = times[calls // 10:]
        return {"engine": engine, "tick_mean_us": 1e6 * statistics.fmean(times),
                "tick_median_us": 1e6 * statistics.median(times)}
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def spin_cpu(engine: str, rate: float, duration: float, callback: bool = False,
             domain_id: int = DOMAIN_IDS[-1], log_dir: Path = Path("/tmp/zmp_plant_cpu")
             ) -> dict:
    """CPU % of the executor thread spinning the plant node in this process, in closed loop
    with the controller (a separate process, the package's config), see the module doc."""
    import os
    import resource

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from zmp_balance.nodes.common import make_executor
    from zmp_balance.nodes.plant_simulator import PlantSimulatorNode

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id,
               args=["--ros-args", "-p", f"engine:={engine}", "-p", f"publish_rate_hz:={rate}",
                     "-p", f"physics_rate_hz:={rate}", "--log-level", "warn"])
    node = PlantSimulatorNode(context=context)
    node.setup()
    if callback and getattr(node, "_poll_commands", False):  # back in the wait set
        node._subscriptions.append(node._command_sub)
        node._poll_commands = False
    plant = node._plant
    spent = {"tick": 0, "advance": 0, "sample": 0, "ticks": 0}
    tick, advance_to, sample = node._tick, plant.advance_to, plant.sample

    def timed(key, function):
        def call(*args):
            start = time.thread_time_ns()
            try:
                return function(*args)
            finally:
                spent[key] += time.thread_time_ns() - start
        return call

    plant.advance_to, plant.sample = timed("advance", advance_to), timed("sample", sample)
    timed_tick = timed("tick", tick)

    def counted_tick() -> None:
        spent["ticks"] += 1
        timed_tick()

    for timer in node.timers:
        if timer.callback == tick:
            timer.callback = counted_tick
    kind = node.get_parameter("executor").value
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor(context=context)
    else:
        make_executor(kind)  # checks the name
        executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    env = loop.benchmark_environment(domain_id, Path.cwd())
    controller = NodeProcess("controller", ["--params-file", str(loop.CONFIG)], env,
                             log_dir / f"spin_{engine}")
    controller.start()
    try:
        end = time.monotonic() + 30.0
        while node._plant.commands < 100:  # discovery, the controller's first commands
            executor.spin_once(timeout_sec=0.1)
            if time.monotonic() > end or not controller.running:
                raise RuntimeError(f"no commands: {controller.stderr.strip()[-600:]}")
        end = time.monotonic() + 2.0  # warm-up
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
        steps0, commands0 = node._plant.steps, node._plant.commands
        spent.update(tick=0, advance=0, sample=0, ticks=0)
        usage0, t0 = resource.getrusage(resource.RUSAGE_THREAD), time.monotonic()
        end = t0 + duration
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
        usage1, t1 = resource.getrusage(resource.RUSAGE_THREAD), time.monotonic()
        wall = t1 - t0
        cpu = (usage1.ru_utime + usage1.ru_stime - usage0.ru_utime - usage0.ru_stime) / wall
        taken_by = "tick" if getattr(node, "_poll_commands", False) else "callback"
        ticks = max(1, spent["ticks"])
        return {"engine": engine, "command": taken_by, "executor": kind,
                "executor_thread_cpu_percent": 100 * cpu,
                "steps_per_s": (node._plant.steps - steps0) / wall,
                "commands_per_s": (node._plant.commands - commands0) / wall,
                "executor_thread_cpu_us_per_step": 1e6 * cpu * wall
                / max(1, node._plant.steps - steps0),
                "executor_thread_cpu_us_per_tick": 1e6 * cpu * wall / ticks,
                "tick_cpu_us": spent["tick"] / 1e3 / ticks,
                "advance_cpu_us": spent["advance"] / 1e3 / ticks,
                "sample_cpu_us": spent["sample"] / 1e3 / ticks,
                "steps_per_tick": (node._plant.steps - steps0) / ticks,
                "loadavg": loop.loadavg()}
    finally:
        controller.stop(timeout=15.0)
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def run(engines: list[str], rate: float, duration: float, repeats: int,
        trees: dict[str, Path], log_root: Path, warmup: float = 2.0, progress=None,
        variants: dict[str, dict] | None = None, domain_ids: tuple[int, ...] = DOMAIN_IDS
        ) -> dict:
    variants = variants or {"": {}}
    configurations = [(tree, engine, variant) for tree in trees for engine in engines
                      for variant in variants]
    names = [" ".join(part for part in (tree if len(trees) > 1 else "", engine, variant) if part)
             for tree, engine, variant in configurations]
    rows = []
    domains = iter(domain_ids * (1 + repeats * len(configurations) // len(domain_ids)))
    for repeat in range(repeats):
        for (tree, engine, variant), name in zip(configurations, names, strict=True):
            row = run_once(engine, rate, duration, warmup, next(domains), trees[tree],
                           log_root / f"r{repeat}_{tree}_{engine}_{variant or 'default'}",
                           variants[variant])
            row.update(repeat=repeat, tree=tree, variant=variant, name=name)
            rows.append(row)
            if progress:
                progress(row)
    summary = {}
    # The ratio is to the first configuration of the same tree: with --tree before/after,
    # each tree's engines against its own point mass, as the target asks.
    first: dict[str, str] = {}
    for (tree, _, _), name in zip(configurations, names, strict=True):
        first.setdefault(tree, name)
    for (tree, _, _), name in zip(configurations, names, strict=True):
        mine = [r for r in rows if r["name"] == name]
        base = [r for r in rows if r["name"] == first[tree]]
        entry = {}
        for metric in ("plant_cpu_percent", "plant_cpu_us_per_sample", "samples_per_s",
                   "main_thread_us_per_sample", "other_threads_us_per_sample"):
            values = [r[metric] for r in mine]
            ratios = [a[metric] / b[metric] for a, b in zip(mine, base, strict=True)]
            entry[metric] = statistics.median(values)
            entry[metric + "_spread"] = [min(values), max(values)]
            entry[metric + "_ratio"] = statistics.median(ratios)
            entry[metric + "_ratio_spread"] = [min(ratios), max(ratios)]
        entry["ratio_to"] = first[tree]
        summary[name] = entry
    return {"rows": rows, "summary": summary, "names": names}


def markdown(results: dict) -> str:
    names = results.get("names", [])
    lines = []
    if names:
        base = results["summary"][names[0]].get("ratio_to", names[0])
        if any(results["summary"][n].get("ratio_to", base) != base for n in names):
            base = "the tree's first"
        lines += [f"| plant | CPU % of a core | ratio to {base} | CPU µs per sample | "
                  f"ratio to {base} | main thread µs per sample | other threads µs per "
                  f"sample | samples/s |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for name in names:
            s = results["summary"][name]

            def cell(metric: str, fmt: str, s=s) -> str:
                lo, hi = s[metric + "_spread"]
                return f"{s[metric]:{fmt}} [{lo:{fmt}}–{hi:{fmt}}]"

            def ratio(metric: str, s=s) -> str:
                lo, hi = s[metric + "_ratio_spread"]
                return f"{s[metric + '_ratio']:.2f} [{lo:.2f}–{hi:.2f}]"

            lines.append(f"| {name} | {cell('plant_cpu_percent', '.1f')} | "
                         f"{ratio('plant_cpu_percent')} | {cell('plant_cpu_us_per_sample', '.0f')}"
                         f" | {ratio('plant_cpu_us_per_sample')} | "
                         f"{cell('main_thread_us_per_sample', '.0f')} | "
                         f"{cell('other_threads_us_per_sample', '.0f')} | "
                         f"{results['summary'][name]['samples_per_s']:.0f} |")
    for r in results.get("spin", []):
        lines.append(f"\nexecutor thread ({r['engine']}, {r.get('executor', 'single')} executor, "
                     f"command taken by the {r['command']}): "
                     f"{r['executor_thread_cpu_percent']:.1f} % of a core, "
                     f"{r['executor_thread_cpu_us_per_step']:.0f} µs per physics step, "
                     f"{r['steps_per_s']:.0f} steps/s, {r['commands_per_s']:.0f} commands/s; "
                     f"per tick {r['executor_thread_cpu_us_per_tick']:.0f} µs, of which the "
                     f"tick {r['tick_cpu_us']:.0f} µs (advance_to {r['advance_cpu_us']:.0f}, "
                     f"{r['steps_per_tick']:.2f} steps; sample {r['sample_cpu_us']:.0f}), "
                     f"load {r['loadavg'][0]:.2f}")
    for t in results.get("tick", []):
        lines.append(f"\ntick ({t['engine']}): mean {t['tick_mean_us']:.1f} µs, median "
                     f"{t['tick_median_us']:.1f} µs per call (in-process)")
    return "\n".join(lines)


def _tree(text: str) -> tuple[str, Path]:
    name, sep, path = text.partition("=")
    if not sep or not Path(path).is_dir():
        raise argparse.ArgumentTypeError(f"--tree {text}: expected NAME=DIR (a source tree)")
    return name, Path(path).resolve()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.plant_cpu",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--engines", nargs="+", default=["point_mass", "mujoco"],
                        choices=["point_mass", "mujoco"])
    parser.add_argument("--rate", type=float, default=1000.0, help="physics and publish rate")
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--tree", dest="trees", action="append", type=_tree,
                        metavar="NAME=DIR", help="source tree of the nodes (repeatable)")
    parser.add_argument("--variant", dest="variants", action="append", metavar="NAME[:K=V,...]",
                        help="plant parameters of a configuration (repeatable), e.g. "
                             "'events:executor=events'; default: the config's")
    parser.add_argument("--tick", action="store_true", help="also time the tick in-process")
    parser.add_argument("--spin", action="store_true",
                        help="also the executor thread's CPU in-process")
    parser.add_argument("--no-loop", action="store_true",
                        help="skip the process runs (only --tick / --spin)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="one ROS_DOMAIN_ID for every run (default: 80..89 in turn)")
    parser.add_argument("--log-dir", type=Path, default=Path("/tmp/zmp_plant_cpu"))
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    trees = dict(args.trees or [("this", loop.REPO)])
    command = "python -m benchmarks.plant_cpu " + " ".join(sys.argv[1:] if argv is None
                                                            else argv)
    results: dict = {"command": command.strip()}
    if not args.no_loop:
        def progress(r):
            print(f"  {r['name']:20s} rep {r['repeat']}: plant {r['plant_cpu_percent']:.1f} %, "
                  f"{r['plant_cpu_us_per_sample']:.0f} µs/sample, {r['samples_per_s']:.0f}/s, "
                  f"controller {r['controller_cpu_percent']:.1f} %, load "
                  f"{r['loadavg'][0]:.2f}", file=sys.stderr, flush=True)

        variants = None
        if args.variants:
            variants = {}
            for text in args.variants:
                parsed = loop.parse_variant(text)
                variants[parsed.name] = parsed.parameters
        results.update(run(args.engines, args.rate, args.duration, args.repeats, trees,
                           args.log_dir, progress=progress, variants=variants,
                           domain_ids=DOMAIN_IDS if args.domain_id is None
                           else (args.domain_id,)))
    if args.spin:
        results["spin"] = []
        for _ in range(args.repeats):  # interleaved, as the process runs
            for engine in args.engines:
                for callback in ((False, True) if engine == "point_mass" else (False,)):
                    results["spin"].append(spin_cpu(
                        engine, args.rate, args.duration, callback,
                        DOMAIN_IDS[-1] if args.domain_id is None else args.domain_id))
    if args.tick:
        results["tick"] = [tick_time(e, args.rate) for e in args.engines]
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(f"Command: `{results['command']}`\n")
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
