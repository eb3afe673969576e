"""Plant and controller in two network namespaces joined by a veth pair (10.231.0.1/.2/24, only
inside those namespaces), DDS discovery over the veth (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET:
multicast on the veth, which is all a namespace has besides its loopback).

Faults on the link:
* loss: iptables ``-m statistic --mode random --probability p -j DROP`` on INPUT of each side's
  veth (INPUT, not OUTPUT: a DROP in OUTPUT makes the sender's sendto() fail with EPERM);
  every packet is dropped independently: DDS data, heartbeats and discovery alike;
* delay: the kernel here has no netem, so a relay node
  (test/reliability/reliability_relay.py) in the plant's namespace holds every joint state,
  ZMP and command for ``delay`` seconds (the loop
  sees twice that, plus the transport's own);
* partition: ``ip link set dev <veth> down`` in one namespace.

Every run steps the reference only once the loop is closed (see :func:`run_loop`).

Run as a script (as root) for the delay/loss sweep reported in docs/safety.md, one JSON line
per run (settled error, ZMP range, time outside support_interval, start-up time, latency):
    python test/reliability/reliability_netns.py --sweep [--repeat 2] [--cases 0.02:0.4,...]
        [--log-dir DIR]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(REPO))

from zmp_balance.tooling.processes import NodeProcess  # noqa: E402

CONFIG = REPO / "config" / "zmp_balance.yaml"
PLANT_UPSTREAM = ("-r", "joint_states:=upstream/joint_states",
                  "-r", "zmp/measured:=upstream/zmp/measured",
                  "-r", "joint_acceleration_command:=upstream/joint_acceleration_command")


class NetnsUnavailableError(RuntimeError):
    """What this machine lacks for the namespace tests, in one line that says how to get it."""


_HOW_TO_GET = {
    "ip": "iproute2",
    "iptables": "iptables",
}


def missing_requirement(*, loss: bool = False) -> str | None:
    """None when this process can build the namespaces (and, with ``loss``, drop packets);
    else one line naming what is missing and how to get it."""
    if os.geteuid() != 0:
        return ("network namespaces need root: run `sudo bash scripts/test.sh` (CI runs as "
                "root)")
    for tool in ("ip", "iptables") if loss else ("ip",):
        if shutil.which(tool) is None:
            package = _HOW_TO_GET[tool]
            return (f"'{tool}' is not installed: `apt-get install {package}` (scripts/test.sh "
                    f"installs it when run as root)")
    return None


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], check=check, capture_output=True, text=True)


@dataclass
class NetnsPair:
    """Two namespaces ``<prefix>_a`` (plant side, 10.231.0.1) and ``<prefix>_b`` (controller
    side, 10.231.0.2) joined by veth ``<tag>a`` / ``<tag>b``. Use as a context manager."""

    prefix: str
    tag: str
    _rx_baseline: dict | None = None

    @property
    def a(self) -> str:
        return f"{self.prefix}_a"

    @property
    def b(self) -> str:
        return f"{self.prefix}_b"

    @property
    def veth_a(self) -> str:
        return f"{self.tag}a"

    @property
    def veth_b(self) -> str:
        return f"{self.tag}b"

    @classmethod
    def create(cls, prefix: str | None = None) -> NetnsPair:
        missing = missing_requirement()
        if missing is not None:
            raise NetnsUnavailableError(missing)
        pid = os.getpid()
        pair = cls(prefix or f"zmpb_{pid}", f"zb{pid % 10**7}")
        pair.destroy()  # leftovers of a crashed run with the same pid
        try:
            _ip("netns", "add", pair.a)
            _ip("netns", "add", pair.b)
            _ip("link", "add", pair.veth_a, "type", "veth", "peer", "name", pair.veth_b)
            for ns, dev, address in ((pair.a, pair.veth_a, "10.231.0.1/24"),
                                     (pair.b, pair.veth_b, "10.231.0.2/24")):
                _ip("link", "set", dev, "netns", ns)
                _ip("-n", ns, "addr", "add", address, "dev", dev)
                _ip("-n", ns, "link", "set", "lo", "up")
                _ip("-n", ns, "link", "set", dev, "up")
        except subprocess.CalledProcessError as error:
            pair.destroy()
            raise NetnsUnavailableError(f"could not build the namespaces: {error.stderr.strip()}"
                                   ) from None
        return pair

    def destroy(self) -> None:
        for ns in (self.a, self.b):
            _ip("netns", "del", ns, check=False)
        _ip("link", "del", self.veth_a, check=False)  # if it never reached a namespace

    def __enter__(self) -> NetnsPair:
        return self

    def __exit__(self, *exc) -> None:
        self.destroy()

    # -- link faults -----------------------------------------------------------------------

    def set_loss(self, probability: float) -> None:
        """Drop each packet arriving on either veth with ``probability`` (0 removes it)."""
        missing = missing_requirement(loss=probability > 0.0)
        if missing is not None:
            raise NetnsUnavailableError(missing)
        self._rx_baseline = self._rx_packets()
        for ns, dev in ((self.a, self.veth_a), (self.b, self.veth_b)):
            if shutil.which("iptables") is not None:
                subprocess.run(["ip", "netns", "exec", ns, "iptables", "-F", "INPUT"],
                               check=True, capture_output=True)
            if probability > 0.0:
                subprocess.run(["ip", "netns", "exec", ns, "iptables", "-A", "INPUT", "-i", dev,
                                "-m", "statistic", "--mode", "random", "--probability",
                                f"{probability:.4f}", "-j", "DROP"], check=True,
                               capture_output=True)

    def _rx_packets(self) -> dict[str, int]:
        return {side: int(subprocess.run(["ip", "netns", "exec", ns, "cat",
                                          f"/sys/class/net/{dev}/statistics/rx_packets"],
                                         check=True, capture_output=True, text=True).stdout)
                for side, ns, dev in (("a", self.a, self.veth_a), ("b", self.b, self.veth_b))}

    def loss_counters(self) -> dict[str, tuple[int, int]]:
        """{side: (packets received on the veth since set_loss, packets the rule dropped)}."""
        counters = {}
        now = self._rx_packets()
        base = self._rx_baseline or dict.fromkeys(now, 0)
        for side, ns in (("a", self.a), ("b", self.b)):
            rx = now[side] - base[side]
            listing = subprocess.run(["ip", "netns", "exec", ns, "iptables", "-L", "INPUT",
                                      "-v", "-x", "-n"], capture_output=True, text=True).stdout
            dropped = sum(int(line.split()[0]) for line in listing.splitlines()
                          if "DROP" in line)
            counters[side] = (rx, dropped)
        return counters

    def set_link(self, up: bool) -> None:
        _ip("-n", self.b, "link", "set", self.veth_b, "up" if up else "down")

    # -- processes -------------------------------------------------------------------------

    def environment(self, domain_id: int) -> dict[str, str]:
        env = dict(os.environ)
        env.update({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": str(domain_id),
                    "RMW_IMPLEMENTATION": env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"),
                    "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0",
                    "PYTHONPATH": str(REPO) + os.pathsep + env.get("PYTHONPATH", "")})
        env.pop("ROS_STATIC_PEERS", None)
        return env

    def start(self, ns: str, name: str, module_or_script: str, ros_args: list[str],
              domain_id: int, log_dir: Path, options: tuple[str, ...] = ()) -> NodeProcess:
        """``python -m module`` (or ``python script.py options``) inside ``ns``; NodeProcess
        appends ``--ros-args ros_args``."""
        target = (["-m", module_or_script] if not module_or_script.endswith(".py")
                  else [module_or_script])
        command = ["ip", "netns", "exec", ns, sys.executable, *target, *options]
        process = NodeProcess(name, ros_args, self.environment(domain_id), log_dir / name,
                              executable=command)
        return process.start()


# -- one run of the loop across the namespaces --------------------------------------------------


PLANT_FOLLOWING = "joint_acceleration_command arriving: following it"
"""The plant simulator's log line when commands start reaching it."""


