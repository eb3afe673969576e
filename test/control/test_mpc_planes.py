"""SupportMpc over two planes: the LQ law when unconstrained, the rectangle as two one-plane MPCs
bit for bit, the support polygon kept (checked on a closed loop propagated here, not by the
code under test), the joint QP's cost the summed LQ cost, and per-plane LQ fallbacks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.control.design import LqWeights, two_mass_servo_design
from zmp_balance.control.law import ServoController
from zmp_balance.control.model import RobotParameters, hip_push_velocity, linear_zmp, nonlinear_zmp
from zmp_balance.control.mpc import (
    DEFAULT_BLOCKS,
    FailingSolver,
    MpcPlane,
    QpSolver,
    SupportMpc,
    convex_hull,
    daqp_solver,
    inradius,
    polygon_half_planes,
    support_mpc,
)

RATE = 500.0
DT = 1.0 / RATE
ROBOT = RobotParameters()
SAGITTAL = two_mass_servo_design(ROBOT, rate_hz=RATE)
# The lateral plane: the default robot with its own weights (so that a swapped plane shows).
LATERAL = two_mass_servo_design(ROBOT, LqWeights(W=500.0, Q_tilde=[1, 1, 0.01, 0.01, 2000, 1],
                                                 R_tilde=[1, 0.02]), rate_hz=RATE)
LIMITS = (10.0, 30.0)
SUPPORT_X = (-0.05, 0.2)
SUPPORT_Y = (-0.03, 0.06)  # asymmetric in y, so that a wrong sign of the y map shows
SUPPORT_P = (-SUPPORT_Y[1], -SUPPORT_Y[0])  # the lateral interval in p = −y
MARGIN = 0.005
# The foot of SUPPORT_X × SUPPORT_Y with its front left corner (+x, +y) cut off.
CHAMFERED = ((-0.05, -0.03), (0.2, -0.03), (0.2, 0.0), (0.14, 0.06), (-0.05, 0.06))
RECTANGLE = ((-0.05, -0.03), (0.2, -0.03), (0.2, 0.06), (-0.05, 0.06))


def _planes(joint_bounds=None, robot=None, support=True):
    return [MpcPlane(SAGITTAL, LIMITS, SUPPORT_X if support else None, joint_bounds, robot,
                     "x", 1.0),
            MpcPlane(LATERAL, LIMITS, SUPPORT_P if support else None, joint_bounds, robot,
                     "y", -1.0)]


def _pushed(impulse: float) -> list[float]:
    """(θ1, θ2, θ̇1, θ̇2) just after a hip push [N·s] (+: towards +p) of the upright robot."""
    return [0.0, 0.0, *hip_push_velocity(ROBOT, impulse)]


# -- an independent closed loop ---------------------------------------------------------------

def _propagate(design, state, r, corrections=None, steps=600):
    """The closed loop u = −K x + c (c held per block of DEFAULT_BLOCKS, 0 after) from x =
    [state, z = 0, v = 0], integrated here by hand: the joints are double integrators under the
    held u, z = ∫(r − p) dt and v = ∫θ2 dt exactly over each period, p the linear ZMP of eq. 7.
    Returns the ZMP right after each command and just before the next, (steps + 1) × 2."""
    lengths = [max(1, round(b / DT)) for b in DEFAULT_BLOCKS]
    c_of = [corrections[b] for b, n in enumerate(lengths) for _ in range(n)] \
        if corrections is not None else []
    t1, t2, w1, w2 = state
    z = v = 0.0
    k1, k2 = (list(row) for row in design.K)
    out = []
    for k in range(steps + 1):
        x = (t1, t2, w1, w2, z, v)
        u1 = -sum(a * b for a, b in zip(k1, x, strict=True))
        u2 = -sum(a * b for a, b in zip(k2, x, strict=True))
        if k < len(c_of):
            u1, u2 = u1 + c_of[k][0], u2 + c_of[k][1]
        h = DT
        n1, n2 = t1 + w1 * h + u1 * h * h / 2, t2 + w2 * h + u2 * h * h / 2
        i1 = t1 * h + w1 * h * h / 2 + u1 * h ** 3 / 6  # ∫θ1 dt over the period
        i2 = t2 * h + w2 * h * h / 2 + u2 * h ** 3 / 6
        out.append((linear_zmp(ROBOT, t1, t2, u1, u2), linear_zmp(ROBOT, n1, n2, u1, u2)))
        z += r * h - linear_zmp(ROBOT, i1, i2, u1 * h, u2 * h)
        v += i2
        t1, t2, w1, w2 = n1, n2, w1 + u1 * h, w2 + u2 * h
    return np.array(out)


def _outside(vertices, x, y):
    """How far [m] each floor point (x, y) lies outside the counterclockwise polygon (≤ 0:
    inside), from the edges' cross products."""
    v = np.asarray(vertices, dtype=float)
    worst = np.full(np.shape(x), -np.inf)
    for a, b in zip(v, np.roll(v, -1, axis=0), strict=True):
        d = b - a
        # Left of the edge (inside) when d × (p − a) > 0; distance = −cross / |d|.
        cross = d[0] * (y - a[1]) - d[1] * (x - a[0])
        worst = np.maximum(worst, -cross / math.hypot(*d))
    return worst


