"""Speed of the support MPC (zmp_balance.control.mpc.SupportMpc) against the control period.

Run: ``python -m benchmarks.mpc [--json FILE]`` from the repository root.

**One plane.** For each control rate (200, 500, 1000 Hz) the MPC runs closed loop on the
tipping point-mass plant through the pushes that keep its constraints busiest (hip pushes of
+30 and −12 N·s, and the reference 0.3 m beyond the foot), and every QP solve (DAQP, warm: the
working set of the period before) and every whole ``step`` (prediction check, QP, command) is
timed. Figures are p50 / p99 / max in µs and p99 as a fraction of the period T, both as the
thread's CPU time and as wall time; the target is p99 of the solve below a quarter of the
period at 500 Hz.

**Two planes** (500 Hz): the same sagittal cases, each with a lateral one at the same time
(hip pushes of +6 / −6 N·s in the lateral model's p = −y, i.e. towards −y / +y, and the
reference y = −0.1 m beyond the 10 cm wide foot), on a tipping plant per plane, once with the
foot's rectangle (one QP per plane) and once with the foot as a support polygon whose toe
corners are cut by 3 cm (:data:`POLYGON`, 6 edges: one joint QP). Here the figure is the QP
time of a period (both planes' solves with the rectangle, the joint solve with the polygon) and
the whole ``step_planes``; each also as a ratio to the one-plane MPC's at 500 Hz measured in
the same run (the baseline: the machine's speed and load cancel), p50 to p50 and p99 to p99.

Then the first QPs recorded at 500 Hz (one plane) are replayed through OSQP and ProxQP
(dense), warm-started the same way, for the choice of solver: CPU time per solve, failures (not
solved within 4000 iterations at eps 1e-6), and the largest difference of the first correction
c_0 from DAQP's. OSQP and ProxQP are optional (``pip install osqp proxsuite``); only DAQP is a
requirement. ``--replay 0`` skips the replay.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from zmp_balance.analysis.support import (
    JOINT_BOUNDS,
    clamp_reference,
    make_controller,
    plant_config,
    run_closed_loop,
)
from zmp_balance.config import controller_config
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.model import LATERAL, SAGITTAL, hip_push_velocity
from zmp_balance.control.mpc import MpcPlane, QpSolver, daqp_solver, support_mpc
from zmp_balance.plants.plant import make_plant

RATES = (200.0, 500.0, 1000.0)
CASES = (("push +30 N*s", 30.0, 0.0), ("push -12 N*s", -12.0, 0.0), ("reference 0.3 m", None, 0.3))
PLANES_RATE = 500.0
LATERAL_CASES = ((6.0, 0.0), (-6.0, 0.0), (None, 0.1))
"""Per sagittal case: the lateral hip push [N·s] in p = −y (None: none) and reference p [m]."""
POLYGON = ((-0.05, -0.05), (0.17, -0.05), (0.2, -0.02), (0.2, 0.02), (0.17, 0.05),
           (-0.05, 0.05))
"""The default foot [−0.05, 0.2] × [−0.05, 0.05] m with its toe corners cut by 3 cm (x, y)."""


class Recording(QpSolver):
    """Wraps a solver, timing each call (wall and the thread's CPU time, tagged with the
    period ``tick[0]``) and keeping the bounds for a replay."""

    def __init__(self, inner: QpSolver, tick: list[int] | None = None) -> None:
        self.inner = inner
        self.tick = tick if tick is not None else [0]
        self.bounds: list[tuple[np.ndarray, np.ndarray]] = []
        self.solutions: list[np.ndarray] = []
        self.wall: list[float] = []
        self.cpu: list[float] = []
        self.periods: list[int] = []

    def setup(self, h, f, a):
        self.problem = (h, f, a)
        self.inner.setup(h, f, a)

    def prepare(self, blower, bupper):
        self.inner.prepare(blower, bupper)

    def solve(self, blower, bupper):
        start, cpu = time.perf_counter(), time.thread_time()
        w, ok = self.inner.solve(blower, bupper)
        self.cpu.append(time.thread_time() - cpu)
        self.wall.append(time.perf_counter() - start)
        self.periods.append(self.tick[0])
        self.bounds.append((blower.copy(), bupper.copy()))
        self.solutions.append(np.array(w))
        return w, ok


def _stats(seconds: list[float], period: float) -> dict[str, float]:
    if not seconds:
        return {"n": 0}
    t = np.asarray(seconds) * 1e6
    return {"n": int(t.size), "p50_us": float(np.percentile(t, 50)),
            "p99_us": float(np.percentile(t, 99)), "max_us": float(t.max()),
            "p99_over_period": float(np.percentile(t, 99) / (period * 1e6))}


def _row(label: str, what: str, s: dict, extra: str = "") -> str:
    if not s.get("n"):
        return f"{label:>6} {what:>11} |  (no QP)"
    return (f"{label:>6} {what:>11} | {s['p50_us']:9.1f} {s['p99_us']:9.1f} {s['max_us']:9.1f} "
            f"{s['p99_over_period']:6.3f} | {s['n']:5d} {extra}")


def run_rate(rate: float, duration: float = 3.0) -> tuple[dict, Recording | None]:
    config = plant_config(**{"point_mass.tipping": True})
    design = two_mass_servo_design(config.sagittal.robot, rate_hz=rate)
    solve_times: list[float] = []  # CPU time of the thread (time.thread_time)
    solve_wall: list[float] = []
    step_times: list[float] = []
    step_cpu: list[float] = []
    recording = None
    fallbacks = 0
    for _name, impulse, value in CASES:
        solver = Recording(daqp_solver())
        controller = make_controller("mpc", design, config, solver=solver,
                                     clock=time.thread_time)
        inner_step = controller.step

        def timed(*args, _inner=inner_step, **kwargs):
            start, cpu = time.perf_counter(), time.thread_time()
            out = _inner(*args, **kwargs)
            step_times.append(time.perf_counter() - start)
            step_cpu.append(time.thread_time() - cpu)
            return out

        controller.step = timed
        run_closed_loop(controller, make_plant(config), lambda _t, v=value: v, duration,
                        rate, push=impulse)
        solve_times += controller.counters.solve_times
        solve_wall += solver.wall
        fallbacks += controller.counters.fallbacks
        if recording is None:
            recording = solver
    period = 1.0 / rate
    return {"rate_hz": rate, "period_us": period * 1e6, "solve_cpu": _stats(solve_times, period),
            "solve_wall": _stats(solve_wall, period), "step_cpu": _stats(step_cpu, period),
            "step_wall": _stats(step_times, period), "fallbacks": fallbacks}, recording


def run_planes(polygon: bool, rate: float = PLANES_RATE, duration: float = 3.0) -> dict:
    """Both planes closed loop (module docstring): per-period QP time and ``step_planes``."""
    config = plant_config(planes=[SAGITTAL, LATERAL], **{"point_mass.tipping": True})
    options = controller_config({}).mpc
    specs = [MpcPlane(two_mass_servo_design(c.robot, rate_hz=rate), c.acceleration_limits,
                      c.support_interval, JOINT_BOUNDS, c.robot, "xy"[c.axis], c.sign)
             for c in config.planes]
    qp_cpu: list[float] = []
    qp_wall: list[float] = []
    step_cpu: list[float] = []
    step_wall: list[float] = []
    fallbacks = qps = 0
    dt = 1.0 / rate
    periods = round(duration * rate)
    for (_name, impulse, value), (lat_impulse, lat_value) in zip(CASES, LATERAL_CASES,
                                                                   strict=True):
        tick = [0]
        solvers = [Recording(daqp_solver(), tick) for _ in range(1 if polygon else 2)]
        mpc = support_mpc(specs, POLYGON if polygon else None, zmp_margin=options.zmp_margin,
                          horizon=options.horizon, blocks=options.blocks,
                          slack_weight=options.slack_weight, time_budget=None,
                          solver=solvers, clock=time.thread_time)
        plant = make_plant(config)
        every = round(config.physics_rate_hz / rate)
        pushes = [impulse, lat_impulse]
        values = [value, lat_value]
        for k in range(periods):
            tick[0] = k
            now = k * dt
            if k == round(0.5 * rate):
                for index, (plane, push) in enumerate(zip(config.planes, pushes, strict=True)):
                    if push is not None:
                        plant.push_joints(index, hip_push_velocity(plane.robot, push))
            s = plant.sample()
            refs = [clamp_reference(v, plane.support_interval, 0.01)
                    for plane, v in zip(config.planes, values, strict=True)]
            start, cpu = time.perf_counter(), time.thread_time()
            outs = mpc.step_planes([(*s.positions[j:j + 2], *s.velocities[j:j + 2])
                                    for j in (0, 2)],
                                   [plane.sign * s.zmp[plane.axis] for plane in config.planes],
                                   refs, dt if k else 0.0)
            step_cpu.append(time.thread_time() - cpu)
            step_wall.append(time.perf_counter() - start)
            plant.command([u for out in outs for u in (out.u1, out.u2)], now)
            for _ in range(every):
                plant.step()
        for times, out in ((qp_cpu, "cpu"), (qp_wall, "wall")):
            per_period: dict[int, float] = {}
            for solver in solvers:
                for k, t in zip(solver.periods, getattr(solver, out), strict=True):
                    per_period[k] = per_period.get(k, 0.0) + t
            times += per_period.values()
        qps += sum(len(s.wall) for s in solvers)
        fallbacks += sum(p.counters.fallbacks for p in mpc.planes)
    period = 1.0 / rate
    row = {"constraint": "polygon" if polygon else "rectangle", "rate_hz": rate,
           "qp_cpu": _stats(qp_cpu, period), "qp_wall": _stats(qp_wall, period),
           "step_cpu": _stats(step_cpu, period), "step_wall": _stats(step_wall, period),
           "qps": qps, "fallbacks": fallbacks}
    if polygon:
        row["qp_shape"] = list(mpc.polygon_qp.a.shape)
    return row


class _Osqp(QpSolver):
    def setup(self, h, f, a):
        import osqp
        import scipy.sparse as sp

        self._solver = osqp.OSQP()
        f = np.zeros(h.shape[0]) if f is None else f
        self._args = (sp.csc_matrix(np.triu(h)), f, sp.csc_matrix(a))
        self._ready = False

    def solve(self, blower, bupper):
        lo = np.where(blower <= -1e29, -np.inf, blower)
        hi = np.where(bupper >= 1e29, np.inf, bupper)
        if not self._ready:
            p, q, a = self._args
            self._solver.setup(P=p, q=q, A=a, l=lo, u=hi, verbose=False, eps_abs=1e-6,
                               eps_rel=1e-6, polishing=True, max_iter=4000)
            self._ready = True
        else:
            self._solver.update(l=lo, u=hi)
        result = self._solver.solve()
        return np.asarray(result.x), result.info.status_val == 1


class _ProxQp(QpSolver):
    def setup(self, h, f, a):
        from proxsuite import proxqp

        n, m = h.shape[0], a.shape[0]
        self._qp = proxqp.dense.QP(n, 0, m)
        self._qp.settings.eps_abs = 1e-6
        self._qp.settings.max_iter = 4000
        self._args = (h, np.zeros(n) if f is None else f, a)
        self._ready = False

    def solve(self, blower, bupper):
        from proxsuite import proxqp

        lo = np.where(blower <= -1e29, -np.inf, blower)
        hi = np.where(bupper >= 1e29, np.inf, bupper)
        if not self._ready:
            h, f, a = self._args
            self._qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._qp.init(h, f, None, None, a, lo, hi)
            self._ready = True
        else:
            self._qp.update(l=lo, u=hi)
        self._qp.solve()
        ok = self._qp.results.info.status == proxqp.QPSolverOutput.PROXQP_SOLVED
        return np.asarray(self._qp.results.x), ok


def replay(recording: Recording, make: type[QpSolver], count: int) -> dict[str, float]:
    solver = make()
    solver.setup(*recording.problem)
    times, failures, worst = [], 0, 0.0
    pairs = list(zip(recording.bounds, recording.solutions, strict=True))[:count]
    for (blower, bupper), reference in pairs:
        start = time.thread_time()
        w, ok = solver.solve(blower, bupper)
        times.append(time.thread_time() - start)
        if not ok or not np.all(np.isfinite(w)):
            failures += 1
            continue
        worst = max(worst, float(np.max(np.abs(w[:2] - reference[:2]))))
    stats = _stats(times, 1.0 / 500.0)
    stats.update(failures=failures, max_c0_difference=worst)
    return stats


def _ratio(s: dict, base: dict, key: str) -> float:
    return s[key] / base[key] if s.get("n") and base.get("n") else float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.mpc", description=__doc__)
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    parser.add_argument("--replay", type=int, default=200,
                        help="how many of the recorded QPs to replay through each solver "
                             "(0: no replay)")
    parser.add_argument("--duration", type=float, default=3.0,
                        help="simulated seconds per case (push at 0.5 s)")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    results = {"rates": [], "planes_500hz": [], "replay_500hz": {},
               "load_average_1min": load, "cpus": os.cpu_count()}
    print(f"SupportMpc (DAQP, warm) closed loop: pushes +30, -12 N*s, reference 0.3 m, "
          f"{args.duration:g} s each; load average {load:.1f} on {os.cpu_count()} CPUs")
    print("CPU: the thread's CPU time (time.thread_time: what the solve costs, without the "
          "preemption a loaded machine adds); wall: perf_counter")
    print(f"{'rate':>6} {'what':>11} | {'p50 [us]':>9} {'p99 [us]':>9} {'max [us]':>9} "
          f"{'p99/T':>6} | QPs  fallbacks")
    recording_500 = None
    baseline = None
    for rate in RATES:
        row, recording = run_rate(rate, args.duration)
        results["rates"].append(row)
        if rate == PLANES_RATE:
            recording_500, baseline = recording, row
        for what in ("solve_cpu", "solve_wall", "step_cpu", "step_wall"):
            print(_row(f"{rate:.0f}", what, row[what], f"{row['fallbacks']:3d}"))
    print(f"\nTwo planes at {PLANES_RATE:.0f} Hz (the sagittal cases with lateral pushes "
          f"+6, -6 N*s and reference y = -0.1 m at once); 'qp': a period's QP time (both "
          f"planes' solves with the rectangle, the joint solve with the polygon); "
          f"x1: p50 / p99 over the one-plane MPC's solve and step at {PLANES_RATE:.0f} Hz above")
    print(f"{'':>9} {'what':>8} | {'p50 [us]':>9} {'p99 [us]':>9} {'max [us]':>9} "
          f"{'p99/T':>6} | {'x1 p50':>6} {'x1 p99':>6} | periods with a QP, QPs, fallbacks")
    assert baseline is not None
    for polygon in (False, True):
        row = run_planes(polygon, PLANES_RATE, args.duration)
        row["load_average_1min"] = os.getloadavg()[0]
        results["planes_500hz"].append(row)
        for what, base in (("qp_cpu", "solve_cpu"), ("qp_wall", "solve_wall"),
                           ("step_cpu", "step_cpu"), ("step_wall", "step_wall")):
            s, b = row[what], baseline[base]
            row[f"{what}_over_one_plane"] = {"p50": _ratio(s, b, "p50_us"),
                                             "p99": _ratio(s, b, "p99_us")}
            if not s.get("n"):
                print(f"{row['constraint']:>9} {what:>8} |  (no QP)")
                continue
            print(f"{row['constraint']:>9} {what:>8} | {s['p50_us']:9.1f} {s['p99_us']:9.1f} "
                  f"{s['max_us']:9.1f} {s['p99_over_period']:6.3f} | "
                  f"{_ratio(s, b, 'p50_us'):6.2f} {_ratio(s, b, 'p99_us'):6.2f} | "
                  f"{s['n']:5d} {row['qps']:5d} {row['fallbacks']:3d}")
        if polygon:
            print(f"{'':>9} joint QP: {row['qp_shape'][0]} rows x {row['qp_shape'][1]} "
                  f"variables")
    if args.replay > 0:
        print(f"\nReplay of the first {args.replay} QPs of the 500 Hz push +30 N*s (same "
              f"bounds, warm-started; OSQP and ProxQP at eps 1e-6, 4000 iterations):")
        results["replay_500hz"]["daqp"] = replay(recording_500, daqp_solver, args.replay)
        for name, make in (("osqp", _Osqp), ("proxqp", _ProxQp)):
            try:
                results["replay_500hz"][name] = replay(recording_500, make, args.replay)
            except ImportError:  # only DAQP is a requirement; the others are for the comparison
                print(f"{name:>7}: not installed (pip install "
                      f"{name.replace('proxqp', 'proxsuite')})")
        for name, s in results["replay_500hz"].items():
            if not s.get("n"):
                print(f"{name:>7}: no QP recorded")
                continue
            print(f"{name:>7} (CPU): p50 {s['p50_us']:7.1f} us  p99 {s['p99_us']:7.1f} us  max "
                  f"{s['max_us']:8.1f} us  failures {s['failures']}  max |c0 - daqp| "
                  f"{s['max_c0_difference']:.2e} rad/s^2")
    results["load_average_1min_end"] = os.getloadavg()[0]
    print(f"\nload average {results['load_average_1min_end']:.1f} at the end")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
