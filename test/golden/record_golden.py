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

from zmp_balance.control.command_output import CommandOutput  # noqa: E402
from zmp_balance.control.law import ServoController  # noqa: E402
from zmp_balance.control.planes import PlanesSupervisor  # noqa: E402
from zmp_balance.nodes.controller import build_mpc, design_for  # noqa: E402
from zmp_balance.nodes.plant_simulator import make_engine  # noqa: E402
from zmp_balance.params import (  # noqa: E402
    CONTROLLER,
    PLANT,
    ControllerConfig,
    PlantConfig,
    _values,
)

try:
    from golden.golden_cases import CASES, STEP_TIME, Case
except ImportError:  # run as a script
    sys.path.insert(0, str(HERE))
    from golden_cases import CASES, STEP_TIME, Case  # type: ignore[no-redef]


def run_case(case: Case, model_file: str = "") -> dict[str, np.ndarray]:
    params = dict(case.params)
    if case.model_file:
        params["mujoco.model_file"] = model_file
    controller_values = {k: v for k, v in params.items() if k in _values(CONTROLLER, {})}
    plant_values = {k: v for k, v in params.items() if k in _values(PLANT, {})}
    config = ControllerConfig.from_parameters(controller_values)
    plant_config = PlantConfig.from_parameters(plant_values)
    plant = make_engine(plant_config, 0.0)
    planes = plant_config.lateral is not None
    designs = [design_for(c) for _, c in config.plane_configs()]
    servos = [ServoController(d.K, c.acceleration_limits)
              for d, (_, c) in zip(designs, config.plane_configs(), strict=True)]
    laws: list = list(servos)
    if config.balance_mode == "mpc":
        mpc = build_mpc(config, designs[0])
        mpc._clock = lambda: 0.0
        laws[0] = mpc
    supervisors = PlanesSupervisor(config, laws)
    sagittal = supervisors.sagittal
    output = CommandOutput(config)
    names = list(config.joint_names) + (list(config.lateral.joint_names) if planes else [])
    dt = 1.0 / config.control_rate_hz
    periods = round(case.duration / dt)
    rows = []
    reference_sent = False
    pushed = False
    for k in range(periods + 1):
        t = k * dt
        plant.advance_to(t)
        s = plant.sample()
        if planes:
            lat = plant.lateral_sample
            positions = [s.theta1, s.theta2, lat.theta1, lat.theta2]
            velocities = [s.dtheta1, s.dtheta2, lat.dtheta1, lat.dtheta2]
            zmp = (s.zmp, plant.zmp_y)
        else:
            positions = [s.theta1, s.theta2]
            velocities = [s.dtheta1, s.dtheta2]
            zmp = (s.zmp, 0.0)
        if config.zmp_source == "wrench":
            supervisors.on_wrench(0, plant_config.wrench_frame_id, s.force, s.torque, t)
        elif planes:
            supervisors.on_zmp(zmp[0], zmp[1], t)
        else:
            sagittal.on_zmp(zmp[0], t)
        supervisors.on_joint_state(names, positions, velocities, t)
        if not reference_sent and t >= STEP_TIME - 1e-12:
            if planes:
                supervisors.on_reference(*case.step)
            else:
                sagittal.on_reference(case.step[0])
            reference_sent = True
        command = supervisors.tick(t)
        if command is not None:
            if output.integrator is not None:
                command = output.output(command, sagittal, t)
            if planes:
                plant.command_planes(tuple(command), t)
            else:
                plant.command(command[0], command[1], t)
        else:
            command = (np.nan,) * len(names)
        if not pushed and t >= case.push_time - 1e-12:
            if case.hip_push:
                plant.push_hip(case.hip_push)
            else:
                plant.push(*case.joint_push)
            pushed = True
        rows.append((t, *positions, *velocities, *zmp, *command))
    return {"trace": np.array(rows, dtype=float), "joints": np.array(names)}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        model_file = ""
        for name, case in CASES.items():
            if case.model_file and not model_file:
                from zmp_balance.plants.mujoco import robot_mjcf

                model_file = str(Path(tmp) / "two_link.xml")
                Path(model_file).write_text(robot_mjcf(PlantConfig.from_parameters({})))
            data = run_case(case, model_file)
            (HERE / "data").mkdir(exist_ok=True)
            np.savez_compressed(HERE / "data" / f"{name}.npz", **data)
            trace = data["trace"]
            n = len(data["joints"])
            print(f"{name}: {trace.shape[0]} periods, final zmp x {trace[-1, 1 + 2 * n]:.5f}")


if __name__ == "__main__":
    main()