# -- no constraint active: the LQ law ---------------------------------------------------------

@pytest.mark.parametrize("polygon", [None, RECTANGLE])
def test_with_no_constraint_active_every_plane_is_the_lq_law_bit_for_bit(polygon):
    mpc = SupportMpc(_planes(), polygon, zmp_margin=MARGIN)
    servos = [ServoController(d.K, LIMITS) for d in (SAGITTAL, LATERAL)]
    rng = np.random.default_rng(4)
    for _ in range(50):
        states = [list(rng.normal(0.0, [5e-4, 1e-3, 2e-3, 4e-3])) for _ in range(2)]
        zmps, refs = list(rng.normal(0.0, 0.005, 2)), list(rng.normal(0.0, 0.005, 2))
        outs = mpc.step_planes(states, zmps, refs, DT)
        expected = [s.step(*st, p, r, DT) for s, st, p, r in zip(servos, states, zmps, refs,
                                                                 strict=True)]
        assert outs == expected
    for plane, servo in zip(mpc.planes, servos, strict=True):
        assert plane.counters.active == 0 and plane.counters.periods == 50
        assert (plane.z, plane.v) == (servo.z, servo.v)


def test_joint_qp_with_no_active_constraint_returns_zero_corrections():
    # Through the solver (not the shortcut that skips it).
    mpc = SupportMpc(_planes(), CHAMFERED, zmp_margin=MARGIN)
    qp = mpc.polygon_qp
    xs = [np.array([0.001, -0.002, 0.01, 0.02, 0.0, 0.0]),
          np.array([-0.001, 0.001, -0.01, 0.02, 0.0, 0.0])]
    y0s = [p.outputs(x, 0.0) for p, x in zip(mpc.planes, xs, strict=True)]
    preds = [p.prediction for p in mpc.planes]
    assert qp.lq_ok(preds, y0s)
    w, ok = qp.solver.solve(*qp.bounds(preds, y0s))
    assert ok and np.max(np.abs(w[:qp.nc])) < 1e-9


# -- the rectangle: two one-plane MPCs -----------------------------------------------------------

