"""Every combination at once, offline: planes × command interface × balance mode × ZMP source
× engine, each through a step of the reference and a push (issue 15; docs/composition.md).

Each combination is one parameter set run by :func:`zmp_balance.analysis.loop.run_loop` (the
controller core against the plant, in simulated time): the ZMP reference steps to
:data:`STEP` (x, and y with two planes) at :data:`STEP_TIME`, and at :data:`PUSH_TIME` the robot
is pushed: a hip force of :data:`PUSH_FORCE` over :data:`PUSH_DURATION` where the engine has a
free body (the tipping point-mass foot, MuJoCo), otherwise an ankle velocity impulse of
:data:`JOINT_PUSH`. :func:`measure` reports whether the ZMP tracked the step, when it settled,
how far the ZMP got past the support (on an engine whose foot cannot tip, the bolted point
masses) and whether the robot fell.

``python -m zmp_balance.analysis.matrix`` prints the table of docs/composition.md.
"""

from __future__ import annotations

import itertools
import math
import sys
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zmp_balance.analysis.loop import LoopRun, Push, run_loop, split_parameters
from zmp_balance.config import plant_config
from zmp_balance.control.model import LATERAL, SAGITTAL

__all__ = ["ENGINES", "Combination", "Result", "combinations", "markdown", "measure", "run"]

PLANES = ((SAGITTAL,), (SAGITTAL, LATERAL))
INTERFACES = ("acceleration", "velocity", "position")
MODES = ("lq", "mpc")
SOURCES = ("point", "wrench")
ENGINES = ("point_mass", "tipping", "mujoco", "mujoco_file")
"""The engines: bolted point masses, the point-mass foot that tips, MuJoCo's generated
robot, and the same robot read from a model file."""

STEP = (0.1, 0.03)
STEP_TIME = 0.5
PUSH_TIME = 4.0
PUSH_FORCE = 60.0
"""Hip force [N] of the push (with :data:`PUSH_DURATION`: 6 N·s, forward)."""
PUSH_DURATION = 0.1
JOINT_PUSH = (0.1, 0.0)
"""Ankle velocity impulse [rad/s] on the bolted point masses (no body to push at the hip)."""
DURATION = 7.0
SETTLED = 0.02
"""The 2 % band of the step the ZMP must stay within to count as settled."""


@dataclass(frozen=True)
class Combination:
    planes: tuple[str, ...]
    interface: str
    mode: str
    source: str
    engine: str

    @property
    def name(self) -> str:
        return (f"{len(self.planes)}p-{self.interface}-{self.mode}-{self.source}-"
                f"{self.engine}")

    def parameters(self, model_file: str = "") -> dict[str, Any]:
        values: dict[str, Any] = {"planes": list(self.planes),
                                  "command_interface": self.interface,
                                  "balance_mode": self.mode, "zmp_source": self.source}
        if self.engine == "tipping":
            values["point_mass.tipping"] = True
        elif self.engine.startswith("mujoco"):
            values["engine"] = "mujoco"
            if self.engine == "mujoco_file":
                values["mujoco.model_file"] = model_file
        return values


@dataclass(frozen=True)
class Result:
    """A combination's run: ``tracked`` (every plane's ZMP within 2 % of its step before the
    push), ``settling`` [s] after the step (x; NaN when it did not), ``past_foot`` [m] (the
    largest excursion of the true ZMP beyond the support, either plane), ``fell`` (or diverged),
    ``recovered`` (back within 5 mm of the step at the end, standing)."""

    combination: Combination
    tracked: bool
    settling: float
    past_foot: float
    fell: bool
    recovered: bool


def combinations() -> Iterator[Combination]:
    for planes, interface, mode, source, engine in itertools.product(
            PLANES, INTERFACES, MODES, SOURCES, ENGINES):
        yield Combination(planes, interface, mode, source, engine)


