"""What decoupling the planes costs (docs/planes.md): the two planar servos on a 3-D robot.

The controller and the point-mass plant treat the sagittal and the lateral plane as two
independent two-mass robots. A real robot is one 3-D chain: here two point masses on two
links, a 2-DOF ankle and a 2-DOF waist (REP 103: roll φ about +x, pitch θ about +y), with the
lower link along R1 e_z, R1 = R_x(φ1) R_y(θ1) (roll next to the foot, then pitch, as on most
humanoid ankles) and the upper link along R2 e_z, R2 = R1 R_x(φ2) R_y(θ2):

    r1 = l1 R1 e_z,   r2 = r1 + l2 R2 e_z,
    p_x = Σ m_i (x_i (z̈_i + g) − z_i ẍ_i) / Σ m_i (z̈_i + g),   p_y likewise with y.

Its ZMP couples the planes: a pitched body rolls its masses on a shorter lever (l cos θ), the
pitch and roll rates both lower z̈, and R_x R_y ≠ R_y R_x. :func:`coupled_run` closes the two
planar LQ servos (each designed on its plane's two-mass model, sampled at ``rate_hz``) around
this robot, and :func:`decoupled_run` around two planar robots (the point-mass plant of
``planes: [sagittal, lateral]``); :func:`coupling_cost` compares their step metrics.
``python -m zmp_balance.analysis.planes`` prints the comparison for the default robot.

When one plane stands still the 3-D ZMP is the other plane's planar ZMP (R_x(0) = I), which
the tests check against ``model.nonlinear_zmp``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from zmp_balance.analysis.simulation import StepMetrics, step_metrics
from zmp_balance.config import controller_config
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import LATERAL_ZMP_SIGN, RobotParameters, nonlinear_zmp
from zmp_balance.control.options import ControllerConfig

__all__ = ["CouplingCost", "coupled_run", "coupled_zmp", "coupling_cost", "decoupled_run",
           "rigid_body_cost", "rigid_body_mjcf", "rigid_body_run"]

_FD = 1e-4
"""Time step [s] of the central difference that gives the masses' accelerations."""


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _positions(robot: RobotParameters, q: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """m1 and m2 positions [m] from the ankle for q = [θ1, θ2, φ1, φ2] (pitch, roll)."""
    theta1, theta2, phi1, phi2 = q
    up = np.array([0.0, 0.0, 1.0])
    r1_rot = _rx(phi1) @ _ry(theta1)
    r1 = robot.l1 * (r1_rot @ up)
    r2 = r1 + robot.l2 * (r1_rot @ _rx(phi2) @ _ry(theta2) @ up)
    return r1, r2


def coupled_zmp(robot: RobotParameters, q: Sequence[float], dq: Sequence[float],
                ddq: Sequence[float]) -> tuple[float, float]:
    """ZMP (x, y) [m] of the 3-D two-link robot at joint angles q = [θ1, θ2, φ1, φ2] with
    rates dq and accelerations ddq (the masses' accelerations by a central difference of
    their positions along q + dq t + ddq t²/2)."""
    q, dq, ddq = (np.asarray(v, dtype=float) for v in (q, dq, ddq))
    h = _FD
    ahead = _positions(robot, q + dq * h + 0.5 * ddq * h * h)
    here = _positions(robot, q)
    behind = _positions(robot, q - dq * h + 0.5 * ddq * h * h)
    g = robot.g
    num_x = num_y = den = 0.0
    for mass, a, r, b in zip((robot.m1, robot.m2), ahead, here, behind, strict=True):
        acc = (a - 2.0 * r + b) / (h * h)
        load = acc[2] + g
        num_x += mass * (r[0] * load - r[2] * acc[0])
        num_y += mass * (r[1] * load - r[2] * acc[1])
        den += mass * load
    return num_x / den, num_y / den


@dataclass(frozen=True)
class Run:
    """Time series of one closed-loop run: t [s], ZMP x and y [m], q (N×4) [rad]."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    q: np.ndarray


def _run(config: ControllerConfig, step: tuple[float, float], duration: float,
         rate_hz: float, physics_rate_hz: float, coupled: bool) -> Run:
    if len(config.planes) != 2:
        raise ValueError("needs planes [sagittal, lateral]")
    sagittal, lateral = config.planes
    laws = [ServoController(two_mass_servo_design(c.robot, c.weights, rate_hz).K,
                            c.acceleration_limits) for c in config.planes]
    h = 1.0 / physics_rate_hz
    every = round(physics_rate_hz / rate_hz)
    steps = round(duration * physics_rate_hz)
    q, dq, u = np.zeros(4), np.zeros(4), np.zeros(4)
    out_t, out_x, out_y, out_q = (np.empty(steps + 1), np.empty(steps + 1),
                                  np.empty(steps + 1), np.empty((steps + 1, 4)))

    def measure(a: np.ndarray) -> tuple[float, float]:
        if coupled:
            return coupled_zmp(sagittal.robot, q, dq, a)
        x = nonlinear_zmp(sagittal.robot, q[0], q[1], dq[0], dq[1], a[0], a[1])
        p = nonlinear_zmp(lateral.robot, q[2], q[3], dq[2], dq[3], a[2], a[3])
        return x, LATERAL_ZMP_SIGN * p

    references = (step[0], LATERAL_ZMP_SIGN * step[1])
    a = np.zeros(4)
    for k in range(steps + 1):
        if k % every == 0:
            x, y = measure(a)
            for i, (law, p, r) in enumerate(zip(laws, (x, LATERAL_ZMP_SIGN * y), references,
                                                strict=True)):
                o = law.step(q[2 * i], q[2 * i + 1], dq[2 * i], dq[2 * i + 1], p, r,
                             every * h if k else 0.0)
                u[2 * i], u[2 * i + 1] = o.u1, o.u2
        a = u.copy()
        out_t[k] = k * h
        out_x[k], out_y[k] = measure(a)
        out_q[k] = q
        q = q + h * dq + 0.5 * h * h * a
        dq = dq + h * a
    return Run(out_t, out_x, out_y, out_q)


def coupled_run(config: ControllerConfig, step: tuple[float, float] = (0.1, 0.03),
                duration: float = 5.0, rate_hz: float = 500.0, physics_rate_hz: float = 1000.0
                ) -> Run:
    """The planar servos of ``config`` (both planes) on the 3-D robot of its sagittal
    parameters, a step of the reference to ``step`` = (x, y) [m] at t = 0."""
    return _run(config, step, duration, rate_hz, physics_rate_hz, coupled=True)


def decoupled_run(config: ControllerConfig, step: tuple[float, float] = (0.1, 0.03),
                  duration: float = 5.0, rate_hz: float = 500.0,
                  physics_rate_hz: float = 1000.0) -> Run:
    """The same servos on two independent planar robots (the point-mass plant's model)."""
    return _run(config, step, duration, rate_hz, physics_rate_hz, coupled=False)


@dataclass(frozen=True)
class CouplingCost:
    """Step metrics of each axis, decoupled and coupled, and the largest ZMP difference [m]."""

    step: tuple[float, float]
    decoupled: tuple[StepMetrics, StepMetrics]
    coupled: tuple[StepMetrics, StepMetrics]
    max_difference: tuple[float, float]


def _cost(step: tuple[float, float], decoupled: Run, coupled: Run) -> CouplingCost:
    metrics = []
    for run in (decoupled, coupled):
        z = np.zeros((run.t.size, 2))
        metrics.append(tuple(step_metrics(run.t, p, z, z, s)
                             for p, s in ((run.x, step[0]), (run.y, step[1]))))
    d, c = decoupled, coupled
    return CouplingCost(step, metrics[0], metrics[1],  # type: ignore[arg-type]
                        (float(np.max(np.abs(c.x - d.x))), float(np.max(np.abs(c.y - d.y)))))


def coupling_cost(config: ControllerConfig, step: tuple[float, float] = (0.1, 0.03),
                  duration: float = 5.0) -> CouplingCost:
    """Both runs of a step to ``step`` (both non-zero) and their metrics."""
    return _cost(step, decoupled_run(config, step, duration),
                 coupled_run(config, step, duration))


def main() -> None:
    """Print the coupling cost of the default robot (both planes the paper's) for a few
    steps of the reference (docs/planes.md): point masses, then MuJoCo rigid bodies."""
    config = controller_config({"planes": ["sagittal", "lateral"]})
    steps = ((0.02, 0.03), (0.05, 0.03), (0.1, 0.03), (0.15, 0.04))
    print("Point masses, 3-D chain (coupled) against the decoupled planes:")
    _table([coupling_cost(config, step) for step in steps])
    print("\nMuJoCo rigid bodies (spheres r = 0.1, 0.15 m), both planes at once (coupled) "
          "against one plane at a time:")
    _table([rigid_body_cost(config, step) for step in steps])


def rigid_body_mjcf(robot: RobotParameters, radii: tuple[float, float], timestep: float) -> str:
    """MJCF of the 3-D two-link robot in MuJoCo: the foot welded to the floor, a 2-DOF ankle
    (roll about +x next to the foot, then pitch about +y: joints listed in that order apply in
    that order, R1 = R_x(φ1) R_y(θ1)) and a 2-DOF waist at m1 (R2 = R1 R_x(φ2) R_y(θ2)); m1
    and m2 solid spheres of ``radii`` at the link tips (I = 2/5 m r²), no armature; an F/T
    sensor on the lower link at the ankle."""
    i1, i2 = (0.4 * m * r * r for m, r in zip((robot.m1, robot.m2), radii, strict=True))
    return f"""<mujoco model="zmp_balance_two_link_3d">
  <option timestep="{timestep!r}" gravity="0 0 {-robot.g!r}"/>
  <worldbody>
    <body name="lower_link" pos="0 0 0">
      <joint name="ankle_roll" type="hinge" axis="1 0 0"/>
      <joint name="ankle_pitch" type="hinge" axis="0 1 0"/>
      <site name="ankle_ft" pos="0 0 0"/>
      <inertial pos="0 0 {robot.l1!r}" mass="{robot.m1!r}"
                diaginertia="{i1!r} {i1!r} {i1!r}"/>
      <body name="upper_link" pos="0 0 {robot.l1!r}">
        <joint name="waist_roll" type="hinge" axis="1 0 0"/>
        <joint name="waist_pitch" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 {robot.l2!r}" mass="{robot.m2!r}"
                  diaginertia="{i2!r} {i2!r} {i2!r}"/>
      </body>
    </body>
  </worldbody>
  <sensor>
    <force name="f" site="ankle_ft"/>
    <torque name="t" site="ankle_ft"/>
  </sensor>
</mujoco>
"""


def rigid_body_run(config: ControllerConfig, step: tuple[float, float] = (0.1, 0.03),
                   duration: float = 5.0, radii: tuple[float, float] = (0.1, 0.15),
                   rate_hz: float = 500.0, physics_rate_hz: float = 1000.0) -> Run:
    """The planar servos of ``config`` on the MuJoCo rigid-body 3-D robot
    (:func:`rigid_body_mjcf`, the sagittal robot parameters, ``radii`` as the MuJoCo engine's
    spheres), the joint accelerations imposed by computed torque (``mj_inverse``), the ZMP
    from the ankle F/T sensor (x = −τ_y / f_z, y = τ_x / f_z, world axes)."""
    import mujoco

    if len(config.planes) != 2:
        raise ValueError("needs planes [sagittal, lateral]")
    sagittal = config.sagittal
    model = mujoco.MjModel.from_xml_string(rigid_body_mjcf(sagittal.robot, radii,
                                                           1.0 / physics_rate_hz))
    data = mujoco.MjData(model)
    # qpos order: ankle_roll, ankle_pitch, waist_roll, waist_pitch; q here: θ1, θ2, φ1, φ2.
    order = [1, 3, 0, 2]
    laws = [ServoController(two_mass_servo_design(c.robot, c.weights, rate_hz).K,
                            c.acceleration_limits) for c in config.planes]
    h = 1.0 / physics_rate_hz
    every = round(physics_rate_hz / rate_hz)
    steps = round(duration * physics_rate_hz)
    site = model.site("ankle_ft").id
    out_t, out_x, out_y, out_q = (np.empty(steps + 1), np.empty(steps + 1),
                                  np.empty(steps + 1), np.empty((steps + 1, 4)))
    u = np.zeros(4)
    references = (step[0], LATERAL_ZMP_SIGN * step[1])

    def apply(a: np.ndarray) -> tuple[float, float]:
        """Torques that give accelerations ``a`` (q order) now; the ZMP they give."""
        data.qacc[order] = a
        mujoco.mj_inverse(model, data)
        data.qfrc_applied[:] = data.qfrc_inverse
        mujoco.mj_forward(model, data)
        rot = data.site_xmat[site].reshape(3, 3)
        force = rot @ data.sensordata[0:3]
        torque = rot @ data.sensordata[3:6]
        # The sensor gives the child's (lower link's) force on the parent: the ground on the
        # robot is minus it.
        fz = -force[2]
        return float(torque[1] / fz), float(-torque[0] / fz)

    x = y = 0.0
    for k in range(steps + 1):
        q, dq = data.qpos[order].copy(), data.qvel[order].copy()
        if k % every == 0:
            for i, (law, p, r) in enumerate(zip(laws, (x, LATERAL_ZMP_SIGN * y), references,
                                                strict=True)):
                o = law.step(q[2 * i], q[2 * i + 1], dq[2 * i], dq[2 * i + 1], p, r,
                             every * h if k else 0.0)
                u[2 * i], u[2 * i + 1] = o.u1, o.u2
        x, y = apply(u)
        out_t[k], out_x[k], out_y[k], out_q[k] = k * h, x, y, q
        mujoco.mj_step(model, data)
    return Run(out_t, out_x, out_y, out_q)


def rigid_body_cost(config: ControllerConfig, step: tuple[float, float] = (0.1, 0.03),
                    duration: float = 5.0, radii: tuple[float, float] = (0.1, 0.15)
                    ) -> CouplingCost:
    """The MuJoCo rigid-body robot stepping both planes at once against one plane at a time
    (x from the step (x, 0), y from (0, y): with the other plane still, the 3-D robot is the
    planar one)."""
    alone_x = rigid_body_run(config, (step[0], 0.0), duration, radii)
    alone_y = rigid_body_run(config, (0.0, step[1]), duration, radii)
    both = rigid_body_run(config, step, duration, radii)
    return _cost(step, Run(alone_x.t, alone_x.x, alone_y.y, alone_x.q), both)


def _table(costs: Sequence[CouplingCost]) -> None:
    print("| step (x, y) [m] | axis | rise dec / coupled [s] | settling dec / coupled [s] | "
          "undershoot dec / coupled [mm] | max ZMP difference [mm] |")
    print("| --- | --- | --- | --- | --- | --- |")

    def settle(m: StepMetrics) -> str:
        return "not settled" if m.settling_time is None else f"{m.settling_time:.3f}"

    for cost in costs:
        step = cost.step
        for i, axis in enumerate("xy"):
            d, c = cost.decoupled[i], cost.coupled[i]
            print(f"| ({step[0]:g}, {step[1]:g}) | {axis} | {d.rise_time:.3f} / "
                  f"{c.rise_time:.3f} | {settle(d)} / {settle(c)} | {1e3 * d.undershoot:.2f} / "
                  f"{1e3 * c.undershoot:.2f} | {1e3 * cost.max_difference[i]:.3f} |")


if __name__ == "__main__":
    main()