def test_rectangle_commands_are_two_one_plane_mpcs_bit_for_bit():
    bounds = (-0.3, 0.3, -0.7, 0.5)
    mpc = SupportMpc(_planes(bounds, ROBOT), zmp_margin=MARGIN)
    alone = [SupportMpc.one_plane(d, s, LIMITS, zmp_margin=MARGIN, robot=ROBOT,
                                  joint_bounds=bounds)
             for d, s in ((SAGITTAL, SUPPORT_X), (LATERAL, SUPPORT_P))]
    # Two point-mass planes (double integrators, the nonlinear ZMP measured), pushed beyond
    # what the LQ law keeps on the foot in both planes, 0.4 s.
    states = [_pushed(20.0), _pushed(-5.0)]
    refs = [0.02, -0.01]
    u = [(0.0, 0.0), (0.0, 0.0)]
    for k in range(200):
        zmps = [nonlinear_zmp(ROBOT, *s, *c) for s, c in zip(states, u, strict=True)]
        dt = DT if k else 0.0
        outs = mpc.step_planes(states, zmps, refs, dt)
        ref = [m.step(*s, p, r, dt) for m, s, p, r in zip(alone, states, zmps, refs,
                                                         strict=True)]
        assert outs == ref
        u = [(o.u1, o.u2) for o in outs]
        states = [[t1 + w1 * DT + a1 * DT * DT / 2, t2 + w2 * DT + a2 * DT * DT / 2,
                   w1 + a1 * DT, w2 + a2 * DT]
                  for (t1, t2, w1, w2), (a1, a2) in zip(states, u, strict=True)]
    for plane, one in zip(mpc.planes, alone, strict=True):
        c, d = plane.counters, one.counters
        assert (c.periods, c.active, c.solved, c.fallbacks, c.slack_used) == (
            d.periods, d.active, d.solved, d.fallbacks, d.slack_used)
        assert c.active > 20  # both planes' QPs were busy
        assert (plane.z, plane.v) == (one.z, one.v)


def test_the_rectangle_as_a_polygon_gives_the_rectangle_commands():
    # Separable when no slack is needed: the joint QP's optimum is the two planes' own (the
    # floor map's signs must be right for this, the lateral interval being asymmetric).
    rectangle = SupportMpc(_planes(), zmp_margin=MARGIN)
    polygon = SupportMpc(_planes(), RECTANGLE, zmp_margin=MARGIN)
    states = [_pushed(16.0), _pushed(-6.0)]
    outs_r = rectangle.step_planes(states, [0.0, 0.0], [0.0, 0.0], 0.0)
    outs_p = polygon.step_planes(states, [0.0, 0.0], [0.0, 0.0], 0.0)
    for plane_r, plane_p, o_r, o_p in zip(rectangle.planes, polygon.planes, outs_r, outs_p,
                                          strict=True):
        assert plane_r.counters.solved == plane_p.counters.solved == 1
        assert plane_r.last_slack == pytest.approx((0.0, 0.0), abs=1e-9)
        assert np.max(np.abs(plane_r.last_correction)) > 0.1  # the QP did correct
        assert (o_p.u1, o_p.u2) == pytest.approx((o_r.u1, o_r.u2), abs=1e-6)
        assert plane_p.last_corrections == pytest.approx(plane_r.last_corrections, abs=1e-6)


# -- the polygon -------------------------------------------------------------------------------