@dataclass
class LoopRun:
    record: dict
    relay_stats: dict | None
    loss: dict[str, tuple[int, int]]
    processes: list[NodeProcess]
    came_up: dict[str, float]
    """s from the probe's start until it saw commands and ZMP (``loop_seen``), until the plant
    followed the commands (``plant_following``), until the reference went out (``step``)."""


def run_loop(pair: NetnsPair, log_dir: Path, domain_id: int, *, duration: float,
             reference: float, delay: float = 0.0, loss: float = 0.0, rate_hz: float = 250.0,
             partition: tuple[float, float] | None = None,
             controller_parameters: dict[str, object] | None = None,
             push: tuple[float, float] | None = None, push_after: float = 2.0) -> LoopRun:
    """Plant (+ relay) in namespace a, controller and probe in b. Once the loop is closed
    (the probe sees commands and ZMP samples, and the plant logs that it follows the
    commands) the probe publishes ``reference`` and records for ``duration`` s.
    ``partition`` = (start, length) s after the reference: the veth goes down for that long;
    ``record["link"]`` then has when it was asked to go down (``down_requested``), when it was
    down for sure (``down``) and when it was asked to come up (``up_requested``), in the
    probe's time base.
    ``controller_parameters``: controller parameters on top of the config (e.g.
    ``{"balance_mode": "mpc", "mpc": {"time_budget": 1.0}}``, written as YAML flow).
    ``push``: a joint velocity impulse [rad/s] published on ``push`` ``push_after`` s after the
    reference by test/reliability/reliability_pusher.py in namespace a (next to the plant, off
    the faulty link); ``record["link"]["push_sent"]`` says when.
    Every process is stopped before returning; times in the record are s since the probe
    started.

    Why wait for the plant: under packet loss each pair of endpoints matches on its own, seconds
    apart. The controller goes active once its inputs arrive; if the step went out before the
    relay's command subscription had matched, the controller integrated the error against a
    plant that did not move, and the first command to get through was at its limit (ZMP
    −0.43 m, off the heel)."""
    log_dir.mkdir(parents=True, exist_ok=True)
    plant_params = log_dir / "plant.yaml"
    plant_params.write_text(f"/**/plant_simulator:\n  ros__parameters:\n"
                            f"    publish_rate_hz: {rate_hz}\n")
    ctrl_params = log_dir / "controller.yaml"
    extra = "".join(f"    {key}: {json.dumps(value)}\n"
                    for key, value in (controller_parameters or {}).items())
    ctrl_params.write_text(f"/**/controller:\n  ros__parameters:\n"
                           f"    control_rate_hz: {rate_hz}\n    diagnostics_rate_hz: 10.0\n"
                           + extra)
    out = log_dir / "probe.json"
    processes: list[NodeProcess] = []
    came_up: dict[str, float] = {}
    link_events: dict[str, float] = {}
    pair.set_loss(loss)
    try:
        plant_args = ["--params-file", str(CONFIG), "--params-file", str(plant_params)]
        if delay > 0.0:
            plant_args += list(PLANT_UPSTREAM)
            processes.append(pair.start(pair.a, "relay", str(HERE / "reliability_relay.py"),
                                        [], domain_id, log_dir, ("--delay", f"{delay}")))
        processes.append(pair.start(pair.a, "plant_simulator",
                                    "zmp_balance.nodes.plant_simulator", plant_args,
                                    domain_id, log_dir))
        processes.append(pair.start(pair.b, "controller", "zmp_balance.nodes.controller",
                                    ["--params-file", str(CONFIG), "--params-file",
                                     str(ctrl_params)], domain_id, log_dir))
        push_go = log_dir / "push.go"
        if push is not None:
            processes.append(pair.start(pair.a, "pusher", str(HERE / "reliability_pusher.py"),
                                        [], domain_id, log_dir,
                                        (f"--impulse={push[0]!r},{push[1]!r}", "--go",
                                         str(push_go))))
        go = Path(str(out) + ".go")
        probe = pair.start(pair.b, "probe", str(HERE / "reliability_probe.py"), [], domain_id,
                           log_dir, ("--out", str(out), "--duration", f"{duration}",
                                     "--reference", f"{reference}", "--go", str(go)))
        processes.append(probe)
        probe_started = time.monotonic()
        plant = next(p for p in processes if p.node == "plant_simulator")
        _wait_until(lambda: Path(str(out) + ".ready").exists(), processes, 60.0,
                    "the probe saw no commands and ZMP samples")
        came_up["loop_seen"] = time.monotonic() - probe_started
        _wait_until(lambda: PLANT_FOLLOWING in plant.stderr, processes, 60.0,
                    "no command reached the plant")
        came_up["plant_following"] = time.monotonic() - probe_started
        _sleep_until(time.monotonic() + SETTLE, processes)
        go.write_text("go\n")
        _wait_until(lambda: Path(str(out) + ".stepped").exists(), processes, 10.0,
                    "the probe did not step the reference")
        began = time.monotonic()  # ~ when the reference went out (the partition is timed
        # from it; the probe polls the go file at 10 Hz, and the test's windows start at the
        # probe's reference_sent)
        came_up["step"] = began - probe_started
        if push is not None:
            _sleep_until(began + push_after, processes, allow_exit=("pusher",))
            push_go.write_text("go\n")
            _wait_until(lambda: Path(str(push_go) + ".sent").exists(), processes, 10.0,
                        "the pusher did not publish the push", allow_exit=("pusher",))
            link_events["push_sent"] = float(Path(str(push_go) + ".sent").read_text())
        if partition is not None:
            start, length = partition
            _sleep_until(began + start, processes)
            link_events["down_requested"] = time.monotonic()
            pair.set_link(False)
            link_events["down"] = time.monotonic()  # after `ip` returned: the link is down
            _sleep_until(began + start + length, processes)
            link_events["up_requested"] = time.monotonic()  # before: it may come up earlier
            pair.set_link(True)
        assert probe.process is not None
        probe.process.wait(timeout=duration + 60.0)
    finally:
        stats = None
        for process in reversed(processes):
            if process.process is not None:
                process.stop(timeout=10.0)
        for process in processes:
            if process.node == "relay":
                lines = [ln for ln in process.stdout.splitlines() if ln.startswith("{")]
                stats = json.loads(lines[-1]) if lines else None
        counters = pair.loss_counters() if loss > 0.0 else {}
        pair.set_loss(0.0)
    record = json.loads(out.read_text()) if out.is_file() else {}
    if "monotonic_start" in record:  # the probe's time base (both use CLOCK_MONOTONIC)
        record["link"] = {k: v - record["monotonic_start"] for k, v in link_events.items()}
    return LoopRun(record, stats, counters, processes, came_up)


