"""Golden traces of every configuration that existed before issue 15's restructuring.

Recorded once, on the code before the change (2ddec6c, ``python test/golden/record_golden.py``):
for each configuration of :data:`CASES` the controller core ran as the controller node ran it
then (designs, laws, the supervisor of the planes, ``CommandOutput``) against the engine the
plant simulator built, in simulated time: every control period the plant is advanced, sampled,
its sample handed to the supervisor as the node's callbacks did, the supervisor ticked and its
command handed to the plant. Each period's time, joint positions and velocities, measured ZMP
and published command are stored in ``test/golden/data/<case>.npz``. :func:`run_case` now runs
the same scenarios on the restructured code, through :func:`zmp_balance.analysis.loop.run_loop`
(``BalanceController`` against ``make_plant``'s plant); ``test/golden/test_golden.py`` asks it
for the recorded numbers. Running this script again re-records them from today's code.

The MPC's wall-time budget is replaced by a clock that never advances (a solve never
overruns), so the traces do not depend on the machine's load.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))

from zmp_balance.analysis.loop import Push, run_loop, split_parameters  # noqa: E402
from zmp_balance.config import controller_config, plant_config  # noqa: E402

try:
    from golden.golden_cases import CASES, STEP_TIME, Case
except ImportError:  # run as a script
    sys.path.insert(0, str(HERE))
    from golden_cases import CASES, STEP_TIME, Case  # type: ignore[no-redef]


def run_case(case: Case, model_file: str = "") -> dict[str, np.ndarray]:
    """The case's closed loop (zmp_balance.analysis.loop) as the golden table: per period t,
    robot joint positions, velocities, measured ZMP x and y (y 0 with one plane), command."""
    params = dict(case.params)
    if case.model_file:
        params["mujoco.model_file"] = model_file
    pushes = [Push(case.push_time, hip=case.hip_push)] if case.hip_push else [
        Push(case.push_time, joints=case.joint_push)]
    run = run_loop(params, case.duration,
                   lambda t: case.step if t >= STEP_TIME - 1e-12 else None, pushes)
    names = split_parameters(params)[0]
    config = controller_config(names)
    measured = run.measured.copy()
    if len(config.planes) == 1:
        measured[:, 1] = 0.0
    trace = np.column_stack([run.t, run.positions, run.velocities, measured, run.commands])
    return {"trace": trace, "joints": np.array(config.joint_names)}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        model_file = ""
        for name, case in CASES.items():
            if case.model_file and not model_file:
                from zmp_balance.plants.mujoco import robot_mjcf

                model_file = str(Path(tmp) / "two_link.xml")
                Path(model_file).write_text(robot_mjcf(plant_config({})))
            data = run_case(case, model_file)
            (HERE / "data").mkdir(exist_ok=True)
            np.savez_compressed(HERE / "data" / f"{name}.npz", **data)
            trace = data["trace"]
            n = len(data["joints"])
            print(f"{name}: {trace.shape[0]} periods, final zmp x {trace[-1, 1 + 2 * n]:.5f}")


if __name__ == "__main__":
    main()