def test_polygon_keeps_the_predicted_zmp_inside_where_the_lq_law_leaves_it():
    # Forward and towards +y (p_lat = −y < 0): the LQ law's ZMP stays inside the rectangle
    # less the margin but crosses the cut corner.
    states = [_pushed(12.0), _pushed(-3.0)]
    lq = [_propagate(d, s, 0.0) for d, s in zip((SAGITTAL, LATERAL), states, strict=True)]
    x_lq, y_lq = lq[0].ravel(), -lq[1].ravel()
    assert x_lq.max() < SUPPORT_X[1] - MARGIN and y_lq.max() < SUPPORT_Y[1] - MARGIN
    assert x_lq.min() > SUPPORT_X[0] + MARGIN and y_lq.min() > SUPPORT_Y[0] + MARGIN
    assert _outside(CHAMFERED, x_lq, y_lq).max() > 0.005  # 9.6 mm past the cut corner itself

    rectangle = SupportMpc(_planes(), zmp_margin=MARGIN)
    rectangle.step_planes(states, [0.0, 0.0], [0.0, 0.0], 0.0)
    assert [p.counters.active for p in rectangle.planes] == [0, 0]  # it sees nothing wrong

    mpc = SupportMpc(_planes(), CHAMFERED, zmp_margin=MARGIN)
    outs = mpc.step_planes(states, [0.0, 0.0], [0.0, 0.0], 0.0)
    assert [p.counters.solved for p in mpc.planes] == [1, 1]
    assert all(p.last_slack == pytest.approx((0.0, 0.0), abs=1e-9) for p in mpc.planes)
    corrected = [_propagate(d, s, 0.0, p.last_corrections)
                 for d, s, p in zip((SAGITTAL, LATERAL), states, mpc.planes, strict=True)]
    # The first command is the one returned.
    for design, state, plane, out in zip((SAGITTAL, LATERAL), states, mpc.planes, outs,
                                         strict=True):
        u0 = -design.K @ np.array([*state, 0.0, 0.0]) + plane.last_corrections[0]
        assert (out.u1, out.u2) == pytest.approx(tuple(u0), abs=1e-12)
    x, y = corrected[0], -corrected[1]  # the floor point of the two planes' ZMPs
    outside = _outside(CHAMFERED, x, y) + MARGIN  # > 0: outside the shrunk polygon
    steps = list(mpc.planes[0].prediction.steps)
    assert outside[steps].max() <= 1e-7  # at every check point, after and before the command
    assert outside.max() <= 1e-4  # and between them
    assert outside[steps].max() > -1e-6  # on the boundary: the margin is what it keeps


def test_joint_qp_cost_is_the_summed_lq_cost_of_both_planes():
    # Σ over both planes of Σ ℓ(x, −Kx + c) + V(x_N) = V_x(x0) + V_y(x0') + cᵀ H c, with H the
    # joint QP's correction block, the stage costs summed here step by step.
    blocks = (0.002, 0.004, 0.01, 0.02)
    mpc = SupportMpc(_planes(), RECTANGLE, zmp_margin=0.0, horizon=0.036, blocks=blocks)
    qp = mpc.polygon_qp
    rng = np.random.default_rng(6)
    c = rng.normal(0.0, 2.0, qp.nc)
    expected = float(c @ qp.h[:qp.nc, :qp.nc] @ c)
    total = 0.0
    for i, d in enumerate((SAGITTAL, LATERAL)):
        x0 = rng.normal(0.0, [0.05, 0.1, 0.3, 0.5, 0.01, 0.01])
        ci = c[qp.c_cols[i]:qp.c_cols[i] + 2 * len(blocks)]
        x = x0.copy()
        for b, length in enumerate(mpc.planes[i].prediction.block_steps):
            for _ in range(length):
                u = -d.K @ x + ci[2 * b:2 * b + 2]
                total += float(x @ d.Qd @ x + 2.0 * x @ d.Sd @ u + u @ d.Rd @ u)
                x = d.Ad @ x + d.Bd @ u
        total += float(x @ d.P @ x)
        expected += float(x0 @ d.P @ x0)
    assert total == pytest.approx(expected, rel=1e-9)
    assert np.all(qp.f[:qp.nc] == 0.0)  # no linear term on c: the LQ law when unconstrained


# -- faults: the LQ law, per plane, counted ------------------------------------------------------

class _Raises(QpSolver):
    def setup(self, h, f, a):
        pass

    def solve(self, blower, bupper):
        raise RuntimeError("injected")


class _Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class _Slow(QpSolver):
    """DAQP, but the injected clock says each solve took ``seconds``."""

    def __init__(self, clock, seconds):
        self._inner, self._clock, self._seconds = daqp_solver(), clock, seconds
        self.calls = 0

    def setup(self, h, f, a):
        self._inner.setup(h, f, a)

    def solve(self, blower, bupper):
        self.calls += 1
        self._clock.now += self._seconds
        return self._inner.solve(blower, bupper)


BUSY = ([_pushed(25.0), _pushed(-6.0)], [0.0, 0.0], [0.0, 0.0])  # both planes' QPs active


