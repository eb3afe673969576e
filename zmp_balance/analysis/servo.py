"""Offline evaluation of the balance loop through servo joints (closed loop, simulated time).

Loop (all ROS-free, the pieces a node would wire): the plant
:func:`~zmp_balance.plants.plant.make_plant` (point masses, servo drives) at
``physics_rate_hz``; every control period T = 1/``control_rate_hz`` the controller reads the
plant's sample (θ, θ̇, the measured ZMP), computes u, the
:class:`~zmp_balance.control.interfaces.SetpointIntegrator` turns u into a setpoint, and the
plant receives it (the drive interpolates it over the next period).
Designs:

* ``paper``: the paper's discrete LQ servo (eq. 7, 10-12) through
  :class:`~zmp_balance.control.law.ServoController`, its u integrated ("plain integration");
* ``servo_inverse``: the same, with the servo's inverse on top of the integrated setpoint
  (``SetpointIntegrator(servo_lead_hz=...)``: r + (2ζ/ω) w + a/ω², w + a/ω);
* ``servo_aware``: :func:`~zmp_balance.control.servo_design.servo_aware_design` through
  :class:`~zmp_balance.control.servo_design.ServoAwareLaw` (it reads the integrator's state).

Figures: the 0.1 m step's rise, settling and undershoot (``step_metrics``); *balances*: the
true ZMP never leaves ``support_interval`` (a real foot would tip), no joint reaches a position
limit, and the ZMP ends within 2 % of the step; the largest push recovered: a velocity impulse
Δθ̇1 [rad/s] at t = 0.5 s with p_ref = 0, recovered when the ZMP stays in the support interval,
no joint hits a limit and |p| < 5 mm at the end (bisection to 0.001 rad/s).

``python -m zmp_balance.analysis.servo`` prints the table of docs/command_interfaces.md.
"""

from __future__ import annotations

import argparse
import math
import random
from dataclasses import dataclass
from typing import Any

import numpy as np

from zmp_balance.analysis.simulation import StepMetrics, step_metrics
from zmp_balance.config import plant_config
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.interfaces import InterfaceLimits, SetpointIntegrator
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import RobotParameters
from zmp_balance.control.servo_design import ServoAwareLaw, servo_aware_design
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.plant import make_plant

__all__ = ["LoopResult", "largest_push", "lowest_bandwidth", "main", "simulate_servo_loop"]

DESIGNS = ("paper", "servo_inverse", "servo_aware")


@dataclass
class LoopResult:
    """t, θ (N×2), u (N×2, the acceleration command), setpoint (N×2), p (true ZMP), p_ref on
    the control grid; ``balanced`` (see the module docstring), ``metrics`` for a step."""

    t: np.ndarray
    theta: np.ndarray
    u: np.ndarray
    setpoint: np.ndarray
    p: np.ndarray
    p_ref: np.ndarray
    balanced: bool
    hit_limit: bool
    left_support: bool
    metrics: StepMetrics | None
    clipped: int


def _plant_config(robot: RobotParameters, acceleration_limits: tuple[float, float],
                  physics_rate_hz: float, **drive: Any) -> PlantConfig:
    return plant_config({
        "robot.m1": robot.m1, "robot.m2": robot.m2, "robot.l1": robot.l1,
        "robot.l2": robot.l2, "robot.g": robot.g, "physics_rate_hz": physics_rate_hz,
        "acceleration_limits": list(acceleration_limits), "command_timeout": 10.0, **drive})