SETTLE = 0.5
"""s between the plant following the commands and the step: the loop runs closed first."""


def _wait_until(condition, processes: list[NodeProcess], timeout: float, what: str,
                allow_exit: tuple[str, ...] = ()) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise RuntimeError(f"the loop did not come up within {timeout:g} s: {what}")
        _sleep_until(time.monotonic() + 0.05, processes, allow_exit)


def _sleep_until(deadline: float, processes: list[NodeProcess],
                 allow_exit: tuple[str, ...] = ()) -> None:
    """Sleep, raising if a process (other than those of ``allow_exit``) exited early."""
    while time.monotonic() < deadline:
        for process in processes:
            if not process.running and process.node not in allow_exit:
                raise RuntimeError(f"{process.node} exited early ({process.process.returncode}):"
                                   f" {process.stderr[-500:]}")
        time.sleep(0.05)


def tracking_error(record: dict, reference: float, start: float, end: float) -> float:
    """Largest |ZMP − reference| between ``start`` and ``end`` s after the reference went out."""
    sent = record.get("reference_sent")
    if sent is None:
        return float("inf")
    window = [x for t, x in record["zmp"] if sent + start <= t <= sent + end]
    if len(window) < 20:  # too few samples to say anything
        return float("inf")
    return max(abs(x - reference) for x in window)