def _lq(states, zmps, refs, dt):
    return [ServoController(d.K, LIMITS).step(*s, p, r, dt)
            for d, s, p, r in zip((SAGITTAL, LATERAL), states, zmps, refs, strict=True)]


def test_rectangle_a_failing_plane_falls_back_alone():
    mpc = SupportMpc(_planes(), zmp_margin=MARGIN, solver=[daqp_solver(), _Raises()])
    alone = SupportMpc.one_plane(SAGITTAL, SUPPORT_X, LIMITS, zmp_margin=MARGIN)
    outs = mpc.step_planes(*BUSY, 0.0)
    assert outs[0] == alone.step(*BUSY[0][0], 0.0, 0.0, 0.0)  # the sagittal MPC's own
    assert outs[1] == _lq(*BUSY, 0.0)[1]  # the lateral LQ law
    sag, lat = (p.counters for p in mpc.planes)
    assert (sag.solved, sag.fallbacks) == (1, 0)
    assert (lat.active, lat.solved, lat.fallbacks, lat.failures) == (1, 0, 1, 1)
    assert lat.last_fallback == "error: RuntimeError"


def test_polygon_a_failing_joint_qp_gives_both_planes_the_lq_law():
    mpc = SupportMpc(_planes(), CHAMFERED, zmp_margin=MARGIN, solver=_Raises())
    for _ in range(3):
        assert mpc.step_planes(*BUSY, 0.0) == _lq(*BUSY, 0.0)
    for plane in mpc.planes:
        c = plane.counters
        assert (c.active, c.solved, c.fallbacks, c.failures) == (3, 0, 3, 3)


def test_the_periods_qp_time_is_one_budget_for_all_planes():
    # Rectangle: 0.3 ms a solve against 0.5 ms: the second plane's solve ends past the budget.
    clock = _Clock()
    solvers = [_Slow(clock, 0.3e-3), _Slow(clock, 0.3e-3)]
    mpc = SupportMpc(_planes(), zmp_margin=MARGIN, solver=solvers, time_budget=0.5e-3,
                     clock=clock)
    alone = SupportMpc.one_plane(SAGITTAL, SUPPORT_X, LIMITS, zmp_margin=MARGIN)
    outs = mpc.step_planes(*BUSY, 0.0)
    assert outs[0] == alone.step(*BUSY[0][0], 0.0, 0.0, 0.0)
    assert outs[1] == _lq(*BUSY, 0.0)[1]
    assert [p.counters.overruns for p in mpc.planes] == [0, 1]
    # 0.6 ms a solve: the first overruns, the second is not even tried.
    clock = _Clock()
    solvers = [_Slow(clock, 0.6e-3), _Slow(clock, 0.6e-3)]
    mpc = SupportMpc(_planes(), zmp_margin=MARGIN, solver=solvers, time_budget=0.5e-3,
                     clock=clock)
    assert mpc.step_planes(*BUSY, 0.0) == _lq(*BUSY, 0.0)
    assert [s.calls for s in solvers] == [1, 0]
    assert [p.counters.overruns for p in mpc.planes] == [1, 1]
    assert [p.counters.last_fallback for p in mpc.planes] == ["overrun", "overrun"]
    # Polygon: one joint solve over the budget, both planes fall back.
    clock = _Clock()
    mpc = SupportMpc(_planes(), CHAMFERED, zmp_margin=MARGIN, solver=_Slow(clock, 0.6e-3),
                     time_budget=0.5e-3, clock=clock)
    assert mpc.step_planes(*BUSY, 0.0) == _lq(*BUSY, 0.0)
    assert [(p.counters.overruns, p.counters.fallbacks) for p in mpc.planes] == [(1, 1)] * 2
    assert all(p.counters.solve_times == [pytest.approx(0.6e-3)] for p in mpc.planes)


