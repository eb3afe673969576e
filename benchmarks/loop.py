"""The control loop over DDS: plant_simulator ⇄ controller as separate processes, against a
bare relay in the controller's place, at several control rates.

Run: ``python -m benchmarks.loop [--rates 200 500 1000 2000] [--duration 10] [--repeats 3]
[--nodes relay timer on_state] [--variant NAME:PARAM=VALUE,...] [--json FILE] [--quick]`` from
the repository root (``python -m benchmarks`` runs this and the offline benchmark).

Topology of every run (all processes with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a
``ROS_DOMAIN_ID`` of 70..79 of their own, a different one per run):

* ``plant_simulator`` publishing ``joint_states`` and ``zmp/measured`` at the control rate
  (the robot's state rate equals the loop rate, as in ros2_control where read, update and write
  share one cycle), physics at the smallest multiple of that rate >= 1 kHz;
* the loop node: ``controller`` (``loop_mode: timer`` at ``control_rate_hz``, or ``on_state``:
  one command per joint state) or the floor, :mod:`benchmarks.relay` (one command per joint
  state, no math); same QoS, same executor;
* :mod:`benchmarks.observer`, which records DDS timestamps of every joint state and command.

What is measured, in a window of ``--duration`` s after a warm-up:

* ``achieved_rate_hz``: commands published per second (from the writer's source timestamps).
* Periods of the commands, |period − nominal| (``jitter_us`` p50/p99/max) and
  ``periods_within_20pct``, twice: **at the receiver** (the observer's DDS receive timestamps:
  what the plant sees, transport included; a lost command counts as a long period) — the
  figure the targets use — and **at the sender** (the writer's source timestamps, stamped
  inside the controller's ``publish()``: its own timing without the transport;
  ``sender_*``).
* ``latency_us`` (p50/p99): from the moment a joint-state sample leaves the plant (its DDS
  source timestamp) to the moment the command computed from it arrives at the observer (DDS
  receive timestamp). The command names its sample: ``layout.dim[0].label`` =
  ``joints@<sec>.<nanosec>``, the sample's header stamp (controller and relay alike). One
  host, one clock (CLOCK_REALTIME). In timer mode this includes the wait for the next tick.
* ``cpu_percent``: utime+stime of the loop node's process (/proc/<pid>/stat) over the window,
  in % of one core; the plant's and the observer's too.
* Ratios to the relay of the same repeat and rate: latency p50/p99, CPU.

Each (rate, node) runs ``--repeats`` times, interleaved (relay, timer, on_state, relay, ...),
so drifting load from other work on the machine hits all alike; the JSON keeps every repeat,
the summary takes medians and gives the min..max spread. /proc/loadavg is recorded per run.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from zmp_balance.analysis.comparison import physics_rate_for
from zmp_balance.tooling.processes import NodeProcess, dds_environment

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / "config" / "zmp_balance.yaml"
DOMAIN_IDS = tuple(range(70, 80))
RATES = (200.0, 500.0, 1000.0, 2000.0)
LOOP_NODES = ("relay", "relay_zmp", "timer", "on_state")
"""The relay (the floor), the relay that also takes zmp/measured (the floor of a node with
the controller's two inputs; not a target, an explanation) and the controller's loop modes."""
RELAYS = ("relay", "relay_zmp")

TARGET_RATE = 1000.0
TARGETS = {"periods_within_20pct": 0.999, "latency_p99_ratio": 1.2, "cpu_ratio": 1.3}
START_TIMEOUT = 40.0
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


# --------------------------------------------------------------------------------------------
# Processes


def benchmark_environment(domain_id: int, repo: Path = REPO,
                          extra: dict[str, str] | None = None) -> dict[str, str]:
    env = dds_environment(domain_id)
    path = env.get("PYTHONPATH", "")
    env["PYTHONPATH"] = str(repo) + (os.pathsep + path if path else "")
    # ``python -m`` puts the working directory first on sys.path, before PYTHONPATH: without
    # this every other tree (``--variant``, ablation's worktrees) ran the package of the
    # directory the benchmark was started from.
    env["PYTHONSAFEPATH"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    env.update(extra or {})
    return env


def _yaml_scalar(value) -> str:
    return json.dumps(value)  # JSON scalars and lists are valid YAML


def write_overlay(path: Path, sections: dict[str, dict]) -> Path:
    lines = []
    for node, values in sections.items():
        if not values:
            continue
        lines += [f"/**/{node}:", "  ros__parameters:"]
        lines += [f"    {key}: {_yaml_scalar(value)}" for key, value in values.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def cpu_seconds(pid: int) -> float:
    """utime + stime of process ``pid`` (all its threads) [s]."""
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text[text.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def loadavg() -> list[float]:
    return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]


def _wait_for_line(process: NodeProcess, text: str, timeout: float,
                   others: Sequence[NodeProcess]) -> None:
    deadline = time.monotonic() + timeout
    while text not in process.stdout:
        for p in (process, *others):
            if not p.running:
                raise RuntimeError(f"{p.node} exited ({p.process.returncode}) before the loop "
                                   f"ran: {p.stderr.strip()[-600:]}")
        if time.monotonic() > deadline:
            raise RuntimeError(f"no command reached the observer within {timeout:g} s")
        time.sleep(0.05)


@dataclass
class Variant:
    """A configuration of the whole loop: parameters for every node (``/**`` section: the
    plant, the controller and the relay alike), environment, source tree."""

    name: str = "default"
    parameters: dict = field(default_factory=dict)
    env: dict = field(default_factory=dict)
    repo: Path = REPO
    observer_priority: int = 50
    """SCHED_FIFO priority of the observer's DDS receive threads (0: normal scheduling), so
    the receive times are those of a real-time receiver (a robot's hardware interface), not
    of a process waiting for its turn on a busy CPU."""


@dataclass
class RunSpec:
    node: str  # relay | timer | on_state
    rate_hz: float
    duration: float
    warmup: float
    domain_id: int
    repeat: int
    variant: Variant = field(default_factory=Variant)


def run_once(spec: RunSpec, log_root: Path) -> dict:
    """Start plant, loop node and observer; measure over the window; stop; analyse."""
    variant = spec.variant
    log_dir = log_root / f"r{spec.repeat}_{variant.name}_{spec.node}_{spec.rate_hz:g}hz"
    log_dir.mkdir(parents=True, exist_ok=True)
    env = benchmark_environment(spec.domain_id, variant.repo, variant.env)
    rate = spec.rate_hz
    overlay = write_overlay(log_dir / "overlay.yaml", {
        "plant_simulator": {"publish_rate_hz": rate, "physics_rate_hz": physics_rate_for(rate),
                            **variant.parameters},
        "controller": {"control_rate_hz": rate,
                       "loop_mode": "on_state" if spec.node == "on_state" else "timer",
                       **variant.parameters},
        "relay": {**variant.parameters, **({"subscribe_zmp": True}
                                          if spec.node == "relay_zmp" else {})},
    })
    params = ["--params-file", str(CONFIG), "--params-file", str(overlay)]
    plant = NodeProcess("plant_simulator", params, env, log_dir)
    if spec.node in RELAYS:
        relay_args = ["--params-file", str(overlay)]
        loop = NodeProcess(spec.node, relay_args, env, log_dir,
                           executable=[sys.executable, "-m", "benchmarks.relay"])
    else:
        loop = NodeProcess("controller", params, env, log_dir)
    data_file = log_dir / "observer.npz"
    observer = NodeProcess("observer", (), env, log_dir,
                           executable=[sys.executable, "-m", "benchmarks.observer",
                                       str(data_file), str(variant.observer_priority)])
    processes = [observer, loop, plant]
    try:
        plant.start()
        loop.start()
        observer.start()
        _wait_for_line(observer, "first-command", START_TIMEOUT, [loop, plant])
        time.sleep(spec.warmup)
        load_start = loadavg()
        pids = {"loop": loop.process.pid, "plant": plant.process.pid,
                "observer": observer.process.pid}
        cpu0 = {k: cpu_seconds(pid) for k, pid in pids.items()}
        t0_wall, t0 = time.time_ns(), time.monotonic()
        time.sleep(spec.duration)
        cpu1 = {k: cpu_seconds(pid) for k, pid in pids.items()}
        t1_wall, t1 = time.time_ns(), time.monotonic()
        load_end = loadavg()
        for p in processes:
            if not p.running:
                raise RuntimeError(f"{p.node} died during the run: {p.stderr.strip()[-600:]}")
    finally:
        statuses = {p.node: p.stop(timeout=15.0) for p in processes if p.process is not None}
    bad = {name: s for name, s in statuses.items() if s != 0}
    if bad:
        raise RuntimeError(f"unclean exit {bad}; logs in {log_dir}")
    wall = t1 - t0
    cpu = {k: 100.0 * (cpu1[k] - cpu0[k]) / wall for k in cpu0}
    with np.load(data_file) as data:
        result = analyse(dict(data), rate, t0_wall, t1_wall)
    result.update(node=spec.node, rate_hz=rate, repeat=spec.repeat, variant=variant.name,
                  variant_parameters=variant.parameters, variant_env=variant.env,
                  domain_id=spec.domain_id, duration_s=wall,
                  plant_publish_rate_hz=rate, plant_physics_rate_hz=physics_rate_for(rate),
                  cpu_percent=cpu["loop"], plant_cpu_percent=cpu["plant"],
                  observer_cpu_percent=cpu["observer"], loadavg_start=load_start,
                  loadavg_end=load_end)
    return result


# --------------------------------------------------------------------------------------------
# Analysis


def _us(values: np.ndarray) -> np.ndarray:
    return values.astype(float) / 1e3


def period_stats(times_ns: np.ndarray, nominal_s: float) -> dict:
    """Jitter (|period − nominal|, µs: p50, p99, max) and the fraction within ±20 %."""
    periods = np.diff(np.sort(times_ns)).astype(float) / 1e9
    if periods.size == 0:
        return {"periods": 0, "periods_within_20pct": math.nan,
                "jitter_us": {"p50": math.nan, "p99": math.nan, "max": math.nan}}
    deviation = np.abs(periods - nominal_s)
    return {"periods": int(periods.size),
            "periods_within_20pct": float(np.mean(deviation <= 0.2 * nominal_s)),
            "jitter_us": {"p50": float(np.percentile(deviation, 50) * 1e6),
                          "p99": float(np.percentile(deviation, 99) * 1e6),
                          "max": float(deviation.max() * 1e6)}}


def analyse(data: dict, rate_hz: float, t0_ns: int, t1_ns: int) -> dict:
    nominal = 1.0 / rate_hz
    received = data["cmd_received"]
    source = data["cmd_source"]
    seq = data["cmd_seq"]
    in_window = (received >= t0_ns) & (received <= t1_ns)
    rec_w, src_w, seq_w = received[in_window], source[in_window], seq[in_window]
    order = np.argsort(seq_w)
    src_sorted, seq_sorted = src_w[order], seq_w[order]
    span = (src_sorted[-1] - src_sorted[0]) / 1e9 if src_sorted.size > 1 else math.nan
    published = int(seq_sorted[-1] - seq_sorted[0] + 1) if seq_sorted.size else 0
    achieved = (published - 1) / span if span and span > 0 else math.nan
    receiver = period_stats(rec_w, nominal)
    # Sender side: only pairs of consecutive sequence numbers (a sample the observer lost
    # says nothing about the sender's period).
    consecutive = np.diff(seq_sorted) == 1
    sender_periods = np.diff(src_sorted)[consecutive].astype(float) / 1e9
    if sender_periods.size:
        dev = np.abs(sender_periods - nominal)
        sender = {"sender_periods_within_20pct": float(np.mean(dev <= 0.2 * nominal)),
                  "sender_jitter_us": {"p50": float(np.percentile(dev, 50) * 1e6),
                                       "p99": float(np.percentile(dev, 99) * 1e6),
                                       "max": float(dev.max() * 1e6)}}
    else:
        sender = {"sender_periods_within_20pct": math.nan,
                  "sender_jitter_us": {"p50": math.nan, "p99": math.nan, "max": math.nan}}
    lost_at_observer = published - int(seq_w.size)
    # Latency: command (by the stamp in its label) back to its joint-state sample.
    js_source = dict(zip(data["js_stamp"].tolist(), data["js_source"].tolist(), strict=True))
    stamps = data["cmd_stamp"][in_window]
    matched = np.array([js_source.get(s, -1) for s in stamps.tolist()], dtype=np.int64)
    ok = matched > 0
    latency = _us(rec_w[ok] - matched[ok])
    if latency.size:
        latency_us = {"p50": float(np.percentile(latency, 50)),
                      "p99": float(np.percentile(latency, 99)),
                      "max": float(latency.max()), "mean": float(latency.mean())}
    else:
        latency_us = {"p50": math.nan, "p99": math.nan, "max": math.nan, "mean": math.nan}
    # Joint states of the window that no command answered (on_state/relay: dropped inputs).
    js_in = data["js_stamp"][(data["js_source"] >= t0_ns) & (data["js_source"] <= t1_ns - int(
        0.05e9))]
    answered = np.isin(js_in, stamps)
    reused = float(np.mean(np.diff(stamps) == 0)) if stamps.size > 1 else math.nan
    result = {
        "achieved_rate_hz": achieved,
        "commands_published": published,
        "commands_lost_at_observer": lost_at_observer,
        **receiver,
        **sender,
        "latency_us": latency_us,
        "latency_matched_fraction": float(np.mean(ok)) if ok.size else math.nan,
        "joint_states_unanswered_fraction": float(1.0 - np.mean(answered)) if answered.size
        else math.nan,
        "commands_reusing_a_sample_fraction": reused,
        "commands_nonzero_fraction": float(np.mean(np.any(data["cmd_u"][in_window] != 0.0,
                                                           axis=1))) if in_window.any()
        else math.nan,
    }
    diagnostics = [json.loads(row) for row in data["diagnostics"].tolist()]
    window_diag = [d for d in diagnostics if t0_ns <= d["received"] <= t1_ns]
    if window_diag:
        result["diagnostics"] = {
            "watchdog": sorted({d.get("watchdog", "?") for d in window_diag}),
            "compute_time_mean_us": float(np.mean([float(d["compute_time_mean_us"])
                                                   for d in window_diag])),
            "compute_time_max_us": float(np.max([float(d["compute_time_max_us"])
                                                 for d in window_diag])),
            "loop_rate_hz": float(np.median([float(d["loop_rate_hz"]) for d in window_diag])),
        }
    return result


# --------------------------------------------------------------------------------------------
# Runs and summary


def _domains() -> Iterator[int]:
    return itertools.cycle(DOMAIN_IDS)


def run(rates: Sequence[float] = RATES, duration: float = 10.0, repeats: int = 3,
        nodes: Sequence[str] = LOOP_NODES, variants: Sequence[Variant] = (Variant(),),
        warmup: float = 1.5, log_dir: Path | None = None, progress=None) -> dict:
    """Every (variant, rate, node) ``repeats`` times; the innermost loops vary fastest, so
    each repeat is one pass over all of them (drifting load hits all alike)."""
    log_root = Path(log_dir or tempfile.mkdtemp(prefix="zmp_bench_loop_"))
    domains = _domains()
    runs: list[dict] = []
    failures: list[dict] = []
    for repeat in range(repeats):
        for rate in rates:
            for variant in variants:
                for node in nodes:
                    spec = RunSpec(node, float(rate), duration, warmup, next(domains), repeat,
                                   variant)
                    try:
                        result = run_once(spec, log_root)
                    except RuntimeError as error:  # recorded, and the other runs go on
                        failures.append({"node": node, "rate_hz": float(rate),
                                         "variant": variant.name, "repeat": repeat,
                                         "error": str(error)})
                        print(f"  run failed: {error}", file=sys.stderr, flush=True)
                        continue
                    runs.append(result)
                    if progress:
                        progress(result)
    return {"runs": runs, "failures": failures, "summary": summarise(runs),
            "log_dir": str(log_root),
            "settings": {"rates_hz": list(rates), "duration_s": duration, "repeats": repeats,
                         "nodes": list(nodes), "warmup_s": warmup,
                         "variants": [{"name": v.name, "parameters": v.parameters,
                                       "env": v.env, "repo": str(v.repo)} for v in variants]}}


def _median(values: list[float]) -> float:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(finite)) if finite else math.nan


def _spread(values: list[float]) -> list[float]:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return [float(min(finite)), float(max(finite))] if finite else [math.nan, math.nan]


def summarise(runs: list[dict]) -> list[dict]:
    """One row per (rate, loop node): medians over repeats, spreads, ratios to the relay."""
    relay = {(r["variant"], r["rate_hz"], r["repeat"]): r for r in runs if r["node"] == "relay"}
    relay_zmp = {(r["variant"], r["rate_hz"], r["repeat"]): r for r in runs
                 if r["node"] == "relay_zmp"}
    rows = []
    variants = list(dict.fromkeys(r["variant"] for r in runs))
    keys = sorted({(r["rate_hz"], r["variant"], r["node"]) for r in runs},
                  key=lambda k: (k[0], variants.index(k[1]), LOOP_NODES.index(k[2])))
    for rate, variant, node in keys:
        group = [r for r in runs
                 if r["rate_hz"] == rate and r["node"] == node and r["variant"] == variant]

        def pick(getter, group=group):
            return [getter(r) for r in group]

        row = {"rate_hz": rate, "variant": variant, "node": node, "repeats": len(group),
               "plant_publish_rate_hz": group[0]["plant_publish_rate_hz"]}
        scalars = {
            "achieved_rate_hz": lambda r: r["achieved_rate_hz"],
            "periods_within_20pct": lambda r: r["periods_within_20pct"],
            "sender_periods_within_20pct": lambda r: r["sender_periods_within_20pct"],
            "cpu_percent": lambda r: r["cpu_percent"],
            "plant_cpu_percent": lambda r: r["plant_cpu_percent"],
            "observer_cpu_percent": lambda r: r["observer_cpu_percent"],
            "commands_lost_at_observer": lambda r: r["commands_lost_at_observer"],
            "joint_states_unanswered_fraction": lambda r: r["joint_states_unanswered_fraction"],
        }
        for name, getter in scalars.items():
            values = pick(getter)
            row[name] = _median(values)
            row[f"{name}_spread"] = _spread(values)
        for block in ("jitter_us", "sender_jitter_us", "latency_us"):
            row[block] = {q: _median(pick(lambda r, b=block, q=q: r[b][q]))
                          for q in ("p50", "p99", "max")}
            row[f"{block}_spread"] = {q: _spread(pick(lambda r, b=block, q=q: r[b][q]))
                                      for q in ("p50", "p99", "max")}
        pairs = [(r, relay.get((variant, rate, r["repeat"]))) for r in group]
        pairs = [(r, b) for r, b in pairs if b is not None]
        if pairs:
            row["relay_latency_us"] = {q: _median([b["latency_us"][q] for _, b in pairs])
                                       for q in ("p50", "p99")}
            row["relay_cpu_percent"] = _median([b["cpu_percent"] for _, b in pairs])
            ratios = {
                "latency_p50_ratio": [r["latency_us"]["p50"] / b["latency_us"]["p50"]
                                      for r, b in pairs],
                "latency_p99_ratio": [r["latency_us"]["p99"] / b["latency_us"]["p99"]
                                      for r, b in pairs],
                "cpu_ratio": [r["cpu_percent"] / b["cpu_percent"] for r, b in pairs],
            }
            for name, values in ratios.items():
                row[name] = _median(values)
                row[f"{name}_spread"] = _spread(values)
        second = [(r, relay_zmp.get((variant, rate, r["repeat"]))) for r in group]
        second = [(r, b) for r, b in second if b is not None]
        if second and node not in RELAYS:
            values = [r["cpu_percent"] / b["cpu_percent"] for r, b in second]
            row["cpu_ratio_to_relay_zmp"] = _median(values)
            row["cpu_ratio_to_relay_zmp_spread"] = _spread(values)
        row["loadavg_1min"] = _spread([r["loadavg_start"][0] for r in group]
                                      + [r["loadavg_end"][0] for r in group])
        rows.append(row)
    return rows


def targets(summary: list[dict], rate_hz: float = TARGET_RATE) -> list[dict]:
    """The issue's targets at ``rate_hz`` for each controller loop mode: met or missed by how
    much (value and limit)."""
    verdicts = []
    for row in summary:
        if row["rate_hz"] != rate_hz or row["node"] in RELAYS:
            continue
        checks = [("periods_within_20pct", row["periods_within_20pct"],
                   TARGETS["periods_within_20pct"], ">="),
                  ("latency_p99_ratio", row.get("latency_p99_ratio", math.nan),
                   TARGETS["latency_p99_ratio"], "<="),
                  ("cpu_ratio", row.get("cpu_ratio", math.nan), TARGETS["cpu_ratio"], "<=")]
        for name, value, limit, sense in checks:
            met = value >= limit if sense == ">=" else value <= limit
            verdicts.append({"variant": row["variant"], "node": row["node"], "target": name,
                             "value": value,
                             "limit": limit, "sense": sense, "met": bool(met)})
    return verdicts


def _f(value: float, fmt: str = ".0f") -> str:
    return "n/a" if value is None or not math.isfinite(value) else format(value, fmt)


def _range(spread: list[float], fmt: str) -> str:
    return f"{_f(spread[0], fmt)}–{_f(spread[1], fmt)}"


def markdown(results: dict) -> str:
    s = results["settings"]
    variants = ", ".join(f"`{v['name']}` {v['parameters'] or ''}{v['env'] or ''}".strip()
                         for v in s["variants"])
    lines = [f"Loop over DDS: {s['repeats']} repeat(s) × {s['duration_s']:g} s per rate and node; "
             f"variants {variants}; medians [min–max over repeats]. Periods and jitter at the "
             f"receiver (DDS receive time); sender = the writer's source time.", "",
             "| rate | variant | node | achieved Hz | periods ±20 % (receiver) | sender ±20 % | "
             "jitter p50/p99/max µs | latency p50/p99 µs | latency ratio p50/p99 | CPU % | "
             "CPU ratio |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in results["summary"]:
        j, lat = row["jitter_us"], row["latency_us"]
        ratio = "1 (floor)" if row["node"] == "relay" else (
            f"{_f(row.get('latency_p50_ratio'), '.2f')} / {_f(row.get('latency_p99_ratio'), '.2f')}"
            f" [{_range(row['latency_p99_ratio_spread'], '.2f')}]")
        cpu_ratio = "1 (floor)" if row["node"] == "relay" else (
            f"{_f(row.get('cpu_ratio'), '.2f')} [{_range(row['cpu_ratio_spread'], '.2f')}]")
        if "cpu_ratio_to_relay_zmp" in row:
            cpu_ratio += f"; {_f(row['cpu_ratio_to_relay_zmp'], '.2f')} to relay_zmp"
        lines.append(
            f"| {row['rate_hz']:g} Hz | {row['variant']} | {row['node']} | "
            f"{_f(row['achieved_rate_hz'], '.1f')} | "
            f"{_f(100 * row['periods_within_20pct'], '.2f')} % "
            f"[{_range([100 * x for x in row['periods_within_20pct_spread']], '.2f')}] | "
            f"{_f(100 * row['sender_periods_within_20pct'], '.2f')} % | "
            f"{_f(j['p50'])} / {_f(j['p99'])} / {_f(j['max'])} | "
            f"{_f(lat['p50'])} / {_f(lat['p99'])} | {ratio} | "
            f"{_f(row['cpu_percent'], '.1f')} [{_range(row['cpu_percent_spread'], '.1f')}] | "
            f"{cpu_ratio} |")
    for failure in results.get("failures", []):
        lines.append(f"\nFAILED RUN {failure['variant']} {failure['node']} "
                     f"{failure['rate_hz']:g} Hz repeat {failure['repeat']}: "
                     f"{failure['error'][:300]}")
    verdicts = targets(results["summary"])
    if verdicts:
        lines += ["", f"Targets at {TARGET_RATE:g} Hz:", ""]
        for v in verdicts:
            word = "met" if v["met"] else "MISSED"
            value = (f"{100 * v['value']:.2f} %" if v["target"] == "periods_within_20pct"
                     else f"{v['value']:.2f}")
            limit = (f"{100 * v['limit']:.1f} %" if v["target"] == "periods_within_20pct"
                     else f"{v['limit']:.1f}")
            lines.append(f"- {v['variant']} {v['node']}: {v['target']} = {value} "
                         f"({v['sense']} {limit}): {word}")
    return "\n".join(lines)


def machine() -> dict:
    from importlib import metadata

    def version(name: str) -> str:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return "unknown"

    cpu = "unknown"
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "rclpy": version("ros-rclpy"), "fastdds": version("ros-fastrtps"),
            "rmw_fastrtps_cpp": version("ros-rmw-fastrtps-cpp"), "kernel": platform.release(),
            "loadavg": loadavg()}


def parse_variant(text: str) -> Variant:
    """``name`` or ``name:param=value,param=value`` (values as YAML scalars)."""
    import yaml

    name, _, assignments = text.partition(":")
    parameters = {}
    for item in filter(None, assignments.split(",")):
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise argparse.ArgumentTypeError(f"variant '{text}': expected PARAM=VALUE, got "
                                             f"'{item}'")
        parameters[key.strip()] = yaml.safe_load(value)
    return Variant(name.strip() or "default", parameters)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rates", type=float, nargs="+", default=list(RATES),
                        help="control rates [Hz] (default: %(default)s)")
    parser.add_argument("--duration", type=float, default=10.0,
                        help="measured seconds per rate and node (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="repeats of each (rate, node), interleaved (default: %(default)s)")
    parser.add_argument("--nodes", nargs="+", default=list(LOOP_NODES), choices=LOOP_NODES,
                        help="loop nodes: the relay floor and the controller's loop modes")
    parser.add_argument("--variant", dest="variants", action="append", type=parse_variant,
                        metavar="NAME[:PARAM=VALUE,...]",
                        help="a configuration of every node (repeatable), e.g. "
                             "'events:executor=events'; default: the package defaults")
    parser.add_argument("--log-dir", type=Path, help="keep process logs and raw data here")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.loop",
                                     description=__doc__.splitlines()[0])
    add_arguments(parser)
    parser.add_argument("--quick", action="store_true", help="1 repeat of 3 s at 1 kHz")
    parser.add_argument("--json", metavar="FILE", help="write the figures to this file")
    args = parser.parse_args(argv)
    if args.quick:
        args.rates, args.duration, args.repeats = [TARGET_RATE], 3.0, 1

    def progress(r):
        print(f"  {r['rate_hz']:g} Hz {r['variant']} {r['node']:8s} rep {r['repeat']}: "
              f"{r['achieved_rate_hz']:.1f} Hz, ±20 % {100 * r['periods_within_20pct']:.2f} %, "
              f"latency p50/p99 {r['latency_us']['p50']:.0f}/{r['latency_us']['p99']:.0f} µs, "
              f"CPU {r['cpu_percent']:.1f} %, load {r['loadavg_start'][0]:.2f}",
              file=sys.stderr, flush=True)

    results = run(args.rates, args.duration, args.repeats, args.nodes,
                  args.variants or [Variant()], log_dir=args.log_dir, progress=progress)
    results["machine"] = machine()
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
