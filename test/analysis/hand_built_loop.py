"""The paper's closed loop built by hand, for tests that must not trust zmp_balance's own code.

Nothing here imports zmp_balance: the plant matrices come from the point-mass formulas of
eq. (7) written out again, the servo augmentation of eq. (10) is stacked by hand, the gain comes
from python-control's ``lqr`` with the cross weight N of eq. (11), and the step response from
python-control's ``step_response``. The figures (90 % rise, 2 % settling, undershoot) are read
off a grid ten times finer than the one the code under test uses, with linear interpolation
between samples, so they are the continuous-time values to within ~1e-6 s / 1e-9 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

# The paper's robot (Sec. 4.3) and weights (Sec. 4.3, eq. 11).
M1, M2, L1, L2, G = 30.0, 40.0, 1.0, 0.5, 9.81
W = 1000.0
Q_TILDE = np.diag([1.0, 1.0, 0.01, 0.01, 5000.0, 1.0])
R_TILDE = np.diag([1.0, 0.01])


def zmp_matrices(m1: float = M1, m2: float = M2, l1: float = L1, l2: float = L2,
                 g: float = G) -> tuple[np.ndarray, np.ndarray]:
    """C1, D of p = C1 θ + D θ̈ at the upright rest, from p = Σ m (x g − z ẍ) / (M g).

    x1 = l1 θ1, x2 = l1 θ1 + l2 (θ1 + θ2); z1 = l1, z2 = l1 + l2; ẍ_i = ∂x_i/∂θ · θ̈.
    """
    m = m1 + m2
    dx1 = np.array([l1, 0.0])  # ∂x1/∂[θ1, θ2]
    dx2 = np.array([l1 + l2, l2])  # ∂x2/∂[θ1, θ2]
    c1 = (m1 * dx1 + m2 * dx2) / m
    d = -(m1 * l1 * dx1 + m2 * (l1 + l2) * dx2) / (m * g)
    return c1, d


def servo_plant(l2: float = L2) -> tuple[np.ndarray, ...]:
    """A, B, C, D of x = [θ1, θ2, θ̇1, θ̇2, z, v], u = θ̈, ż = p_ref − p, v̇ = θ2; p = C x + D u."""
    c1, d = zmp_matrices(l2=l2)
    a = np.zeros((6, 6))
    a[0, 2] = a[1, 3] = 1.0  # θ̇ = θ̇
    a[4, 0:2] = -c1  # ż = −C1 θ − D u (+ p_ref)
    a[5, 1] = 1.0  # v̇ = θ2
    b = np.zeros((6, 2))
    b[2, 0] = b[3, 1] = 1.0  # θ̈ = u
    b[4] = -d
    c = np.zeros((1, 6))
    c[0, 0:2] = c1
    return a, b, c, d.reshape(1, 2)


def lq_gain(w: float = W, q_tilde: np.ndarray = Q_TILDE, r_tilde: np.ndarray = R_TILDE
            ) -> np.ndarray:
    """K of J = ∫ W p² + xᵀQ̃x + uᵀR̃u dt = ∫ xᵀ(WCᵀC + Q̃)x + 2xᵀ(WCᵀD)u + uᵀ(WDᵀD + R̃)u dt."""
    a, b, c, d = servo_plant()
    k, _, _ = control.lqr(a, b, w * (c.T @ c) + q_tilde, w * (d.T @ d) + r_tilde, w * (c.T @ d))
    return np.asarray(k)


def closed_loop(k: np.ndarray | None = None) -> control.StateSpace:
    """p_ref → p with u = −K x: ẋ = (A − BK) x + e_z p_ref, p = (C − DK) x."""
    a, b, c, d = servo_plant()
    k = lq_gain() if k is None else k
    e_z = np.zeros((6, 1))
    e_z[4, 0] = 1.0
    return control.ss(a - b @ k, e_z, c - d @ k, np.zeros((1, 1)))


@dataclass(frozen=True)
class StepFigures:
    rise_time: float
    settling_time: float
    undershoot: float
    final: float


def _crossing(t: np.ndarray, y: np.ndarray, i: int, level: float) -> float:
    """Time where y crosses ``level`` between samples i − 1 and i (linear interpolation)."""
    return float(t[i - 1] + (level - y[i - 1]) * (t[i] - t[i - 1]) / (y[i] - y[i - 1]))


def step_figures(step: float = 0.1, duration: float = 10.0, dt: float = 1e-4,
                 k: np.ndarray | None = None) -> StepFigures:
    """90 % rise, 2 % settling and undershoot of the linear loop's p response to a step."""
    t = np.linspace(0.0, duration, round(duration / dt) + 1)
    response = control.step_response(closed_loop(k), T=t)
    return figures_of(t, step * np.asarray(response.outputs).reshape(-1), step)