@pytest.mark.parametrize("polygon", [None, CHAMFERED])
def test_injected_failures_hit_every_nth_solve_of_each_qp(polygon):
    mpc = support_mpc(_planes(), polygon, zmp_margin=MARGIN, time_budget=0.25,
                      inject_failure_every=2, clock=lambda: 0.0)
    solvers = [mpc.polygon_qp.solver] if polygon else [p.qp.solver for p in mpc.planes]
    assert all(isinstance(s, FailingSolver) and s.every == 2 for s in solvers)
    states = BUSY[0]
    for k in range(1, 7):
        outs = mpc.step_planes(states, *BUSY[1:], 0.0)
        if k % 2 == 0:
            assert outs == _lq(states, *BUSY[1:], 0.0)
        else:
            assert outs != _lq(states, *BUSY[1:], 0.0)
    for plane in mpc.planes:
        assert (plane.counters.failures, plane.counters.solved) == (3, 3)
    assert mpc.time_budget == pytest.approx(0.25 * DT)  # a fraction of the period


@pytest.mark.parametrize("polygon", [None, CHAMFERED])
def test_a_fault_in_the_mpcs_own_code_gives_the_lq_law(polygon, monkeypatch):
    import zmp_balance.control.mpc as mpc_module

    mpc = SupportMpc(_planes(robot=ROBOT), polygon, zmp_margin=MARGIN)

    def broken(*args):
        raise ZeroDivisionError("injected")

    monkeypatch.setattr(mpc_module, "nonlinear_zmp", broken)
    outs = mpc.step_planes(*BUSY, 0.0)
    assert outs == _lq(*BUSY, 0.0)
    assert [p.counters.last_fallback for p in mpc.planes] == ["error: ZeroDivisionError"] * 2
    assert [p.counters.failures for p in mpc.planes] == [1, 1]


# -- the planes' API and its errors ---------------------------------------------------------------

def test_each_plane_offers_what_a_supervisor_uses():
    mpc = SupportMpc(_planes(), CHAMFERED, zmp_margin=MARGIN)
    fresh = SupportMpc([_planes()[0], MpcPlane(LATERAL, (4.0, 12.0), SUPPORT_P, axis="y",
                                               sign=-1.0)], CHAMFERED, zmp_margin=MARGIN)
    lat = mpc.planes[1]
    assert np.array_equal(lat.gain, LATERAL.K) and lat.limits == LIMITS
    lat.set_limits((4.0, 12.0))
    assert lat.limits == (4.0, 12.0) and mpc.planes[0].limits == LIMITS
    assert np.array_equal(lat.prediction.lo, fresh.planes[1].prediction.lo)
    with pytest.raises(ValueError):
        lat.set_limits((math.nan, 1.0))
    assert lat.limits == (4.0, 12.0)
    lat.reset(0.1, -0.2)
    assert (lat.z, lat.v) == (0.1, -0.2) and (mpc.planes[0].z, mpc.planes[0].v) == (0.0, 0.0)
    assert lat.match_command(0.01, 0.02, 0.0, 0.0, 1.0, -2.0)
    assert lat.law(0.01, 0.02, 0.0, 0.0, lat.z, lat.v) == pytest.approx((1.0, -2.0))


def test_non_finite_input_raises_before_any_integrator_moves():
    mpc = SupportMpc(_planes(), zmp_margin=MARGIN)
    with pytest.raises(ValueError, match="finite"):
        mpc.step_planes([[0.0] * 4, [0.0, math.nan, 0.0, 0.0]], [0.01, 0.0], [0.0, 0.0], DT)
    with pytest.raises(ValueError, match="2 plane"):
        mpc.step_planes([[0.0] * 4], [0.0], [0.0], DT)
    assert [(p.z, p.v) for p in mpc.planes] == [(0.0, 0.0)] * 2
    assert [p.counters.periods for p in mpc.planes] == [0, 0]


