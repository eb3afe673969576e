"""Offline evaluation of support-aware balance (ROS-free, closed loop in simulated time).

Pushes at the hip, the ankle-strategy capture-point limit, and how far the ZMP goes past the
foot, for the LQ servo (:class:`~zmp_balance.control.law.ServoController`) and the support MPC
(:class:`~zmp_balance.control.mpc.SupportMpc`). ``python -m zmp_balance.analysis.support``
prints the table of docs/support_constraints.md.

A push at the hip. A horizontal impulse J [N·s] at m1 (the hip, height l1) with the joints free
during the impact (finite joint torques do no impulsive work) changes the joint rates by
Δq̇ = M(q)⁻¹ Jₕᵀ J, M the two point masses' mass matrix, Jₕ = ∂x₁/∂q. Upright,

    M = [[m1 l1² + m2 L², m2 l2 L], [m2 l2 L, m2 l2²]],  L = l1 + l2,  Jₕ = [l1, 0],

so Δθ̇1 = J / (m1 l1), Δθ̇2 = −(L / l2) Δθ̇1: m2 does not move (the pin at m1 passes no
horizontal impulse to a point mass on a massless link), m1 gets J / m1 and the CoM J / (m1 + m2).

The ankle-strategy capture-point limit (LIPM). With the ZMP held at the toe x_t, the CoM
x_c obeys ẍ_c = ω² (x_c − x_t), ω = sqrt(g / z_c); it comes to rest over the toe only if the
capture point x_c + ẋ_c / ω stays at or behind it, i.e. ẋ_c <= ω (x_t − x_c). Upright
(x_c = 0), the largest forward hip push recovered by the ankle alone is
J_fwd = (m1 + m2) ω x_t and backward J_bwd = (m1 + m2) ω |x_h|: 38.7 N·s and 9.7 N·s for the
default robot (z_c = 1.286 m, foot −0.05 .. 0.2 m). The upper body (hip strategy) can add a
little to it; the LQ servo, which does not know the foot, gets much less.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from zmp_balance.config import plant_config as _plant_config
from zmp_balance.config.schema import SCHEMA_BY_NAME
from zmp_balance.control.design import LqDesign, two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import RobotParameters, hip_push_velocity
from zmp_balance.control.mpc import SupportMpc
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.plant import Plant, make_plant

__all__ = [
    "PushRun",
    "capture_point_limit",
    "com_height",
    "evaluate",
    "hip_push_velocity",
    "largest_recovered_push",
    "make_controller",
    "mujoco_largest_push",
    "mujoco_push_run",
    "rigid_body_capture_point_limit",
    "run_closed_loop",
]

MODES = ("lq", "mpc")

JOINT_BOUNDS = tuple(SCHEMA_BY_NAME["mpc.joint_bounds"].default)
"""Joint angles [rad] the MPC keeps its prediction in (the ``mpc.joint_bounds`` default): where
the linear ZMP (eq. 7) is still within a few mm of the nonlinear one, well inside the plant's
joint_position_limits."""


def com_height(robot: RobotParameters) -> float:
    """z_c [m] of the two point masses upright."""
    return (robot.m1 * robot.l1 + robot.m2 * (robot.l1 + robot.l2)) / robot.total_mass


def capture_point_limit(robot: RobotParameters, support_interval: tuple[float, float]
                        ) -> tuple[float, float]:
    """(forward, backward) ankle-strategy limits [N·s] of a hip push (module docstring)."""
    omega = math.sqrt(robot.g / com_height(robot))
    heel, toe = support_interval
    return robot.total_mass * omega * toe, robot.total_mass * omega * -heel


@dataclass
class PushRun:
    """One closed-loop run on the physics grid: t [s], p (true ZMP [m]), tilt φ [rad];
    ``fallen``; ``recovered`` (not fallen, the foot flat over the last second, joint rates
    below 0.2 rad/s and the ZMP within 5 mm of its reference at the end); ``excursion``:
    largest distance [m] of the ZMP past the support interval (0 on the tipping plant, where
    the ZMP is clamped: there the tilt tells); ``fallbacks``, ``active``
    (SupportMpc's counters, 0 for the LQ servo); ``p_final`` [m]."""

    t: np.ndarray
    p: np.ndarray
    tilt: np.ndarray
    fallen: bool
    recovered: bool
    excursion: float
    max_tilt: float
    p_final: float
    fallbacks: int
    active: int


def make_controller(mode: str, design: LqDesign, config: PlantConfig,
                    zmp_margin: float = SCHEMA_BY_NAME["mpc.zmp_margin"].default,
                    **mpc_options) -> ServoController | SupportMpc:
    """The LQ servo ('lq') or the support MPC ('mpc') with the plant's limits and foot."""
    plane = config.sagittal
    if mode == "lq":
        return ServoController(design.K, plane.acceleration_limits)
    if mode == "mpc":
        options = {"robot": plane.robot, "joint_bounds": JOINT_BOUNDS} | mpc_options
        return SupportMpc.one_plane(design, plane.support_interval, plane.acceleration_limits,
                                    zmp_margin=zmp_margin, **options)
    raise ValueError(f"mode = {mode!r}: must be one of {', '.join(MODES)}")


def clamp_reference(value: float, support: tuple[float, float], margin: float) -> float:
    """The controller's reference clamp: support_interval shrunk by reference_margin."""
    return min(max(value, support[0] + margin), support[1] - margin)


def run_closed_loop(controller: ServoController | SupportMpc, plant: Plant,
                    reference: Callable[[float], float], duration: float, rate_hz: float,
                    push: float | None = None, push_time: float = 0.5,
                    reference_margin: float = 0.01) -> PushRun:
    """Controller at ``rate_hz`` on ``plant`` (physics at its own rate, a whole multiple),
    references clamped as the node does, a hip impulse ``push`` [N·s] at ``push_time``."""
    config = plant.config
    ratio = config.physics_rate_hz / rate_hz
    every = round(ratio)
    if every < 1 or abs(ratio - every) > 1e-9 * ratio:
        raise ValueError("physics_rate_hz must be a whole multiple of rate_hz")
    dt = 1.0 / rate_hz
    periods = round(duration * rate_hz)
    n = periods * every
    t, p, tilt = np.empty(n), np.empty(n), np.zeros(n)
    support = config.sagittal.support_interval
    pushed = push is None
    i = 0
    r = 0.0
    for k in range(periods):
        now = k * dt
        if not pushed and now >= push_time - 1e-12:
            plant.push_joints(0, hip_push_velocity(config.sagittal.robot, push))
            pushed = True
        s = plant.sample()
        r = clamp_reference(reference(now), support, reference_margin)
        (theta1, theta2), (dtheta1, dtheta2) = s.positions[:2], s.velocities[:2]
        out = controller.step(theta1, theta2, dtheta1, dtheta2, s.zmp[0], r, dt if k else 0.0)
        plant.command((out.u1, out.u2), now)
        for _ in range(every):
            plant.step()
            m = plant.measure()
            t[i] = plant.time
            p[i] = m.zmp[0]
            tilt[i] = m.foot.tilt
            i += 1
    fallen = plant.fallen
    excursion = float(max(0.0, np.max(p - support[1]), np.max(support[0] - p)))
    last_second = t >= t[-1] - 1.0
    flat = bool(np.all(tilt[last_second] == 0.0))
    rates = plant.measure().velocities
    slow = abs(rates[0]) < 0.2 and abs(rates[1]) < 0.2
    recovered = not fallen and flat and slow and abs(p[-1] - r) < 0.005
    counters = getattr(controller, "counters", None)
    return PushRun(t=t, p=p, tilt=tilt, fallen=fallen, recovered=recovered, excursion=excursion,
                   max_tilt=float(np.max(np.abs(tilt))), p_final=float(p[-1]),
                   fallbacks=counters.fallbacks if counters else 0,
                   active=counters.active if counters else 0)


def plant_config(**overrides) -> PlantConfig:
    """The plant simulator's defaults (nonlinear ZMP, 1 kHz physics) with ``overrides``."""
    return _plant_config(overrides)


def push_run(mode: str, impulse: float, rate_hz: float = 500.0, tipping: bool = True,
             duration: float = 6.0, design: LqDesign | None = None,
             config: PlantConfig | None = None, **mpc_options) -> PushRun:
    """A hip push [N·s] (negative: backward) at 0.5 s with p_ref = 0."""
    config = config or plant_config()
    design = design or two_mass_servo_design(config.sagittal.robot, rate_hz=rate_hz)
    controller = make_controller(mode, design, config, **mpc_options)
    plant = make_plant(replace(config, tipping=tipping))
    return run_closed_loop(controller, plant, lambda _t: 0.0, duration, rate_hz,
                           push=impulse)


def largest_recovered_push(mode: str, direction: float, upper: float, rate_hz: float = 500.0,
                           resolution: float = 0.5, log: list | None = None,
                           **options) -> float:
    """Largest hip impulse [N·s] in ``direction`` (+1 forward, −1 backward) such that every push
    on the grid resolution, 2 resolution, ... up to it is recovered on the tipping plant (a
    scan, not a bisection: recovery need not be monotonic in the impulse); at most ``upper``.
    ``log`` gets (impulse, recovered, fallbacks) of every run."""
    design = two_mass_servo_design(plant_config().robot, rate_hz=rate_hz)
    recovered = 0.0
    impulse = resolution
    while impulse <= upper + 1e-9:
        run = push_run(mode, direction * impulse, rate_hz, design=design, **options)
        if log is not None:
            log.append((direction * impulse, run.recovered, run.fallbacks))
        if not run.recovered:
            break
        recovered = impulse
        impulse += resolution
    return recovered


def reference_run(mode: str, value: float, tipping: bool, rate_hz: float = 500.0,
                  duration: float = 5.0, **options) -> PushRun:
    """A step of the reference to ``value`` [m] at t = 0 (clamped as the node does)."""
    config = plant_config()
    design = two_mass_servo_design(config.sagittal.robot, rate_hz=rate_hz)
    controller = make_controller(mode, design, config, **options)
    plant = make_plant(replace(config, tipping=tipping))
    return run_closed_loop(controller, plant, lambda _t: value, duration, rate_hz)


def rigid_body_capture_point_limit(config: PlantConfig | None = None) -> tuple[float, float]:
    """(forward, backward) ankle-strategy limits [N·s] of a hip push for the MuJoCo robot of
    ``config`` (default: the generated default robot), as :func:`capture_point_limit` but with
    the rigid bodies: J = v⁻¹ ω (x_toe − x_c) forward and v⁻¹ ω (x_c − x_heel) backward, where
    x_c, z_c are the whole model's CoM (foot included) after settling, ω = sqrt(g / z_c), and
    v the CoM velocity that a 1 N·s hip push gives (``Plant.push_hip`` through one
    physics step, the foot on the floor): the link inertias and the drives' armature make it
    differ from the point masses' 1 / (m1 + m2)."""
    import mujoco

    config = config or plant_config(engine="mujoco")
    plant = make_plant(config)
    physics = plant.physics
    model, data = physics.model, physics.data  # type: ignore[attr-defined]
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    x_c = float(data.subtree_com[0][0]) - float(physics.origin[0])  # type: ignore[attr-defined]
    z_c = float(data.subtree_com[0][2])
    v0 = float(data.subtree_linvel[0][0])
    plant.command((0.0, 0.0), plant.time)
    plant.push_hip(0, 1.0)
    plant.step()
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    v = float(data.subtree_linvel[0][0]) - v0
    omega = math.sqrt(config.sagittal.robot.g / z_c)
    heel, toe = config.sagittal.support_interval
    return omega * (toe - x_c) / v, omega * (x_c - heel) / v


def mujoco_push_run(mode: str, impulse: float, rate_hz: float = 500.0, settle: float = 4.0,
                    design: LqDesign | None = None, config: PlantConfig | None = None,
                    **mpc_options):
    """One hip push [N·s] (negative: backward) at 0.5 s on the MuJoCo engine (the generated
    default robot, the foot free on the floor), p_ref = 0, for ``settle`` s after it:
    (``rigid_body.ClosedLoopRun``, the controller)."""
    from zmp_balance.analysis.rigid_body import Push, closed_loop, mujoco_factory
    from zmp_balance.control.reference import ReferenceProfile

    config = config or plant_config(engine="mujoco")
    design = design or two_mass_servo_design(config.sagittal.robot, rate_hz=rate_hz)
    controller = make_controller(mode, design, config, **mpc_options)
    run = closed_loop(mujoco_factory(config)(), design, ReferenceProfile("constant", value=0.0),
                      0.5 + settle, rate_hz, config.sagittal.acceleration_limits,
                      [Push(0.5, hip=impulse)], controller=controller)
    return run, controller


def mujoco_largest_push(mode: str, direction: float, upper: float, rate_hz: float = 500.0,
                        resolution: float = 1.0, settle: float = 4.0,
                        log: list | None = None, **mpc_options) -> float:
    """As :func:`largest_recovered_push` on the MuJoCo engine (:func:`mujoco_push_run`): a grid
    scan of hip pushes (``Plant.push_hip``) at 0.5 s, recovered as
    ``rigid_body.recovered`` says (never fell; over the last 0.5 s the CoP within 5 mm of the
    reference 0 and the sole within 0.5 deg of flat), ``settle`` s after."""
    from zmp_balance.analysis.rigid_body import recovered

    config = plant_config(engine="mujoco")
    design = two_mass_servo_design(config.sagittal.robot, rate_hz=rate_hz)
    best = 0.0
    impulse = resolution
    while impulse <= upper + 1e-9:
        run, controller = mujoco_push_run(mode, direction * impulse, rate_hz, settle, design,
                                          config, **mpc_options)
        ok = recovered(run)
        if log is not None:
            log.append((direction * impulse, ok, getattr(controller, "counters", None)))
        if not ok:
            break
        best = impulse
        impulse += resolution
    return best


def evaluate(rate_hz: float = 500.0, resolution: float = 0.5) -> list[dict[str, object]]:
    """Rows of the table in docs/support_constraints.md."""
    config = plant_config()
    forward, backward = capture_point_limit(config.sagittal.robot, config.sagittal.support_interval)
    rows: list[dict[str, object]] = []
    for mode in MODES:
        row: dict[str, object] = {"mode": mode}
        log: list = []
        fwd = largest_recovered_push(mode, 1.0, 1.5 * forward, rate_hz, resolution, log)
        bwd = largest_recovered_push(mode, -1.0, 2.5 * backward, rate_hz, resolution, log)
        fallbacks = sum(entry[2] for entry in log)
        row["push_fwd"], row["push_bwd"] = fwd, bwd
        row["frac_fwd"], row["frac_bwd"] = fwd / forward, bwd / backward
        for name, value in (("step", 0.1), ("beyond", 0.3)):
            bolted = reference_run(mode, value, tipping=False, rate_hz=rate_hz)
            tipped = reference_run(mode, value, tipping=True, rate_hz=rate_hz)
            fallbacks += bolted.fallbacks + tipped.fallbacks
            row[f"{name}_excursion"] = bolted.excursion
            row[f"{name}_tilt"] = tipped.max_tilt
            row[f"{name}_final"] = tipped.p_final
        for name, impulse in (("push20", 20.0), ("push_back7", -7.0)):
            bolted = push_run(mode, impulse, rate_hz, tipping=False)
            tipped = push_run(mode, impulse, rate_hz, tipping=True)
            row[f"{name}_excursion"] = bolted.excursion
            row[f"{name}_tilt"] = tipped.max_tilt
            row[f"{name}_fallen"] = tipped.fallen
            fallbacks += bolted.fallbacks + tipped.fallbacks
        row["fallbacks"], row["runs"] = fallbacks, len(log) + 8
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m zmp_balance.analysis.support",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=500.0, help="control rate [Hz]")
    parser.add_argument("--resolution", type=float, default=0.5,
                        help="grid step of the push scan [N*s]")
    parser.add_argument("--mujoco", action="store_true",
                        help="only the push scan on the MuJoCo engine (1 N*s grid)")
    args = parser.parse_args(argv)
    config = plant_config()
    forward, backward = capture_point_limit(config.sagittal.robot, config.sagittal.support_interval)
    print(f"capture-point limit (ankle strategy) of a hip push: forward {forward:.2f} N*s, "
          f"backward {backward:.2f} N*s (z_com {com_height(config.sagittal.robot):.4f} m)")
    if args.mujoco:
        rigid_fwd, rigid_bwd = rigid_body_capture_point_limit()
        print(f"rigid-body capture-point limit (MuJoCo model, link inertias and armature): "
              f"forward {rigid_fwd:.2f} N*s, backward {rigid_bwd:.2f} N*s")
        print("| engine | mode | largest fwd push [N·s] (of point-mass / rigid-body limit) "
              "| largest bwd push [N·s] (of point-mass / rigid-body limit) | LQ fallbacks |")
        print("|---|---|---|---|---|")
        for mode in MODES:
            log: list = []
            fwd = mujoco_largest_push(mode, 1.0, 1.5 * forward, args.rate, log=log)
            bwd = mujoco_largest_push(mode, -1.0, 3.0 * backward, args.rate, log=log)
            fallbacks = sum(c.fallbacks for _, _, c in log if c is not None)
            print(f"| mujoco | {mode} | {fwd:.1f} ({fwd / forward:.0%} / {fwd / rigid_fwd:.0%}) "
                  f"| {bwd:.1f} ({bwd / backward:.0%} / {bwd / rigid_bwd:.0%}) "
                  f"| {fallbacks} in {len(log)} runs |", flush=True)
        return 0
    rows = evaluate(args.rate, args.resolution)
    print("| mode | largest fwd push [N·s] (fraction) | largest bwd push [N·s] (fraction) "
          "| 0.1 m step: past foot [mm] / tilt [mrad] / final ZMP [m] "
          "| ref 0.3 m: past foot [mm] / tilt [mrad] / final ZMP [m] "
          "| +20 N·s: past foot [mm] / tilt [mrad] / fallen "
          "| −7 N·s: past foot [mm] / tilt [mrad] / fallen |")
    print("|---|---|---|---|---|---|---|")
    for row in rows:
        cells = [str(row["mode"]),
                 f"{row['push_fwd']:.1f} ({row['frac_fwd']:.0%})",
                 f"{row['push_bwd']:.1f} ({row['frac_bwd']:.0%})"]
        for name in ("step", "beyond"):
            cells.append(f"{1e3 * row[f'{name}_excursion']:.1f} / "
                         f"{1e3 * row[f'{name}_tilt']:.1f} / {row[f'{name}_final']:.4f}")
        for name in ("push20", "push_back7"):
            cells.append(f"{1e3 * row[f'{name}_excursion']:.1f} / "
                         f"{1e3 * row[f'{name}_tilt']:.1f} / "
                         f"{'yes' if row[f'{name}_fallen'] else 'no'}")
        print("| " + " | ".join(cells) + " |")
    for row in rows:
        print(f"{row['mode']}: {row['fallbacks']} LQ fallbacks in {row['runs']} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