def figures_of(t: np.ndarray, p: np.ndarray, step: float) -> StepFigures:
    """The figures of a response p(t) to a step at t = 0, interpolated between samples."""
    rise_index = int(np.argmax(p >= 0.9 * step))
    outside = np.nonzero(np.abs(p - step) > 0.02 * step)[0]
    last = int(outside[-1])
    level = step + math.copysign(0.02 * step, p[last] - step)
    return StepFigures(rise_time=_crossing(t, p, rise_index, 0.9 * step),
                       settling_time=_crossing(t, p, last + 1, level),
                       undershoot=float(max(0.0, -p.min())), final=float(p[-1]))


def nonlinear_zmp(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> float:
    """Exact ZMP of the two point masses, p = Σ m (x (z̈ + g) − z ẍ) / Σ m (z̈ + g), written
    out again from the positions m1 at l1 (sin θ1, cos θ1), m2 at m1 + l2 (sin φ, cos φ),
    φ = θ1 + θ2, with the accelerations differentiated by hand."""
    (t1, t2), (w1, w2), (a1, a2) = q, dq, ddq
    phi, dphi, ddphi = t1 + t2, w1 + w2, a1 + a2
    x1, z1 = L1 * math.sin(t1), L1 * math.cos(t1)
    ddx1 = L1 * (math.cos(t1) * a1 - math.sin(t1) * w1**2)
    ddz1 = -L1 * (math.sin(t1) * a1 + math.cos(t1) * w1**2)
    x2, z2 = x1 + L2 * math.sin(phi), z1 + L2 * math.cos(phi)
    ddx2 = ddx1 + L2 * (math.cos(phi) * ddphi - math.sin(phi) * dphi**2)
    ddz2 = ddz1 - L2 * (math.sin(phi) * ddphi + math.cos(phi) * dphi**2)
    return ((M1 * (x1 * (ddz1 + G) - z1 * ddx1) + M2 * (x2 * (ddz2 + G) - z2 * ddx2))
            / (M1 * (ddz1 + G) + M2 * (ddz2 + G)))


def nonlinear_step(step: float = 0.1, duration: float = 10.0, dt: float = 1e-3,
                   k: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(t, p) of the continuous controller u = −K x on θ̈ = u with the exact ZMP, ż = p_ref − p,
    v̇ = θ2, integrated by scipy's adaptive RK (rtol 1e-10) and sampled every ``dt``."""
    import scipy.integrate

    k = lq_gain() if k is None else k

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        u = -k @ x
        p = nonlinear_zmp(x[0:2], x[2:4], u)
        return np.array([x[2], x[3], u[0], u[1], step - p, x[1]])

    t = np.linspace(0.0, duration, round(duration / dt) + 1)
    sol = scipy.integrate.solve_ivp(rhs, (0.0, duration), np.zeros(6), t_eval=t, rtol=1e-10,
                                    atol=1e-12, method="DOP853")
    x = sol.y.T
    u = -x @ k.T
    return t, np.array([nonlinear_zmp(xi[0:2], xi[2:4], ui) for xi, ui in zip(x, u, strict=True)])


def input_reversals(step: float = 0.1, duration: float = 5.0, dt: float = 1e-4
                    ) -> tuple[float, float]:
    """When each input u = −K x of the linear loop first changes sign after the step
    (interpolated), from python-control's step response of the closed loop with output u."""
    a, b, _, _ = servo_plant()
    k = lq_gain()
    e_z = np.zeros((6, 1))
    e_z[4, 0] = 1.0
    t = np.linspace(0.0, duration, round(duration / dt) + 1)
    u = step * np.asarray(control.step_response(control.ss(a - b @ k, e_z, -k, np.zeros((2, 1))),
                                                T=t).outputs)[:, 0, :]
    times = []
    for row in u:
        first = int(np.argmax(np.abs(row) > 1e-6 * np.abs(row).max()))
        flipped = first + int(np.argmax(row[first:] * np.sign(row[first]) < 0.0))
        times.append(_crossing(t, row, flipped, 0.0))
    return times[0], times[1]


def last_negative(step: float = 0.1, duration: float = 5.0, dt: float = 1e-4) -> float:
    """When p last crosses 0 upward after the step (the end of the opposite transient)."""
    t = np.linspace(0.0, duration, round(duration / dt) + 1)
    p = step * np.asarray(control.step_response(closed_loop(), T=t).outputs).reshape(-1)
    last = int(np.nonzero(p < 0.0)[0][-1])
    return _crossing(t, p, last + 1, 0.0)


def servo_closed_loop(interface: str, bandwidth_hz: float, zeta: float = 0.7,
                      tau: float = 1.0, lead: bool = True) -> control.StateSpace:
    """p_ref → p of the paper's continuous LQ servo acting through joint servos, by hand.

    State [θ (2), θ̇ (2), r (2), w (2), z, v]. The controller u = −K [θ, θ̇, z, v] (K of
    :func:`lq_gain`); its u integrated into setpoints with a leak 1/τ toward the joints,
    ṙ = w − (r − θ)/τ, ẇ = u − (w − θ̇)/τ; sent with the servo's inverse when ``lead``:
    r_cmd = r + (2ζ/ω) w + u/ω² (position), w_cmd = w + u/ω (velocity). The drives:
    θ̈ = ω² (r_cmd − θ) − 2ζω θ̇ (position) or θ̈ = ω (w_cmd − θ̇) (velocity). The ZMP
    p = C1 θ + D θ̈ of eq. (7), ż = p_ref − p, v̇ = θ2. Linear, no limits, no delay.
    """
    c1, d = zmp_matrices()
    k = lq_gain()
    omega = 2.0 * math.pi * bandwidth_hz
    n = 10
    th, dth, r, w, z, v = slice(0, 2), slice(2, 4), slice(4, 6), slice(6, 8), 8, 9
    # u = −K [θ, θ̇, z, v] as a row map of the full state.
    ku = np.zeros((2, n))
    ku[:, th], ku[:, dth], ku[:, z], ku[:, v] = -k[:, 0:2], -k[:, 2:4], -k[:, 4], -k[:, 5]
    eye = np.eye(2)
    sel = {name: np.zeros((2, n)) for name in ("th", "dth", "r", "w")}
    sel["th"][:, th], sel["dth"][:, dth], sel["r"][:, r], sel["w"][:, w] = eye, eye, eye, eye
    gain = 1.0 if lead else 0.0
    if interface == "position":
        r_cmd = sel["r"] + gain * (2.0 * zeta / omega * sel["w"] + ku / omega**2)
        acc = omega**2 * (r_cmd - sel["th"]) - 2.0 * zeta * omega * sel["dth"]
    elif interface == "velocity":
        w_cmd = sel["w"] + gain * ku / omega
        acc = omega * (w_cmd - sel["dth"])
    else:
        raise ValueError(interface)
    a = np.zeros((n, n))
    a[th] = sel["dth"]
    a[dth] = acc
    a[r] = sel["w"] - (sel["r"] - sel["th"]) / tau
    a[w] = ku - (sel["w"] - sel["dth"]) / tau
    p_row = c1 @ sel["th"] + d @ acc
    a[z] = -p_row
    a[v, 1] = 1.0
    b = np.zeros((n, 1))
    b[z, 0] = 1.0
    return control.ss(a, b, p_row.reshape(1, n), np.zeros((1, 1)))


def servo_step_figures(interface: str, bandwidth_hz: float, step: float = 0.1,
                       duration: float = 10.0, dt: float = 1e-4, **kw) -> StepFigures:
    """The figures of :func:`servo_closed_loop`'s response to a ``step`` of p_ref."""
    t = np.linspace(0.0, duration, round(duration / dt) + 1)
    response = control.step_response(servo_closed_loop(interface, bandwidth_hz, **kw), T=t)
    return figures_of(t, step * np.asarray(response.outputs).reshape(-1), step)
