"""The whole loop offline: the controller core against a simulated robot, in simulated time.

:func:`run_loop` runs what the nodes run, without ROS: the controller node's
:class:`~zmp_balance.control.controller.BalanceController` and the plant simulator's
:class:`~zmp_balance.plants.plant.Plant`, every combination of planes, command interface,
balance mode, ZMP source and engine. Each control period (1/``control_rate_hz``) the plant
is advanced to the period's time and sampled; its ZMP point (or its foot wrench, with
``zmp_source: wrench``) and joint states reach the controller in the order the plant node
publishes them; a new reference is handed over when it changes; the controller's command goes
to the plant. The MPC's time budget is measured on a clock that never advances (no solve
overruns), so a run does not depend on the machine's load.

Pushes (:class:`Push`): a hip force [N] held for ``duration`` (applied as an impulse F h each
physics step; 0: one impulse [N·s]) along x or y, where the engine has a free body; or a
velocity impulse on a plane's joints.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from zmp_balance.config import controller_config, plant_config
from zmp_balance.config.schema import CONTROLLER, PLANT, defaults
from zmp_balance.control.controller import BalanceController
from zmp_balance.plants.base import HIP_PUSH, PlantDivergedError
from zmp_balance.plants.plant import Plant, make_plant

__all__ = ["LoopRun", "Push", "run_loop", "split_parameters"]


@dataclass(frozen=True)
class Push:
    """A push at ``time`` [s]: ``hip`` [N, or N·s when ``duration`` is 0] along ``axis``
    (0: +x, 1: +y) held over ``duration`` [s]; or ``joints`` [Δθ̇1, Δθ̇2] [rad/s] on
    ``plane``."""

    time: float
    hip: float = 0.0
    duration: float = 0.0
    axis: int = 0
    joints: tuple[float, float] = (0.0, 0.0)
    plane: int = 0


@dataclass
class LoopRun:
    """One run, sampled every control period: ``t`` [s]; the model joints' ``positions``
    [rad] and ``velocities`` [rad/s] as the sensors gave them (periods × 2 per plane); the
    true ZMP ``zmp`` (x, y) [m] and the ``measured`` one; the ``reference`` (x, y) [m] in
    force (NaN before the first); the published ``commands`` (NaN while waiting); the foot's
    ``tilt`` [rad]; ``fell`` and ``diverged`` (the engine's message); the controller's
    diagnostics at the end."""

    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    zmp: np.ndarray
    measured: np.ndarray
    reference: np.ndarray
    commands: np.ndarray
    tilt: np.ndarray
    fell: bool
    diverged: str
    diagnostics: dict[str, str] = field(default_factory=dict)


def split_parameters(values: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """One flat parameter set (as a shared YAML gives both nodes) split into the
    controller's and the plant simulator's."""
    controller, plant = defaults(CONTROLLER), defaults(PLANT)
    return ({k: v for k, v in values.items() if k in controller},
            {k: v for k, v in values.items() if k in plant})


def run_loop(values: Mapping[str, Any], duration: float,
             reference: Callable[[float], tuple[float, float] | None],
             pushes: Sequence[Push] = (), plant: Plant | None = None) -> LoopRun:
    """Run the controller of ``values`` against its plant (or ``plant``) for ``duration`` s
    with the ZMP reference ``reference(t)`` (x, y) [m] (None: none sent yet, the controller
    holds the first measured ZMP) and ``pushes``."""
    controller_values, plant_values = split_parameters(values)
    config = controller_config(controller_values)
    plant_cfg = plant_config(plant_values)
    plant = plant if plant is not None else make_plant(plant_cfg, 0.0)
    controller = BalanceController(config, clock=lambda: 0.0)
    names = list(config.joint_names)
    frame = plant_cfg.wrench_frame_id
    wrench = config.zmp_source == "wrench"
    dt = 1.0 / config.control_rate_hz
    periods = round(duration / dt)
    pending = sorted(pushes, key=lambda push: push.time)
    active: list[tuple[Push, float]] = []  # force pushes and their end times
    rows: list[tuple] = []
    sent: tuple[float, float] | None = None
    diverged = ""
    for k in range(periods + 1):
        t = k * dt
        try:
            _advance(plant, t, active)
        except PlantDivergedError as error:
            diverged = str(error)
            break
        s = plant.sample()
        positions, velocities = plant.joint_states(s)
        if wrench:
            controller.on_wrench(0, frame, s.force, s.torque, t)
        else:
            controller.on_zmp(s.zmp[0], s.zmp[1], t)
        controller.on_joint_state(names, positions, velocities, t)
        r = reference(t)
        if r is not None and r != sent:
            controller.on_reference(r[0], r[1])
            sent = r
        command = controller.tick(t)
        if command is not None:
            plant.command(command, t)
        shown = sent if sent is not None else (math.nan, math.nan)
        rows.append((t, *s.positions, *s.velocities, *s.zmp_true, *s.zmp, *shown, s.foot.tilt,
                     *(command if command is not None else [math.nan] * len(names))))
        if s.foot.fallen:
            break
        while pending and pending[0].time <= t + 0.5 * dt:
            push = pending.pop(0)
            if push.hip and push.duration > 0.0:
                active.append((push, push.time + push.duration))
            elif push.hip:
                plant.push_hip(push.axis, push.hip)
            if push.joints != (0.0, 0.0):
                plant.push_joints(push.plane, push.joints)
    n = 2 * len(plant_cfg.planes)
    table = np.array(rows, dtype=float)
    _, _, diagnostics = controller.diagnostics(t)
    columns = np.split(table[:, 1:], np.cumsum([n, n, 2, 2, 2, 1]), axis=1)
    return LoopRun(t=table[:, 0], positions=columns[0], velocities=columns[1], zmp=columns[2],
                   measured=columns[3], reference=columns[4], tilt=columns[5][:, 0],
                   commands=columns[6], fell=bool(plant.fallen), diverged=diverged,
                   diagnostics=diagnostics)


def _advance(plant: Plant, now: float, active: list[tuple[Any, float]]) -> None:
    """The plant's steps up to ``now``, the force pushes applied step by step."""
    if not active:
        plant.advance_to(now)
        return
    while plant.time + plant.h <= now + 1e-12:
        for push, end in list(active):
            if plant.time >= end - 1e-12:
                active.remove((push, end))
            elif HIP_PUSH in plant.capabilities:
                plant.push_hip(push.axis, push.hip * plant.h)
        plant.step()