SUPPORT_INTERVAL = (-0.05, 0.2)
"""support_interval of config/zmp_balance.yaml [m]: a ZMP outside it means the foot tips."""

DEFAULT_CASES = "0:0,0.02:0,0.06:0,0.07:0,0.1:0,0:0.4,0:0.55,0:0.7,0.02:0.2,0.02:0.4,0.06:0.4"


def excursion(record: dict, reference: float, start: float, end: float,
              support: tuple[float, float] = SUPPORT_INTERVAL) -> dict:
    """Between ``start`` and ``end`` s after the reference went out: the largest |ZMP −
    reference| (m; at least the step itself), the ZMP's range (m) and the time it spent
    outside ``support`` (s; each sample stands for the time to the next one). Infinite (no
    range) with fewer than 20 samples: nothing can be said."""
    sent = record.get("reference_sent")
    samples = [(t, x) for t, x in record.get("zmp", []) if sent is not None
               and sent + start <= t <= sent + end]
    if len(samples) < 20:
        return {"samples": len(samples), "max_error_m": math.inf, "zmp_range_m": None,
                "outside_support_s": math.inf}
    outside = sum(t1 - t0 for (t0, x), (t1, _) in itertools.pairwise(samples)
                  if not support[0] <= x <= support[1])
    xs = [x for _, x in samples]
    return {"samples": len(samples),
            "max_error_m": max(abs(x - reference) for x in xs),
            "zmp_range_m": (min(xs), max(xs)),
            "outside_support_s": outside}