def test_bad_planes_and_polygons_are_rejected_in_one_line():
    one = _planes()[:1]
    with pytest.raises(ValueError, match="polygon needs two planes, axes x and y"):
        SupportMpc(one, CHAMFERED, zmp_margin=MARGIN)
    with pytest.raises(ValueError, match="axes x and y"):
        SupportMpc([_planes()[0], _planes()[0]], CHAMFERED, zmp_margin=MARGIN)
    with pytest.raises(ValueError, match="counterclockwise"):
        SupportMpc(_planes(), CHAMFERED[::-1], zmp_margin=MARGIN)
    with pytest.raises(ValueError, match="convex"):
        SupportMpc(_planes(), ((0, 0), (0.2, 0), (0.05, 0.02), (0.2, 0.05), (0, 0.05)),
                   zmp_margin=MARGIN)
    star = [(0.1 * math.cos(4 * math.pi * k / 5), 0.1 * math.sin(4 * math.pi * k / 5))
            for k in range(5)]  # every turn to the left, twice around
    with pytest.raises(ValueError, match="once around"):
        SupportMpc(_planes(), star, zmp_margin=MARGIN)
    with pytest.raises(ValueError, match="nothing inside"):
        SupportMpc(_planes(), RECTANGLE, zmp_margin=0.05)
    with pytest.raises(ValueError, match="same rate"):
        SupportMpc([_planes()[0], MpcPlane(two_mass_servo_design(ROBOT, rate_hz=250.0),
                                           LIMITS, SUPPORT_P, axis="y", sign=-1.0)],
                   zmp_margin=MARGIN)
    with pytest.raises(ValueError, match="support_interval"):
        SupportMpc(_planes(support=False), zmp_margin=MARGIN)
    with pytest.raises(ValueError, match="one solver per plane"):
        SupportMpc(_planes(), zmp_margin=MARGIN, solver=daqp_solver())
    with pytest.raises(ValueError, match="axis"):
        MpcPlane(LATERAL, LIMITS, SUPPORT_P, axis="z")
    with pytest.raises(ValueError, match="sign"):
        MpcPlane(LATERAL, LIMITS, SUPPORT_P, axis="y", sign=0.5)
    two = SupportMpc(_planes(), zmp_margin=MARGIN)
    with pytest.raises(ValueError, match="step_planes"):
        two.step(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, DT)
    with pytest.raises(AttributeError, match="planes"):
        _ = two.counters
    assert getattr(two, "counters", None) is None  # as analysis.support reads it
    # Without intervals, the polygon alone.
    SupportMpc(_planes(support=False), CHAMFERED, zmp_margin=MARGIN)


def test_polygon_half_planes_and_the_hull_of_two_feet():
    # Two soles 0.25 × 0.1 m, 0.2 m apart in y: the double-support hull is their rectangle.
    feet = [(x, y + dy) for dy in (-0.1, 0.1) for x in (-0.05, 0.2) for y in (-0.05, 0.05)]
    hull = convex_hull(feet)
    assert np.array(hull) == pytest.approx(np.array([(-0.05, -0.15), (0.2, -0.15), (0.2, 0.15),
                                                     (-0.05, 0.15)]), abs=1e-15)
    a, b = polygon_half_planes(hull, 0.01)
    assert a == pytest.approx(np.array([[0, -1], [1, 0], [0, 1], [-1, 0]]), abs=1e-15)
    assert b == pytest.approx([0.14, 0.19, 0.14, 0.04])
    # The inradius decides whether a margin leaves anything: a right triangle's is (2 − √2) / 2.
    a, b = polygon_half_planes([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)])
    assert inradius(a, b) == pytest.approx((2.0 - math.sqrt(2.0)) / 2.0, rel=1e-12)
    polygon_half_planes([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)], 0.29)
    with pytest.raises(ValueError, match="nothing inside"):
        polygon_half_planes([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)], 0.293)
    # A staggered stance: 6 vertices, all counterclockwise.
    staggered = convex_hull([(x, y + dy) for dx, dy in ((0.0, -0.1), (0.15, 0.1))
                             for x in (-0.05 + dx, 0.2 + dx) for y in (-0.05, 0.05)])
    assert len(staggered) == 6
    polygon_half_planes(staggered)
