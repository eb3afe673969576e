"""The LQ servo designed through the joint servos (ROS-free).

The paper's design (eq. 7, 10-12) takes u = θ̈ as the input. Behind a velocity or position
interface, u is only the acceleration the :class:`~zmp_balance.control.interfaces.
SetpointIntegrator` integrates into setpoints; the joint follows through its servo. Here the
servo's closed loop and the integrator (leak included) are put into the model the same
output-weighted LQ is designed on (:func:`zmp_balance.control.design.augment_servo`,
``lq_servo`` / ``discrete_lq_servo``).

Model. Per joint, ω = 2π f, ζ the position loop's damping, τ the integrator's leak, u the
setpoint acceleration (the LQ input). Position interface, state x_s = [θ, θ̇, r, w] (each a
2-vector, Ω = diag ω, Z = diag ζ):

    θ̈ = Ω² (r − θ) − 2 Z Ω θ̇               (the drive's PD, no model inside)
    ṙ = w − (r − θ)/τ,   ẇ = u − (w − θ̇)/τ  (the integrator, continuous form)

    A = [[0, I, 0, 0], [−Ω², −2ZΩ, Ω², 0], [I/τ, 0, −I/τ, I], [0, I/τ, 0, −I/τ]],
    B = [0; 0; 0; I].

Velocity interface, x_s = [θ, θ̇, w]: θ̈ = Ω (w − θ̇), ẇ = u − (w − θ̇)/τ,

    A = [[0, I, 0], [0, −Ω, Ω], [0, I/τ, −I/τ]],   B = [0; 0; I].

The ZMP of eq. (7), p = C1 θ + D θ̈, with θ̈ = F x_s now a function of the state
(F = [−Ω², −2ZΩ, Ω², 0] resp. [0, −Ω, Ω]):

    C = [C1, 0, ...] + D F,   D_p = 0.

The servo removes the feedthrough: u reaches p through the servo's two (one) poles, so p's
zeros now depend on the servo as well as on the robot. eq. (10) then appends z = ∫(p_ref − p),
v = ∫θ2 as for the paper's design, and x = [x_s, z, v].

Cost. The paper's J = ∫ p W p + xᵀ Q̃ x + θ̈ᵀ R̃ θ̈ dt with its own W, Q̃ (on θ, θ̇, z, v) and
R̃ (on θ̈). With θ̈ = F x_s the θ̈ term becomes the state weight Fᵀ R̃ F, and u (the setpoint
acceleration) gets a weight ρ R̃ so that R = ρ R̃ > 0 (eq. 12 then holds: the cost matrix is
a sum of PSD terms). ``setpoint_weight`` q_s weighs r − θ (position) or w − θ̇ (velocity), the
servo's tracking error, so the design does not ask the servo for more than it can give. The
same :func:`~zmp_balance.control.design.lq_servo` / ``discrete_lq_servo`` then solve it.

Measured (docs/command_interfaces.md): on its nominal model this design balances to 0.1 Hz and
settles faster than the paper's (2.84-2.90 s), but on the position interface, designed for
0.7 times the servo's bandwidth, it diverges at 10 Hz and above. The servo lead of
:class:`~zmp_balance.control.interfaces.SetpointIntegrator` (the servo's inverse on top of the
paper's design) is the more robust answer and the recommended one.

Left out of the model: the drive's interpolation (one control period of delay, 3.6° of phase
at 5 Hz for 500 Hz setpoints), the acceleration limit, and the nonlinear ZMP; the evaluation
(:mod:`zmp_balance.analysis.servo`) runs against the plant that has them.

:class:`ServoAwareLaw` is the law in run-time form: u = −K x with x from the measured joint,
the integrator's own setpoint state and z, v integrated over the real elapsed time with
conditional integration (as :class:`~zmp_balance.control.law.ServoController`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from zmp_balance.control.design import (
    LqDesign,
    LqWeights,
    augment_servo,
    discrete_lq_servo,
    lq_servo,
)
from zmp_balance.control.model import LinearSystem, RobotParameters, two_mass_output_matrices
from zmp_balance.errors import ParameterError

__all__ = [
    "ServoAwareLaw",
    "ServoModel",
    "servo_aware_design",
    "servo_aware_weights",
    "servo_model",
]


@dataclass(frozen=True)
class ServoModel:
    """The robot through its servos: ``system`` (x_s → p), ``F`` (θ̈ = F x_s), ``names``."""

    system: LinearSystem
    F: np.ndarray
    names: tuple[str, ...]
    interface: str


def _omega(bandwidth_hz: float | Sequence[float]) -> np.ndarray:
    bw = np.atleast_1d(np.asarray(bandwidth_hz, dtype=float))
    if bw.size == 1:
        bw = np.repeat(bw, 2)
    if bw.shape != (2,) or not np.all(np.isfinite(bw)) or np.any(bw <= 0.0):
        raise ParameterError("servo.bandwidth_hz", bandwidth_hz, "must be > 0 Hz per joint")
    return 2.0 * np.pi * bw


def servo_model(robot: RobotParameters, interface: str, bandwidth_hz: float | Sequence[float],
                damping_ratio: float = 0.7, leak_time_constant: float = 1.0) -> ServoModel:
    """The linear model of the module docstring (x_s → p, input u = setpoint acceleration)."""
    omega = np.diag(_omega(bandwidth_hz))
    zeta = float(damping_ratio)
    if not (math.isfinite(zeta) and zeta > 0.0):
        raise ParameterError("servo.damping_ratio", damping_ratio, "must be > 0")
    tau = float(leak_time_constant)
    if not tau > 0.0:
        raise ParameterError("setpoint_leak_time_constant", leak_time_constant,
                             "must be > 0 s (inf: no leak)")
    leak = 0.0 if math.isinf(tau) else 1.0 / tau
    c1, d = two_mass_output_matrices(robot)
    zero, eye = np.zeros((2, 2)), np.eye(2)
    if interface == "position":
        f = np.hstack([-omega @ omega, -2.0 * zeta * omega, omega @ omega, zero])
        a = np.block([[zero, eye, zero, zero],
                      [-omega @ omega, -2.0 * zeta * omega, omega @ omega, zero],
                      [leak * eye, zero, -leak * eye, eye],
                      [zero, leak * eye, zero, -leak * eye]])
        b = np.vstack([zero, zero, zero, eye])
        names = ("theta1", "theta2", "dtheta1", "dtheta2", "r1", "r2", "w1", "w2")
    elif interface == "velocity":
        f = np.hstack([zero, -omega, omega])
        a = np.block([[zero, eye, zero],
                      [zero, -omega, omega],
                      [zero, leak * eye, -leak * eye]])
        b = np.vstack([zero, zero, eye])
        names = ("theta1", "theta2", "dtheta1", "dtheta2", "w1", "w2")
    else:
        raise ParameterError("command_interface", interface, "must be velocity or position "
                             "(the acceleration interface is the paper's design)")
    n = a.shape[0]
    c = np.hstack([c1, np.zeros((1, n - 2))]) + d @ f
    system = LinearSystem(A=a, B=b, C=c, D=np.zeros((1, 2)))
    return ServoModel(system=system, F=f, names=names, interface=interface)


def servo_aware_weights(model: ServoModel, base: LqWeights | None = None,
                        input_weight: float = 1.0, setpoint_weight: float = 0.0
                        ) -> LqWeights:
    """The paper's W, Q̃, R̃ carried over to x = [x_s, z, v] (see the module docstring)."""
    base = base or LqWeights()
    q_base = np.asarray(base.Q_tilde, dtype=float)
    if q_base.shape != (6, 6):
        raise ParameterError("weights.Q_tilde", base.Q_tilde, "must be 6x6 (paper's state)")
    rho = float(input_weight)
    if not (math.isfinite(rho) and rho > 0.0):
        raise ParameterError("servo_design.input_weight", input_weight, "must be > 0")
    qs = float(setpoint_weight)
    if not (math.isfinite(qs) and qs >= 0.0):
        raise ParameterError("servo_design.setpoint_weight", setpoint_weight, "must be >= 0")
    n_s = model.system.n_states
    n = n_s + 2
    q = np.zeros((n, n))
    idx = [0, 1, 2, 3, n_s, n_s + 1]  # θ1, θ2, θ̇1, θ̇2, z, v in the new state
    q[np.ix_(idx, idx)] = q_base
    r_theta = np.asarray(base.R_tilde, dtype=float)
    f = np.hstack([model.F, np.zeros((2, 2))])
    q += f.T @ r_theta @ f
    # Servo tracking error e = (r − θ) or (w − θ̇): weight q_s on each joint's.
    e = np.zeros((2, n))
    offset = 4
    lead = 0 if model.interface == "position" else 2
    for j in range(2):
        e[j, offset + j] = 1.0
        e[j, lead + j] = -1.0
    q += qs * e.T @ e
    q = 0.5 * (q + q.T)
    return LqWeights(W=base.W, Q_tilde=q, R_tilde=rho * r_theta)