def _percentile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def sweep_row(run: LoopRun, delay: float, loss: float, reference: float) -> dict:
    """One line of the sweep: what the link did and what the loop did across it."""
    settled = tracking_error(run.record, reference, 6.0, 7.0)
    path = excursion(run.record, reference, 0.0, 7.0)
    sent = run.record.get("reference_sent", math.inf)
    ages = [age for t, age in run.record.get("command_age", []) if t >= sent]
    diagnostics = run.record.get("diagnostics", [])
    last = diagnostics[-1][1] if diagnostics else {}
    modes = [v.get("watchdog") for t, v in diagnostics if t >= sent]
    return {
        "delay_each_way_ms": delay * 1e3, "loss": loss,
        "measured_loss": {side: round(d / rx, 3) if rx else None
                          for side, (rx, d) in run.loss.items()},
        "relay_delay_mean_ms": ({k: round(v["delay_mean_ms"] or 0.0, 2)
                                 for k, v in run.relay_stats.items()}
                                if run.relay_stats else None),
        "came_up_s": {k: round(v, 2) for k, v in run.came_up.items()},
        "command_age_ms": {"median": _ms(_percentile(ages, 0.5)),
                           "p99": _ms(_percentile(ages, 0.99)),
                           "max": _ms(max(ages) if ages else None)},
        "zmp_samples": path["samples"],
        "error_6_to_7s_m": round(settled, 5),
        "max_error_m": round(path["max_error_m"], 4),
        "zmp_range_m": ([round(x, 4) for x in path["zmp_range_m"]]
                        if path["zmp_range_m"] else None),
        "outside_support_s": round(path["outside_support_s"], 3),
        "safe_mode_entries": int(last.get("safe_mode_entries", -1)),
        "not_active_diagnostics": sum(m != "active" for m in modes),
        "tracked": bool(settled < 0.05 * reference and path["outside_support_s"] == 0.0),
    }


def _ms(seconds: float | None) -> float | None:
    return None if seconds is None else round(seconds * 1e3, 1)


def _sweep(chosen: str, log_dir: Path | None, repeat: int) -> int:
    reference = 0.1
    cases = [tuple(float(x) for x in case.split(":")) for case in chosen.split(",")]
    with NetnsPair.create() as pair, tempfile.TemporaryDirectory() as tmp:
        base = log_dir or Path(tmp)
        k = 0
        for delay, loss in cases:
            for _ in range(repeat):
                k += 1
                try:
                    run = run_loop(pair, base / f"{k:02d}", 69, duration=9.0,
                                   reference=reference, delay=delay, loss=loss)
                except RuntimeError as error:  # e.g. discovery never completed over the link
                    print(json.dumps({"delay_each_way_ms": delay * 1e3, "loss": loss,
                                      "tracked": False, "error": str(error)}), flush=True)
                    continue
                print(json.dumps(sweep_row(run, delay, loss, reference)), flush=True)
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", action="store_true")
    parser.add_argument("--cases", default=DEFAULT_CASES,
                        help="delay_s:loss,... each way (default: the documented sweep)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per case")
    parser.add_argument("--log-dir", type=Path, help="keep each run's logs and probe.json")
    arguments = parser.parse_args()
    if arguments.sweep:
        raise SystemExit(_sweep(arguments.cases, arguments.log_dir, arguments.repeat))