def _supports(values: dict[str, Any]) -> list[tuple[int, float, float]]:
    """(axis, low, high) of each plane's support on the floor."""
    config = plant_config(split_parameters(values)[1])
    return [(plane.axis, *sorted(plane.sign * v for v in plane.support_interval))
            for plane in config.planes]


def measure(combination: Combination, run: LoopRun, values: dict[str, Any]) -> Result:
    """The metrics of :class:`Result` from a run."""
    targets = STEP[:len(combination.planes)]
    before = (run.t > STEP_TIME) & (run.t < PUSH_TIME)
    settling = math.nan
    tracked = False
    if not run.fell and not run.diverged and before.any():
        inside = np.ones(before.sum(), dtype=bool)
        for axis, target in enumerate(targets):
            inside &= np.abs(run.zmp[before, axis] - target) <= SETTLED * abs(target)
        tracked = bool(inside[-1])
        outside = np.flatnonzero(~inside)
        times = run.t[before]
        if tracked:
            settling = float(times[outside[-1] + 1] - STEP_TIME) if outside.size else 0.0
    past = 0.0
    for axis, low, high in _supports(values):
        past = max(past, float(np.max(run.zmp[:, axis] - high)),
                   float(np.max(low - run.zmp[:, axis])))
    fell = run.fell or bool(run.diverged)
    end = run.t >= run.t[-1] - 0.2
    recovered = (not fell and run.t[-1] >= DURATION - 0.01 and all(
        np.all(np.abs(run.zmp[end, axis] - target) <= 0.005)
        for axis, target in enumerate(targets)))
    return Result(combination, tracked, settling, max(0.0, past), fell, recovered)


def run(combination: Combination, model_file: str = "", duration: float = DURATION) -> Result:
    """Run one combination (``model_file``: the generated robot's MJCF for mujoco_file)."""
    values = combination.parameters(model_file)
    free_body = combination.engine != "point_mass"
    push = (Push(PUSH_TIME, hip=PUSH_FORCE, duration=PUSH_DURATION) if free_body
            else Push(PUSH_TIME, joints=JOINT_PUSH))
    planes = len(combination.planes)

    def reference(t: float) -> tuple[float, float]:
        return (STEP[0], STEP[1] if planes > 1 else 0.0) if t >= STEP_TIME else (0.0, 0.0)

    loop = run_loop(values, duration, reference, [push])
    return measure(combination, loop, values)


def model_files(directory: Path) -> dict[int, str]:
    """The generated MJCF of one and of two planes, written into ``directory``."""
    from zmp_balance.plants.mujoco import robot_mjcf

    files = {}
    for planes in PLANES:
        path = directory / f"robot_{len(planes)}.xml"
        path.write_text(robot_mjcf(plant_config({"planes": list(planes), "engine": "mujoco"})))
        files[len(planes)] = str(path)
    return files


def markdown(results: Sequence[Result]) -> str:
    """The table of docs/composition.md: one row per combination."""
    lines = ["| planes | interface | mode | ZMP source | engine | tracked | settling [s] | "
             "past the foot [mm] | fell | recovered the push |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        c = r.combination
        settling = f"{r.settling:.2f}" if math.isfinite(r.settling) else "–"
        lines.append(f"| {len(c.planes)} | {c.interface} | {c.mode} | {c.source} | "
                     f"{c.engine} | {'yes' if r.tracked else 'no'} | {settling} | "
                     f"{1e3 * r.past_foot:.1f} | {'yes' if r.fell else 'no'} | "
                     f"{'yes' if r.recovered else 'no'} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        files = model_files(Path(tmp))
        for combination in combinations():
            result = run(combination, files[len(combination.planes)])
            results.append(result)
            print(f"{combination.name}: tracked {result.tracked}, settling "
                  f"{result.settling:.2f} s, past {1e3 * result.past_foot:.1f} mm, fell "
                  f"{result.fell}, recovered {result.recovered}", file=sys.stderr)
    print(markdown(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