def servo_aware_design(robot: RobotParameters | None = None, interface: str = "position",
                       bandwidth_hz: float | Sequence[float] = 10.0,
                       damping_ratio: float = 0.7, leak_time_constant: float = 1.0,
                       weights: LqWeights | None = None, rate_hz: float | None = 500.0,
                       input_weight: float = 1.0, setpoint_weight: float = 0.0
                       ) -> tuple[LqDesign, ServoModel]:
    """The LQ servo on the servo model: (design, model). Continuous if ``rate_hz`` is None."""
    robot = robot or RobotParameters()
    model = servo_model(robot, interface, bandwidth_hz, damping_ratio, leak_time_constant)
    servo = augment_servo(model.system, angle_index=1)
    w = servo_aware_weights(model, weights, input_weight, setpoint_weight)
    design = lq_servo(servo, w) if rate_hz is None else discrete_lq_servo(servo, w, rate_hz)
    return design, model


class ServoAwareLaw:
    """u = −K [θ, θ̇, (r), w, z, v] with z, v integrated over real elapsed time (eq. 10).

    ``setpoint_state``: the integrator's r (position only) and w, as
    :class:`~zmp_balance.control.interfaces.SetpointIntegrator` holds them. Conditional
    integration: the integrators do not move while a limit is active and moving them would
    push the command further out. Raises ValueError on a non-finite input.
    """

    def __init__(self, design: LqDesign, model: ServoModel,
                 limits: Sequence[float] = (math.inf, math.inf)) -> None:
        k = np.asarray(design.K, dtype=float)
        n = model.system.n_states + 2
        if k.shape != (2, n) or not np.all(np.isfinite(k)):
            raise ValueError(f"gain K must be finite 2x{n} for this servo model")
        self.K = k
        self.model = model
        self.limits = (float(limits[0]), float(limits[1]))
        self.z = 0.0
        self.v = 0.0

    def _state(self, joints: Sequence[float], setpoint_state: Sequence[float], z: float,
               v: float) -> np.ndarray:
        return np.array([*joints, *setpoint_state, z, v], dtype=float)

    def step(self, joints: Sequence[float], setpoint_state: Sequence[float], p: float,
             p_ref: float, dt: float, freeze: bool = False) -> tuple[float, float, bool]:
        """(u1, u2, saturated) after integrating over ``dt``; ``joints`` = [θ1, θ2, θ̇1, θ̇2]."""
        values = [*joints, *setpoint_state, p, p_ref, dt]
        if not all(math.isfinite(float(x)) for x in values) or dt < 0.0:
            raise ValueError("servo-aware law input must be finite with dt >= 0")
        lim = np.array(self.limits)
        held = -self.K @ self._state(joints, setpoint_state, self.z, self.v)
        u = held
        if not freeze and dt > 0.0:
            z_new = self.z + dt * (p_ref - p)
            v_new = self.v + dt * joints[1]
            u_new = -self.K @ self._state(joints, setpoint_state, z_new, v_new)
            out = np.abs(u_new) > lim
            if not np.any(out) or np.all(np.abs(u_new) <= np.maximum(lim, np.abs(held))):
                self.z, self.v = z_new, v_new
                u = u_new
        saturated = bool(np.any(np.abs(u) > lim))
        u = np.clip(u, -lim, lim)
        return float(u[0]), float(u[1]), saturated