def simulate_servo_loop(design: str = "paper", interface: str = "position",
                        bandwidth_hz: float = 10.0, *, step: float = 0.1, push: float = 0.0,
                        duration: float = 8.0, control_rate_hz: float = 500.0,
                        physics_rate_hz: float = 2000.0, damping_ratio: float = 0.7,
                        leak_time_constant: float = 1.0,
                        acceleration_limits: tuple[float, float] = (10.0, 30.0),
                        servo_acceleration_limits: tuple[float, float] = (50.0, 100.0),
                        velocity_limits: tuple[float, float] = (2.0, 4.0),
                        robot: RobotParameters | None = None,
                        input_weight: float = 1.0, setpoint_weight: float = 0.0,
                        interpolation: str = "linear", interpolation_period: float = 0.0,
                        jitter: float = 0.0, seed: int = 0,
                        design_bandwidth_hz: float | None = None) -> LoopResult:
    """One closed-loop run: a ``step`` [m] of p_ref at t = 0 (0: none) or a ``push`` [rad/s]
    of θ̇1 at t = 0.5 s. ``acceleration_limits`` bound the controller's u (and the
    integrator), ``servo_acceleration_limits`` the drive (torque / inertia),
    ``velocity_limits`` the setpoints' velocity. ``jitter`` [s]:
    each setpoint arrives a seeded uniform [0, jitter) after its period starts (on the physics
    grid). ``design_bandwidth_hz``: the bandwidth the servo-aware design assumes (default: the
    plant's), to measure what a wrong servo model costs."""
    if design not in DESIGNS:
        raise ValueError(f"design = {design!r}: must be one of {', '.join(DESIGNS)}")
    robot = robot or RobotParameters()
    config = _plant_config(robot, servo_acceleration_limits, physics_rate_hz, **{
        "command_interface": interface, "servo.bandwidth_hz": [bandwidth_hz, bandwidth_hz],
        "servo.damping_ratio": damping_ratio, "servo.interpolation": interpolation,
        "servo.interpolation_period": interpolation_period})
    plant = make_plant(config)
    limits = InterfaceLimits(position=config.sagittal.position_limits, velocity=velocity_limits,
                             acceleration=acceleration_limits)
    assumed = bandwidth_hz if design_bandwidth_hz is None else design_bandwidth_hz
    lead = (assumed, assumed) if design == "servo_inverse" and interface != "acceleration" else None
    integrator = SetpointIntegrator(interface, limits, leak_time_constant, lead, damping_ratio)
    if design in ("paper", "servo_inverse"):
        lq = two_mass_servo_design(robot, rate_hz=control_rate_hz)
        law = ServoController(lq.K, acceleration_limits)
    else:
        lq, model = servo_aware_design(robot, interface, assumed, damping_ratio,
                                       leak_time_constant, rate_hz=control_rate_hz,
                                       input_weight=input_weight,
                                       setpoint_weight=setpoint_weight)
        aware = ServoAwareLaw(lq, model, acceleration_limits)
    ratio = round(physics_rate_hz / control_rate_hz)
    if abs(physics_rate_hz / control_rate_hz - ratio) > 1e-9 or ratio < 1:
        raise ValueError("physics_rate_hz must be a whole multiple of control_rate_hz")
    periods = round(duration * control_rate_hz)
    dt = 1.0 / control_rate_hz
    t_log = np.empty(periods)
    th_log = np.empty((periods, 2))
    u_log = np.empty((periods, 2))
    s_log = np.empty((periods, 2))
    p_log = np.empty(periods)
    r_log = np.empty(periods)
    low, high = config.sagittal.support_interval
    lo1, hi1, lo2, hi2 = config.sagittal.position_limits
    pushed = push == 0.0
    rng = random.Random(seed)
    hit_limit = left_support = False
    for k in range(periods):
        now = k * dt
        if not pushed and now >= 0.5:
            plant.push_joints(0, (push, 0.0))
            pushed = True
        sample = plant.sample()
        joints = (*sample.positions, *sample.velocities)
        zmp, zmp_true = sample.zmp[0], sample.zmp_true[0]
        p_ref = step if step else 0.0
        if k == 0:
            integrator.reinitialise(*joints)
        if design != "servo_aware":
            out = law.step(*joints, zmp, p_ref, dt if k else 0.0)
            u1, u2 = out.u1, out.u2
        else:
            if interface == "position":
                state = (*integrator.position, *integrator.velocity)
            else:
                state = tuple(integrator.velocity)
            u1, u2, _ = aware.step(joints, state, zmp, p_ref, dt if k else 0.0)
        sp = integrator.update(u1, u2, dt, joints)
        arrival = now
        if jitter:
            arrival = now + rng.uniform(0.0, jitter)
            plant.advance_to(arrival)
        plant.command(sp.values, arrival)
        t_log[k], th_log[k], u_log[k], s_log[k] = now, joints[:2], (u1, u2), sp.values
        p_log[k], r_log[k] = zmp_true, p_ref
        if not math.isfinite(zmp_true) or abs(joints[0]) > 10.0:
            break
        left_support = left_support or not low < zmp_true < high
        hit_limit = hit_limit or not (lo1 < joints[0] < hi1 and lo2 < joints[1] < hi2)
        plant.advance_to(now + dt)
    else:
        k = periods
    t_log, th_log, u_log, s_log = t_log[:k], th_log[:k], u_log[:k], s_log[:k]
    p_log, r_log = p_log[:k], r_log[:k]
    finished = k == periods
    metrics = None
    if step and finished:
        metrics = step_metrics(t_log, p_log, th_log, u_log, step)
        settled = abs(p_log[-1] - step) < 0.02 * abs(step)
    else:
        settled = finished and abs(p_log[-1]) < 0.005
    balanced = finished and settled and not left_support and not hit_limit
    clipped = (integrator.counters.velocity_clipped + integrator.counters.position_clipped)
    return LoopResult(t_log, th_log, u_log, s_log, p_log, r_log, balanced, hit_limit,
                      left_support, metrics, clipped)


