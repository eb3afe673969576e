"""Golden traces of every configuration that existed before issue 15's restructuring.

Run once, on the code before the change (``python test/golden/record_golden.py``): for each
configuration of :data:`CASES` it runs the controller core as the controller node ran it
(designs, laws, ``PlanesSupervisor``, ``CommandOutput``) against the engine that
``plant_simulator``'s ``make_engine`` built, in simulated time: every control period the
plant is advanced, sampled, its sample handed to the supervisor as the node's callbacks did,
the supervisor ticked and its command handed to the plant. Each period's time, joint
positions and velocities, measured ZMP and published command are stored in
``test/golden/data/<case>.npz``; ``test/golden/test_golden.py`` runs the same scenarios on the
restructured code and asks for the same numbers.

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

from zmp_balance.config import controller_config, plant_config  # noqa: E402
from zmp_balance.config.schema import CONTROLLER, PLANT, defaults  # noqa: E402
from zmp_balance.control.controller import BalanceController  # noqa: E402
from zmp_balance.plants.plant import make_plant  # noqa: E402

try:
    from golden.golden_cases import CASES, STEP_TIME, Case
except ImportError:  # run as a script
    sys.path.insert(0, str(HERE))
    from golden_cases import CASES, STEP_TIME, Case  # type: ignore[no-redef]


def run_case(case: Case, model_file: str = "") -> dict[str, np.ndarray]:
    params = dict(case.params)
    if case.model_file:
        params["mujoco.model_file"] = model_file
    config = controller_config({k: v for k, v in params.items() if k in defaults(CONTROLLER)})
    plant_cfg = plant_config({k: v for k, v in params.items() if k in defaults(PLANT)})
    plant = make_plant(plant_cfg, 0.0)
    planes = len(plant_cfg.planes) > 1
    controller = BalanceController(config, clock=lambda: 0.0)
    names = list(config.joint_names)
    dt = 1.0 / config.control_rate_hz
    periods = round(case.duration / dt)
    rows = []
    reference_sent = False
    pushed = False
    for k in range(periods + 1):
        t = k * dt
        plant.advance_to(t)
        s = plant.sample()
        positions, velocities = plant.joint_states(s)
        zmp = s.zmp
        if config.zmp_source == "wrench":
            controller.on_wrench(0, plant_cfg.wrench_frame_id, s.force, s.torque, t)
        else:
            controller.on_zmp(zmp[0], zmp[1], t)
        controller.on_joint_state(names, positions, velocities, t)
        if not reference_sent and t >= STEP_TIME - 1e-12:
            controller.on_reference(*case.step)
            reference_sent = True
        command = controller.tick(t)
        if command is not None:
            plant.command(command, t)
        else:
            command = [np.nan] * len(names)
        if not pushed and t >= case.push_time - 1e-12:
            if case.hip_push:
                plant.push_hip(0, case.hip_push)
            else:
                plant.push_joints(0, case.joint_push)
            pushed = True
        rows.append((t, *positions, *velocities, zmp[0], zmp[1] if planes else 0.0, *command))
    return {"trace": np.array(rows, dtype=float), "joints": np.array(names)}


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
