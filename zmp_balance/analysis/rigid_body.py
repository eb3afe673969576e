"""Offline closed loop of the controller core against any plant engine (ROS-free).

:func:`closed_loop` runs :class:`~zmp_balance.control.law.ServoController` with the gain of
:func:`~zmp_balance.control.design.two_mass_servo_design` (discrete at the control rate, as
the controller builds it through ``design_for``) against a
:class:`~zmp_balance.plants.plant.Plant` (point mass or MuJoCo) in simulated time: every
control period it reads ``plant.sample()`` (joint state and measured ZMP), steps the law,
``plant.command``-s the result and runs the physics steps of one period (the law alone, no
supervisor: zmp_balance.analysis.loop runs the whole controller). Pushes
(:class:`Push`) happen at given times. The controller's model may differ from the plant's: that
is the robustness study of docs/mujoco.md (:func:`robustness_table`, :func:`largest_push`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from zmp_balance.analysis.simulation import DEFAULT_STEP, StepMetrics, step_metrics
from zmp_balance.config import controller_config, plant_config
from zmp_balance.control.design import LqDesign, two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import RobotParameters
from zmp_balance.control.options import ControllerConfig
from zmp_balance.control.reference import ReferenceProfile
from zmp_balance.plants.base import PlantDivergedError
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.plant import Plant, make_plant

__all__ = [
    "ClosedLoopRun",
    "Push",
    "RobustnessRow",
    "closed_loop",
    "controller_design",
    "VARIANTS",
    "largest_push",
    "markdown",
    "mujoco_factory",
    "recovered",
    "robustness_table",
]


@dataclass(frozen=True)
class Push:
    """At ``time`` [s]: a hip impulse ``hip`` [N·s] (+x forward; engines with a hip push)
    and/or a joint velocity impulse ``joints`` [rad/s] (``Plant.push_joints``)."""

    time: float
    hip: float = 0.0
    joints: tuple[float, float] = (0.0, 0.0)


@dataclass
class ClosedLoopRun:
    """Series on the control grid, as the controller saw them at t [s] (before its command):
    theta/dtheta (N×2), p (the true ZMP / CoP, without sensor noise), p_ref; u (N×2) the
    command it sent then; tilt [rad], slip [m], in_contact, fallen of the foot; ``diverged``:
    the message if the engine raised PlantDivergedError (the series stop there)."""

    t: np.ndarray
    theta: np.ndarray
    dtheta: np.ndarray
    u: np.ndarray
    p: np.ndarray
    p_ref: np.ndarray
    tilt: np.ndarray
    slip: np.ndarray
    in_contact: np.ndarray
    fallen: np.ndarray
    diverged: str = ""
    metrics: StepMetrics | None = None

    @property
    def fell(self) -> bool:
        return bool(self.fallen.any()) or bool(self.diverged)


def controller_design(config: ControllerConfig | None = None,
                      robot: RobotParameters | None = None) -> LqDesign:
    """The controller node's gain (``design_for``): ``config``'s weights, discrete at
    ``control_rate_hz`` (or continuous for ``design: continuous``), for ``robot`` (default:
    ``config.robot``)."""
    config = config or controller_config({})
    rate = config.control_rate_hz if config.design == "discrete" else None
    return two_mass_servo_design(robot or config.sagittal.robot, config.sagittal.weights, rate)


def closed_loop(plant: Plant, design: LqDesign,
                reference: ReferenceProfile | None = None, duration: float = 5.0,
                control_rate_hz: float = 500.0,
                limits: tuple[float, float] = (10.0, 30.0),
                pushes: Sequence[Push] = (), controller: Any = None) -> ClosedLoopRun:
    """Run the servo against ``plant`` for ``duration`` s of simulated time (see module doc).

    ``controller``: anything with ``ServoController.step``'s form (e.g. a
    ``control.mpc.SupportMpc`` on ``design``); default the LQ servo of ``design``.

    Step metrics (``analysis.simulation.step_metrics``) are filled in for a step reference
    when the run did not fall or diverge.
    """
    reference = reference or DEFAULT_STEP
    h = plant.h
    ratio = 1.0 / (control_rate_hz * h)
    every = round(ratio)
    if every < 1 or abs(ratio - every) > 1e-9 * ratio:
        raise ValueError(f"physics rate {1.0 / h!r} Hz must be a whole multiple of "
                         f"control_rate_hz = {control_rate_hz!r}")
    dt = every * h
    n = round(duration / dt) + 1
    controller = controller if controller is not None else ServoController(design.K, limits)
    rows: list[tuple] = []  # one tuple per period: cheaper than writing numpy rows
    pending = sorted(pushes, key=lambda push: push.time)
    start = plant.time
    diverged = ""
    for k in range(n):
        now = plant.time - start
        s = plant.sample()
        r = reference(now)
        (theta1, theta2), (dtheta1, dtheta2) = s.positions[:2], s.velocities[:2]
        out = controller.step(theta1, theta2, dtheta1, dtheta2, s.zmp[0], r, dt if k else 0.0)
        plant.command((out.u1, out.u2), plant.time)
        foot = s.foot
        rows.append((now, theta1, theta2, dtheta1, dtheta2, out.u1, out.u2,
                     s.zmp_true[0], r, foot.tilt, foot.slip, foot.in_contact, foot.fallen))
        if foot.fallen:
            break
        while pending and pending[0].time <= now + 0.5 * dt:
            push = pending.pop(0)
            if push.hip:
                plant.push_hip(0, push.hip)
            if push.joints != (0.0, 0.0):
                plant.push_joints(0, push.joints)
        try:
            for _ in range(every):
                plant.step()
        except PlantDivergedError as error:
            diverged = str(error)
            break
    table = np.array(rows, dtype=float)
    run = ClosedLoopRun(table[:, 0], table[:, 1:3], table[:, 3:5], table[:, 5:7], table[:, 7],
                        table[:, 8], table[:, 9], table[:, 10], table[:, 11] > 0.5,
                        table[:, 12] > 0.5, diverged)
    if (reference.kind == "step" and reference.amplitude and not run.fell
            and run.t[-1] > reference.step_time):
        run.metrics = step_metrics(run.t, run.p, run.theta, run.u, reference.amplitude,
                                   reference.offset, reference.step_time)
    return run


def recovered(run: ClosedLoopRun, tolerance: float = 0.005, tilt: float = math.radians(0.5),
              tail: float = 0.5) -> bool:
    """Did the robot come back: never fell, and over the last ``tail`` s the CoP is within
    ``tolerance`` [m] of the reference and the sole flat within ``tilt`` [rad]."""
    if run.fell:
        return False
    last = run.t >= run.t[-1] - tail
    return bool(np.all(np.abs(run.p[last] - run.p_ref[last]) <= tolerance)
                and np.all(run.tilt[last] <= tilt))


def mujoco_factory(config: PlantConfig, mass_distribution: str = "spheres"
                   ) -> Callable[[], Plant]:
    """A function that builds a fresh MuJoCo plant of ``config`` (generated model; engine
    mujoco whatever ``config.engine`` says)."""
    from zmp_balance.plants.mujoco import robot_mjcf

    config = replace(config, engine="mujoco")
    text = robot_mjcf(config, mass_distribution=mass_distribution)
    return lambda: make_plant(config, mjcf=text)


def largest_push(new_plant: Callable[[], Plant], design: LqDesign,
                     direction: float = 1.0, push_time: float = 0.5, settle: float = 4.0,
                     high: float = 200.0, tolerance: float = 1.0,
                     control_rate_hz: float = 500.0,
                     limits: tuple[float, float] = (10.0, 30.0), kind: str = "hip") -> float:
    """The largest push: hip impulse [N·s] in ``direction`` (+1 forward, −1 back) from which the
    robot standing at p_ref = 0 recovers (:func:`recovered`) within ``settle`` s; bisection
    to ``tolerance`` between 0 and ``high``. The first push that fails bounds it above
    (recovery is taken to be monotonic in the impulse). ``kind="ankle"``: the joint velocity
    impulse [rad/s] on θ̇1 of ``Plant.push_joints`` (the ~/push service's) instead."""
    if kind not in ("hip", "ankle"):
        raise ValueError(f"kind = {kind!r}: must be hip or ankle")
    reference = ReferenceProfile("constant", value=0.0)

    def ok(impulse: float) -> bool:
        push = (Push(push_time, hip=direction * impulse) if kind == "hip"
                else Push(push_time, joints=(direction * impulse, 0.0)))
        run = closed_loop(new_plant(), design, reference, push_time + settle,
                          control_rate_hz, limits, [push])
        return recovered(run)

    low = 0.0
    if ok(high):
        return high
    while high - low > tolerance:
        mid = 0.5 * (low + high)
        if ok(mid):
            low = mid
        else:
            high = mid
    return low


@dataclass(frozen=True)
class RobustnessRow:
    """One plant variant against the nominal controller."""

    name: str
    metrics: StepMetrics | None
    fell: bool
    final_tilt: float
    final_slip: float
    cop_error: float
    push_forward: float
    push_backward: float
    ankle_push_forward: float = math.nan


def _scaled(config: PlantConfig, masses: float, lengths: float, upper: float = 1.0
            ) -> PlantConfig:
    plane = config.sagittal
    r = plane.robot
    robot = RobotParameters(r.m1 * masses, r.m2 * masses * upper, r.l1 * lengths,
                            r.l2 * lengths, r.g)
    return replace(config, planes=(replace(plane, robot=robot), *config.planes[1:]))


VARIANTS: tuple[tuple[str, float, float, float, str], ...] = (
    ("nominal", 1.0, 1.0, 1.0, "spheres"),
    ("masses +10 %", 1.1, 1.0, 1.0, "spheres"), ("masses -10 %", 0.9, 1.0, 1.0, "spheres"),
    ("masses +20 %", 1.2, 1.0, 1.0, "spheres"), ("masses -20 %", 0.8, 1.0, 1.0, "spheres"),
    ("m2 +10 %", 1.0, 1.0, 1.1, "spheres"), ("m2 -10 %", 1.0, 1.0, 0.9, "spheres"),
    ("m2 +20 %", 1.0, 1.0, 1.2, "spheres"), ("m2 -20 %", 1.0, 1.0, 0.8, "spheres"),
    ("lengths +10 %", 1.0, 1.1, 1.0, "spheres"), ("lengths -10 %", 1.0, 0.9, 1.0, "spheres"),
    ("lengths +20 %", 1.0, 1.2, 1.0, "spheres"), ("lengths -20 %", 1.0, 0.8, 1.0, "spheres"),
    ("mass along the links", 1.0, 1.0, 1.0, "rods"),
)
"""(name, all masses ×, both lengths ×, m2 alone ×, mass distribution) of the study."""


def robustness_table(variants: Sequence[tuple[str, float, float, float, str]] = VARIANTS,
                     duration: float = 10.0, pushes: bool = True,
                     push_tolerance: float = 0.25) -> list[RobustnessRow]:
    """Default 0.1 m step and the largest hip pushes (forward, backward) for MuJoCo plants
    that differ from the controller's model (:data:`VARIANTS`), all against the controller
    designed for the nominal robot (the node's defaults)."""
    controller = controller_config({})
    design = controller_design(controller)
    base = plant_config({"engine": "mujoco"})
    rate, limits = controller.control_rate_hz, controller.sagittal.acceleration_limits
    rows = []
    for name, masses, lengths, upper, distribution in variants:
        make = mujoco_factory(_scaled(base, masses, lengths, upper), distribution)
        run = closed_loop(make(), design, DEFAULT_STEP, duration, rate, limits)
        tail = run.t >= run.t[-1] - 0.5
        forward = backward = ankle = math.nan
        if pushes:
            ankle = largest_push(make, design, 1.0, high=2.0, tolerance=0.005,
                                     control_rate_hz=rate, limits=limits, kind="ankle")
            forward = largest_push(make, design, 1.0, tolerance=push_tolerance,
                                       control_rate_hz=rate, limits=limits)
            backward = largest_push(make, design, -1.0, tolerance=push_tolerance,
                                        control_rate_hz=rate, limits=limits)
        rows.append(RobustnessRow(
            name=name, metrics=run.metrics, fell=run.fell,
            final_tilt=float(np.max(run.tilt[tail])), final_slip=float(np.max(run.slip)),
            cop_error=float(np.max(np.abs(run.p[tail] - run.p_ref[tail]))),
            push_forward=forward, push_backward=backward, ankle_push_forward=ankle))
    return rows


def markdown(rows: Sequence[RobustnessRow]) -> str:
    """The table of docs/mujoco.md."""
    lines = ["| plant (controller: nominal) | rise [s] | settling 2 % [s] | undershoot [mm] | "
             "CoP error end [mm] | tilt end [deg] | slip max [mm] | hip push fwd [N·s] | "
             "hip push back [N·s] | ankle push fwd [rad/s] |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        m = r.metrics
        if m is None:
            lines.append(f"| {r.name} | fell | | | | | | | | |")
            continue
        lines.append(
            f"| {r.name} | {m.rise_time:.2f} | {m.settling_time:.2f} | "
            f"{1e3 * m.undershoot:.1f} | {1e3 * r.cop_error:.2f} | "
            f"{math.degrees(r.final_tilt):.4f} | {1e3 * r.final_slip:.3f} | "
            f"{r.push_forward:.2f} | {r.push_backward:.2f} | {r.ankle_push_forward:.3f} |")
    return "\n".join(lines)


if __name__ == "__main__":  # python -m zmp_balance.analysis.rigid_body: the docs' table
    print(markdown(robustness_table()))