def largest_push(design: str, interface: str, bandwidth_hz: float, high: float = 1.0,
                 resolution: float = 0.001, **kw) -> float:
    """Largest Δθ̇1 [rad/s] (to ``resolution``) whose push the loop recovers from; 0 if none.

    Bisection: assumes recovery is monotone in the push (checked at the bracket ends only).
    """
    def ok(size: float) -> bool:
        return simulate_servo_loop(design, interface, bandwidth_hz, step=0.0, push=size,
                                   duration=4.0, **kw).balanced
    lo, hi = 0.0, high
    if ok(hi):
        return hi
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def lowest_bandwidth(design: str, interface: str, low: float = 0.1, high: float = 50.0,
                     rel: float = 0.05, **kw) -> float:
    """Lowest servo bandwidth [Hz] (to ``rel`` relative) at which the 0.1 m step balances
    (bisection on log f; nan if it fails at ``high``)."""
    def ok(f: float) -> bool:
        try:
            return simulate_servo_loop(design, interface, f, **kw).balanced
        except Exception:  # no stabilising design at this bandwidth: does not balance
            return False
    if not ok(high):
        return math.nan
    if ok(low):
        return low
    while high / low > 1.0 + rel:
        mid = math.sqrt(low * high)
        low, high = (low, mid) if ok(mid) else (mid, high)
    return high


def _fmt(x: float, unit: str = "", digits: int = 2) -> str:
    if x is None or not math.isfinite(x):
        return "—"
    return f"{x:.{digits}f}{unit}"


def _yes(run: LoopResult) -> str:
    return "yes" if run.balanced else "no"


def table(bandwidths: tuple[float, ...] = (5.0, 10.0, 20.0, 50.0),
          interfaces: tuple[str, ...] = ("velocity", "position"), pushes: bool = True,
          jitter: float = 5e-4) -> str:
    """The markdown tables of docs/command_interfaces.md."""
    rows = ["| interface | design | servo f [Hz] | balances | rise [s] | settling [s] | "
            "undershoot [mm] | largest push Δθ̇1 [rad/s] | balances with "
            f"{1000 * jitter:g} ms jitter | servo model ×0.7 / ×1.4 |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    ideal = simulate_servo_loop("paper", "acceleration", 1.0)
    m = ideal.metrics
    push = largest_push("paper", "acceleration", 1.0) if pushes else math.nan
    rows.append(f"| acceleration (ideal) | paper | — | {_yes(ideal)} | "
                f"{_fmt(m.rise_time)} | {_fmt(m.settling_time)} | "
                f"{_fmt(1000 * m.undershoot, digits=1)} | {_fmt(push, digits=3)} | — | — |")
    for interface in interfaces:
        for design in DESIGNS:
            for f in bandwidths:
                run = simulate_servo_loop(design, interface, f)
                m = run.metrics
                push = largest_push(design, interface, f) if pushes else math.nan
                jittered = _yes(simulate_servo_loop(design, interface, f, jitter=jitter))
                if design != "paper":
                    wrong = " / ".join(_yes(simulate_servo_loop(
                        design, interface, f, design_bandwidth_hz=k * f)) for k in (0.7, 1.4))
                else:
                    wrong = "n/a (no servo model)"
                rows.append(
                    f"| {interface} | {design} | {f:g} | {_yes(run)} | "
                    f"{_fmt(m.rise_time if m else math.nan)} | "
                    f"{_fmt(m.settling_time if m else math.nan)} | "
                    f"{_fmt(1000 * m.undershoot if m else math.nan, digits=1)} | "
                    f"{_fmt(push, digits=3)} | {jittered} | {wrong} |")
    lows = ["", "| interface | design | lowest servo f that balances the step [Hz] |",
            "| --- | --- | --- |"]
    for interface in interfaces:
        for design in DESIGNS:
            low = lowest_bandwidth(design, interface, low=0.1)
            text = "≤ 0.1 (the search's lower end)" if low == 0.1 else _fmt(low, digits=2)
            lows.append(f"| {interface} | {design} | {text} |")
    return "\n".join(rows + lows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-push", action="store_true", help="skip the push bisection")
    parser.add_argument("--bandwidths", type=float, nargs="+", default=[5.0, 10.0, 20.0, 50.0])
    args = parser.parse_args(argv)
    print(table(tuple(args.bandwidths), pushes=not args.no_push))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
