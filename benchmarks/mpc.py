"""Speed of the support MPC (zmp_balance.control.mpc.SupportMpc) against the control period.

Run: ``python -m benchmarks.mpc [--json FILE]`` from the repository root.

For each control rate (200, 500, 1000 Hz) the MPC runs closed loop on the tipping point-mass
plant through the pushes that keep its constraints busiest (hip pushes of +30 and −12 N·s, and
the reference 0.3 m beyond the foot), and every QP solve (DAQP, warm: the working set of the
period before) and every whole ``step`` (prediction check, QP, command) is timed. Figures are
p50 / p99 / max in µs and p99 as a fraction of the period T, both as the thread's CPU time and as
wall time; the target is p99 of the solve below a quarter of the period at 500 Hz.

Then the first QPs recorded at 500 Hz are replayed through OSQP and ProxQP (dense), warm-started
the same way, for the choice of solver: CPU time per solve, failures (not solved within 4000
iterations at eps 1e-6), and the largest difference of the first correction c_0 from DAQP's.
OSQP and ProxQP are optional (``pip install osqp proxsuite``); only DAQP is a requirement.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from zmp_balance.analysis.support import make_controller, plant_config, run_closed_loop
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.mpc import QpSolver, daqp_solver
from zmp_balance.plants.tipping import TippingPlant

RATES = (200.0, 500.0, 1000.0)
CASES = (("push +30 N*s", 30.0, 0.0), ("push -12 N*s", -12.0, 0.0), ("reference 0.3 m", None, 0.3))


class Recording(QpSolver):
    """Wraps a solver, timing each call and keeping the bounds for a replay."""

    def __init__(self, inner: QpSolver) -> None:
        self.inner = inner
        self.bounds: list[tuple[np.ndarray, np.ndarray]] = []
        self.solutions: list[np.ndarray] = []
        self.wall: list[float] = []

    def setup(self, h, f, a):
        self.problem = (h, f, a)
        self.inner.setup(h, f, a)

    def solve(self, blower, bupper):
        start = time.perf_counter()
        w, ok = self.inner.solve(blower, bupper)
        self.wall.append(time.perf_counter() - start)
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


def run_rate(rate: float, duration: float = 3.0) -> tuple[dict, Recording | None]:
    config = plant_config()
    design = two_mass_servo_design(config.robot, rate_hz=rate)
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
        run_closed_loop(controller, TippingPlant(config), lambda _t, v=value: v, duration,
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


class _Osqp(QpSolver):
    def setup(self, h, f, a):
        import osqp
        import scipy.sparse as sp

        self._solver = osqp.OSQP()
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
        self._args = (h, f, a)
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.mpc", description=__doc__)
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    parser.add_argument("--replay", type=int, default=200,
                        help="how many of the recorded QPs to replay through each solver")
    parser.add_argument("--duration", type=float, default=3.0,
                        help="simulated seconds per case (push at 0.5 s)")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    results = {"rates": [], "replay_500hz": {}, "load_average_1min": load,
               "cpus": os.cpu_count()}
    print(f"SupportMpc (DAQP, warm) closed loop: pushes +30, -12 N*s, reference 0.3 m, "
          f"{args.duration:g} s each; load average {load:.1f} on {os.cpu_count()} CPUs")
    print("CPU: the thread's CPU time (time.thread_time: what the solve costs, without the "
          "preemption a loaded machine adds); wall: perf_counter")
    print(f"{'rate':>6} {'what':>11} | {'p50 [us]':>9} {'p99 [us]':>9} {'max [us]':>9} "
          f"{'p99/T':>6} | QPs  fallbacks")
    recording_500 = None
    for rate in RATES:
        row, recording = run_rate(rate, args.duration)
        results["rates"].append(row)
        if rate == 500.0:
            recording_500 = recording
        for what in ("solve_cpu", "solve_wall", "step_cpu", "step_wall"):
            s = row[what]
            print(f"{rate:6.0f} {what:>11} | {s['p50_us']:9.1f} {s['p99_us']:9.1f} "
                  f"{s['max_us']:9.1f} {s['p99_over_period']:6.3f} | {s['n']:5d} "
                  f"{row['fallbacks']:3d}")
    print(f"\nReplay of the first {args.replay} QPs of the 500 Hz push +30 N*s (same bounds, "
          f"warm-started; OSQP and ProxQP at eps 1e-6, 4000 iterations):")
    results["replay_500hz"]["daqp"] = replay(recording_500, daqp_solver, args.replay)
    for name, make in (("osqp", _Osqp), ("proxqp", _ProxQp)):
        try:
            results["replay_500hz"][name] = replay(recording_500, make, args.replay)
        except ImportError:  # only DAQP is a requirement; the others are for the comparison
            print(f"{name:>7}: not installed (pip install {name.replace('proxqp', 'proxsuite')})")
    for name, s in results["replay_500hz"].items():
        print(f"{name:>7} (CPU): p50 {s['p50_us']:7.1f} us  p99 {s['p99_us']:7.1f} us  max "
              f"{s['max_us']:8.1f} us  failures {s['failures']}  max |c0 - daqp| "
              f"{s['max_c0_difference']:.2e} rad/s^2")
    results["load_average_1min_end"] = os.getloadavg()[0]
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
