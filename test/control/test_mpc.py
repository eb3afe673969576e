"""SupportMpc: the LQ law when unconstrained, a correct prediction, the constraints kept, and a
safe LQ fallback on any solver fault."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.config import controller_config
from zmp_balance.control.design import two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import RobotParameters
from zmp_balance.control.mpc import QpSolver, SupportMpc, build_prediction, daqp_solver

RATE = 500.0
DESIGN = two_mass_servo_design(RobotParameters(), rate_hz=RATE)
SUPPORT = (-0.05, 0.2)
LIMITS = (10.0, 30.0)
WIDE = (-100.0, 100.0)  # no ZMP constraint can be active


def _stage(x: np.ndarray, u: np.ndarray) -> float:
    d = DESIGN
    return float(x @ d.Qd @ x + 2.0 * x @ d.Sd @ u + u @ d.Rd @ u)


def test_unconstrained_finite_horizon_mpc_with_dare_terminal_cost_is_the_lq_law():
    # Independent of SupportMpc: the textbook condensed MPC over N free inputs with the sampled
    # LQ stage cost and V(x_N) = x_Nᵀ P x_N, minimised by least squares on the summed cost.
    d = DESIGN
    m, horizon = 2, 30
    rng = np.random.default_rng(3)
    for _ in range(3):
        x0 = rng.normal(0.0, [0.05, 0.1, 0.3, 0.5, 0.01, 0.01])

        # J(U) = Uᵀ A U + 2 bᵀ U + c from the exact quadratic: evaluate on a basis.
        def cost(u_flat, x0=x0):
            x, total = x0.copy(), 0.0
            for k in range(horizon):
                u = u_flat[m * k:m * k + m]
                total += _stage(x, u)
                x = d.Ad @ x + d.Bd @ u
            return total + float(x @ d.P @ x)
        size = m * horizon
        j0 = cost(np.zeros(size))
        eye = np.eye(size)
        diag = np.array([cost(eye[i]) for i in range(size)])
        neg = np.array([cost(-eye[i]) for i in range(size)])
        grad = 0.5 * (diag - neg)  # 2 b
        hess_diag = 0.5 * (diag + neg) - j0  # A_ii
        a = np.diag(hess_diag)
        for i in range(size):
            for j in range(i + 1, size):
                a[i, j] = a[j, i] = 0.5 * (cost(eye[i] + eye[j]) - j0 - grad[i] - grad[j]
                                           - hess_diag[i] - hess_diag[j])
        u_opt = np.linalg.solve(a, -0.5 * grad)
        assert u_opt[:2] == pytest.approx(-d.K @ x0, rel=1e-7, abs=1e-9)


def test_cost_of_a_corrected_law_is_v_x0_plus_the_correction_cost():
    # The identity SupportMpc's QP cost rests on: Σ ℓ(x, −Kx + c) + V(x_N) = V(x0) + cᵀ H c,
    # H from build_prediction (blocked c), summed here step by step.
    d = DESIGN
    blocks = (0.002, 0.004, 0.01, 0.02)
    pred = build_prediction(d, WIDE, LIMITS, 0.0, horizon=0.036, blocks=blocks)
    rng = np.random.default_rng(5)
    x0 = rng.normal(0.0, [0.05, 0.1, 0.3, 0.5, 0.01, 0.01])
    c = rng.normal(0.0, 2.0, 2 * len(blocks))
    x, total = x0.copy(), 0.0
    for b, length in enumerate(pred.block_steps):
        for _ in range(length):
            u = -d.K @ x + c[2 * b:2 * b + 2]
            total += _stage(x, u)
            x = d.Ad @ x + d.Bd @ u
    total += float(x @ d.P @ x)
    assert total == pytest.approx(float(x0 @ d.P @ x0 + c @ pred.H @ c), rel=1e-9)


def test_prediction_rows_match_a_direct_simulation_of_the_closed_loop():
    d = DESIGN
    pred = build_prediction(d, SUPPORT, LIMITS, 0.01, horizon=0.4)
    rng = np.random.default_rng(8)
    x0 = rng.normal(0.0, [0.05, 0.1, 0.3, 0.5, 0.01, 0.01])
    c = rng.normal(0.0, 1.0, pred.G.shape[1])
    r = 0.07
    y = pred.F @ x0 + pred.e * r + pred.G @ c
    # Simulate: x_{k+1} = Ad x + Bd u + [0 0 0 0 dt 0] r, u = −Kx + c_block.
    c_of = [c[2 * b:2 * b + 2] for b, n in enumerate(pred.block_steps) for _ in range(n)]
    sys = d.servo.system
    x, expected = x0.copy(), []
    for k in range(max(pred.steps) + 1):
        u = -d.K @ x + (c_of[k] if k < len(c_of) else 0.0)
        x_next = d.Ad @ x + d.Bd @ u
        x_next[4] += d.dt * r
        if k in pred.steps:
            expected += [float(sys.C[0] @ x + sys.D[0] @ u), float(sys.C[0] @ x_next
                                                                   + sys.D[0] @ u), *u]
        x = x_next
    assert y == pytest.approx(np.array(expected), rel=1e-9, abs=1e-12)
    zmp = pred.zmp
    assert np.all(pred.hi[zmp] == pytest.approx(0.19)) and np.all(pred.lo[zmp] == -0.04)


def _pushed_state(impulse: float) -> np.ndarray:
    # Hip push upright (hand derivation in test/analysis/test_support.py): Δθ̇1 = J/(m1 l1),
    # Δθ̇2 = −3 Δθ̇1 for the default robot.
    w = impulse / 30.0
    return np.array([0.0, 0.0, w, -3.0 * w, 0.0, 0.0])


def test_unconstrained_step_is_the_servo_controllers_command_bit_for_bit():
    mpc = SupportMpc.one_plane(DESIGN, WIDE, (1e6, 1e6))
    servo = ServoController(DESIGN.K, (1e6, 1e6))
    rng = np.random.default_rng(1)
    for _ in range(100):
        args = (*rng.normal(0.0, 0.1, 4), rng.normal(0, 0.02), rng.normal(0, 0.05), 1 / RATE)
        out, ref = mpc.step(*args), servo.step(*args)
        assert (out.u1, out.u2) == (ref.u1, ref.u2)
    assert mpc.counters.active == 0 and mpc.counters.periods == 100


def test_qp_with_no_active_constraint_returns_zero_correction_to_solver_tolerance():
    # Through the solver (not the shortcut): a state whose LQ prediction is inside.
    mpc = SupportMpc.one_plane(DESIGN, WIDE, (1e6, 1e6))
    x = np.array([0.01, -0.02, 0.1, 0.2, 0.001, 0.0])
    c, status = mpc.correction(x, 0.0)
    assert status == "ok"
    assert np.max(np.abs(c)) < 1e-9
    u = -DESIGN.K @ x + c
    assert u == pytest.approx(-DESIGN.K @ x, abs=1e-9)


def test_a_push_the_lq_law_would_take_past_the_toe_is_kept_inside():
    mpc = SupportMpc.one_plane(DESIGN, SUPPORT, LIMITS, zmp_margin=0.01)
    x = _pushed_state(20.0)
    assert not mpc.lq_prediction_ok(x, 0.0)  # the LQ law's predicted ZMP leaves the foot
    blower, bupper = mpc.bounds(x, 0.0)
    c, status = mpc.correction(x, 0.0)
    assert status == "ok" and mpc.last_slack == pytest.approx((0.0, 0.0), abs=1e-9)
    pred = mpc.prediction
    # The full solution: re-solve to get every block and check the predicted rows.
    w, ok = mpc.solver.solve(blower, bupper)
    y = pred.F @ x + pred.G @ w[:-2]
    assert ok and np.all(y[pred.zmp] <= 0.19 + 1e-7) and np.all(y[pred.zmp] >= -0.04 - 1e-7)
    assert abs(-DESIGN.K[0] @ x + c[0]) <= LIMITS[0] + 1e-9
    assert abs(-DESIGN.K[1] @ x + c[1]) <= LIMITS[1] + 1e-9


class _Raises(QpSolver):
    def setup(self, h, f, a):
        pass

    def solve(self, blower, bupper):
        raise RuntimeError("injected")


class _NotOptimal(_Raises):
    def solve(self, blower, bupper):
        return np.zeros(22), False


class _NonFinite(_Raises):
    def solve(self, blower, bupper):
        return np.full(22, math.nan), True


class _Huge(_Raises):
    def solve(self, blower, bupper):
        return np.full(22, 1e300), True


class _Slow(QpSolver):
    """DAQP, but the injected clock says each solve took 1 s."""

    def __init__(self, clock):
        self._inner, self._clock = daqp_solver(), clock

    def setup(self, h, f, a):
        self._inner.setup(h, f, a)

    def solve(self, blower, bupper):
        self._clock.now += 1.0
        return self._inner.solve(blower, bupper)


class _Clock:
    now = 0.0

    def __call__(self):
        return self.now


@pytest.mark.parametrize("solver,kind", [(_Raises(), "failures"), (_NotOptimal(), "failures"),
                                         (_NonFinite(), "failures"), (_Huge(), "clipped"),
                                         ("slow", "overruns")])
def test_solver_fault_falls_back_to_the_limited_lq_law_and_is_counted(solver, kind):
    clock = _Clock()
    if solver == "slow":
        solver = _Slow(clock)
    limits = (3.0, 8.0)  # tight, so the LQ law of these periods is clipped
    mpc = SupportMpc.one_plane(DESIGN, SUPPORT, limits, solver=solver, time_budget=0.5e-3,
                               clock=clock)
    servo = ServoController(DESIGN.K, limits)
    x = _pushed_state(30.0)
    clipped = 0
    for _ in range(20):
        args = (*x[:4], 0.15, 0.0, 1 / RATE)
        out, ref = mpc.step(*args), servo.step(*args)
        assert math.isfinite(out.u1) and math.isfinite(out.u2)
        assert abs(out.u1) <= limits[0] and abs(out.u2) <= limits[1]
        clipped += ref.saturated
        if kind != "clipped":
            assert out == ref  # exactly the limited LQ law of that period, flags included
        x = x + 0.002 * np.array([x[2], x[3], out.u1, out.u2, 0, 0])
    counters = mpc.counters
    assert clipped > 0 and counters.active == 20
    if kind == "clipped":
        assert counters.fallbacks == 0 and counters.solved == 20
    else:
        assert counters.fallbacks == 20 and getattr(counters, kind) == 20
        assert counters.solved == 0


def test_bad_settings_are_rejected_in_one_line():
    with pytest.raises(ValueError, match="zmp_margin"):
        SupportMpc.one_plane(DESIGN, SUPPORT, LIMITS, zmp_margin=0.2)
    with pytest.raises(ValueError, match="acceleration_limits"):
        SupportMpc.one_plane(DESIGN, SUPPORT, (10.0, math.inf))
    with pytest.raises(ValueError, match="discrete design"):
        SupportMpc.one_plane(two_mass_servo_design(), SUPPORT, LIMITS)
    with pytest.raises(ValueError, match="time_budget"):
        SupportMpc.one_plane(DESIGN, SUPPORT, LIMITS, time_budget=0.0)


def test_set_limits_changes_the_command_rows_only_and_checks_first():
    mpc = SupportMpc.one_plane(DESIGN, SUPPORT, LIMITS)
    fresh = SupportMpc.one_plane(DESIGN, SUPPORT, (4.0, 12.0))
    mpc.set_limits((4.0, 12.0))
    assert np.array_equal(mpc.prediction.lo, fresh.prediction.lo)
    assert np.array_equal(mpc.prediction.hi, fresh.prediction.hi)
    assert mpc.limits == (4.0, 12.0)
    with pytest.raises(ValueError):
        mpc.set_limits((math.nan, 1.0))
    assert mpc.limits == (4.0, 12.0)


def test_any_finite_state_gets_a_finite_limited_command():
    # Seeded sweep from gentle to wild states (beyond any recovery): always finite and within
    # the limits, and a fault-free solver never falls back.
    mpc = SupportMpc.one_plane(DESIGN, SUPPORT, LIMITS, robot=RobotParameters(),
                               joint_bounds=(-0.3, 0.3, -0.7, 0.7))
    rng = np.random.default_rng(21)
    for scale in (0.01, 0.1, 1.0, 10.0):
        for _ in range(30):
            theta = rng.normal(0.0, 0.2 * scale, 2)
            dtheta = rng.normal(0.0, scale, 2)
            out = mpc.step(*theta, *dtheta, rng.normal(0.05, 0.1 * scale), rng.uniform(-0.3, 0.4),
                           1 / RATE)
            assert math.isfinite(out.u1) and math.isfinite(out.u2)
            assert abs(out.u1) <= LIMITS[0] and abs(out.u2) <= LIMITS[1]
    assert mpc.counters.active > 0 and mpc.counters.fallbacks == 0


def test_injected_failures_hit_every_nth_solve_and_fall_back_exactly():
    from zmp_balance.control.mpc import FailingSolver

    every = 3
    mpc = SupportMpc.one_plane(DESIGN, SUPPORT, LIMITS,
                               solver=FailingSolver(daqp_solver(), every))
    reference = SupportMpc.one_plane(DESIGN, SUPPORT, LIMITS)
    servo = ServoController(DESIGN.K, LIMITS)
    x = _pushed_state(30.0)
    for k in range(1, 13):  # the push keeps the QP active in each of these periods
        args = (*x[:4], 0.15, 0.0, 1 / RATE)
        out, lq, ok = mpc.step(*args), servo.step(*args), reference.step(*args)
        assert mpc.counters.active == k
        if k % every == 0:  # solve k raised: this period is the limited LQ law
            assert out == lq and mpc.counters.last_fallback.startswith("error: InjectedFailure")
        else:  # otherwise the MPC's own command
            assert out.u1 == pytest.approx(ok.u1, abs=1e-9) and out.u1 != lq.u1
        x = x + 0.002 * np.array([x[2], x[3], out.u1, out.u2, 0, 0])
        reference.servo.reset(mpc.z, mpc.v)
    counters = mpc.counters
    assert counters.failures == counters.fallbacks == 12 // every
    assert counters.solved == 12 - 12 // every


def test_support_mpc_for_reads_the_parameters():
    from zmp_balance.control.mpc import FailingSolver, support_mpc_for

    config = controller_config({
        "balance_mode": "mpc", "control_rate_hz": 1000.0, "mpc.time_budget": 0.5,
        "mpc.zmp_margin": 0.002, "mpc.inject_failure_every": 4,
        "acceleration_limits": [5.0, 20.0]})
    design = two_mass_servo_design(config.sagittal.robot, rate_hz=1000.0)
    mpc = support_mpc_for(config, design)
    assert mpc.time_budget == pytest.approx(0.5e-3, rel=1e-12)  # half of 1 ms
    assert mpc.limits == (5.0, 20.0)
    assert isinstance(mpc.solver, FailingSolver) and mpc.solver.every == 4
    zmp = mpc.prediction.zmp
    assert np.all(mpc.prediction.hi[zmp] == pytest.approx(0.2 - 0.002, abs=1e-15))
    assert np.all(mpc.prediction.lo[zmp] == pytest.approx(-0.05 + 0.002, abs=1e-15))


def test_the_plain_argument_builder_gives_support_mpc_for_bit_for_bit():
    from zmp_balance.control.mpc import MpcPlane, support_mpc, support_mpc_for
    config = controller_config({"balance_mode": "mpc"})
    plane = config.sagittal
    design = two_mass_servo_design(plane.robot, rate_hz=config.control_rate_hz)
    options = config.mpc
    built = support_mpc([MpcPlane(design, plane.acceleration_limits, plane.support_interval,
                                  plane.mpc_joint_bounds, plane.robot)],
                        zmp_margin=options.zmp_margin, horizon=options.horizon,
                        blocks=options.blocks, slack_weight=options.slack_weight,
                        time_budget=None)
    reference = support_mpc_for(config, design)
    reference.time_budget = None  # the wall clock must not decide this comparison
    x = _pushed_state(25.0)
    for _ in range(40):
        args = (*x[:4], 0.05, 0.0, 1 / RATE)
        out = built.step(*args)
        assert out == reference.step(*args)
        x = x + 0.002 * np.array([x[2], x[3], out.u1, out.u2, 0, 0])
    assert built.counters.active == reference.counters.active > 10
