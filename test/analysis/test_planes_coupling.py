"""The 3-D two-link robot of analysis.planes: its ZMP by hand at rest, the planar ZMP when one
plane stands still, and the coupling cost growing with how far both planes move."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.analysis.planes import coupled_run, coupled_zmp, coupling_cost, decoupled_run
from zmp_balance.config import controller_config
from zmp_balance.control.model import RobotParameters, nonlinear_zmp

ROBOT = RobotParameters()
BOTH = controller_config({"planes": ["sagittal", "lateral"]})


def test_at_rest_the_zmp_is_the_centre_of_mass_of_the_rolled_then_pitched_links():
    t1, t2, f1, f2 = 0.1, -0.3, 0.05, 0.2
    # Roll next to the foot, then pitch: a link along R_x(f) R_y(t) e_z points along
    # (sin t, -sin f cos t, cos f cos t). The upper link: R_x(f1) R_y(t1) R_x(f2) R_y(t2) e_z.
    lower = np.array([math.sin(t1), -math.sin(f1) * math.cos(t1), math.cos(f1) * math.cos(t1)])
    c, s = math.cos, math.sin
    rx = lambda a: np.array([[1, 0, 0], [0, c(a), -s(a)], [0, s(a), c(a)]])  # noqa: E731
    ry = lambda a: np.array([[c(a), 0, s(a)], [0, 1, 0], [-s(a), 0, c(a)]])  # noqa: E731
    upper = rx(f1) @ ry(t1) @ rx(f2) @ ry(t2) @ np.array([0.0, 0.0, 1.0])
    r1 = ROBOT.l1 * lower
    r2 = r1 + ROBOT.l2 * upper
    com = (ROBOT.m1 * r1 + ROBOT.m2 * r2) / ROBOT.total_mass
    x, y = coupled_zmp(ROBOT, (t1, t2, f1, f2), (0, 0, 0, 0), (0, 0, 0, 0))
    assert (x, y) == pytest.approx((com[0], com[1]), abs=1e-7)


@pytest.mark.parametrize("pitch", [True, False])
def test_one_plane_still_is_the_planar_two_mass_zmp(pitch):
    q, dq, ddq = (0.1, -0.3), (0.4, -0.7), (2.0, -5.0)
    planar = nonlinear_zmp(ROBOT, *q, *dq, *ddq)
    if pitch:
        x, y = coupled_zmp(ROBOT, (*q, 0, 0), (*dq, 0, 0), (*ddq, 0, 0))
        assert (x, y) == pytest.approx((planar, 0.0), abs=1e-7)
    else:
        x, y = coupled_zmp(ROBOT, (0, 0, *q), (0, 0, *dq), (0, 0, *ddq))
        assert (x, y) == pytest.approx((0.0, -planar), abs=1e-7)  # roll: p = -y


def test_a_step_in_one_plane_is_the_decoupled_response():
    for step in ((0.1, 0.0), (0.0, 0.03)):
        coupled, decoupled = coupled_run(BOTH, step, 3.0), decoupled_run(BOTH, step, 3.0)
        assert np.max(np.abs(coupled.x - decoupled.x)) < 1e-7
        assert np.max(np.abs(coupled.y - decoupled.y)) < 1e-7


def test_the_coupling_costs_little_for_small_steps_and_much_for_large_ones():
    small = coupling_cost(BOTH, (0.02, 0.03), 5.0)
    large = coupling_cost(BOTH, (0.1, 0.03), 5.0)
    assert max(small.max_difference) < 1e-3
    assert large.max_difference[1] > 0.01  # the lateral ZMP 1 cm off the decoupled one
    for cost in (small, large):  # both still settle on the reference
        assert all(m.settling_time is not None for m in cost.coupled)


def test_mujoco_rigid_bodies_shrunk_to_points_are_the_point_mass_3d_robot():
    pytest.importorskip("mujoco")
    from zmp_balance.analysis.planes import rigid_body_run

    # An independent model of the same chain (MuJoCo's joints listed roll then pitch, its
    # own dynamics and F/T sensor): with tiny spheres it is the point-mass 3-D robot, up to
    # MuJoCo's semi-implicit Euler (60 µm over 5 s at 1 kHz).
    rigid = rigid_body_run(BOTH, (0.1, 0.03), 5.0, radii=(1e-3, 1e-3))
    points = coupled_run(BOTH, (0.1, 0.03), 5.0)
    assert np.max(np.abs(rigid.x - points.x)) < 2e-4
    assert np.max(np.abs(rigid.y - points.y)) < 2e-4
    assert np.max(np.abs(rigid.y - decoupled_run(BOTH, (0.1, 0.03), 5.0).y)) > 0.01
