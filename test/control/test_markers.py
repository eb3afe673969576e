"""The geometry of zmp/markers (control/markers.py) against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from zmp_balance.config import controller_config
from zmp_balance.control.controller import BalanceController
from zmp_balance.control.markers import (
    COLORS,
    PlanePoint,
    balance_markers,
    com_position,
    plane_points,
    support_outline,
)
from zmp_balance.control.model import RobotParameters


def com_of_point_masses(robot: RobotParameters, theta1: float, theta2: float) -> np.ndarray:
    """The centre of mass (x, z) of the two point masses from their positions: m1 at the end
    of the lower link (l1 from the ankle, θ1 from the vertical), m2 l2 further along the
    upper link (θ1 + θ2 from the vertical)."""
    p1 = robot.l1 * np.array([math.sin(theta1), math.cos(theta1)])
    p2 = p1 + robot.l2 * np.array([math.sin(theta1 + theta2), math.cos(theta1 + theta2)])
    return (robot.m1 * p1 + robot.m2 * p2) / (robot.m1 + robot.m2)


@pytest.mark.parametrize(("theta1", "theta2"), [(0.0, 0.0), (0.02, 0.0), (0.1, -0.3),
                                                (-0.2, 0.5)])
def test_com_position_is_the_point_masses_centre_of_mass(theta1, theta2):
    robot = RobotParameters()
    assert com_position(robot, theta1, theta2) == pytest.approx(
        com_of_point_masses(robot, theta1, theta2)[0], abs=1e-15)


def test_com_position_by_hand():
    # Paper robot (m1 30, m2 40 kg; l1 1, l2 0.5 m), θ1 = 0.1, θ2 = −0.1: m1 at
    # sin 0.1 = 0.0998334 m, m2 upright above it: (30 + 40) · 0.0998334 / 70 = 0.0998334 m.
    assert com_position(RobotParameters(), 0.1, -0.1) == pytest.approx(0.0998334166, abs=1e-9)
    # θ1 = 0, θ2 = 0.2: m1 over the ankle, m2 at 0.5 sin 0.2 = 0.0993347 m; 40/70 of it.
    assert com_position(RobotParameters(), 0.0, 0.2) == pytest.approx(
        40.0 / 70.0 * 0.5 * math.sin(0.2), abs=1e-15)


def test_support_outline_is_the_rectangle_or_the_polygon_closed():
    assert support_outline(None, [-0.05, 0.2], [-0.05, 0.05]) == (
        (-0.05, -0.05), (0.2, -0.05), (0.2, 0.05), (-0.05, 0.05), (-0.05, -0.05))
    polygon = [(0.0, 0.0), (0.2, 0.0), (0.1, 0.15)]
    assert support_outline(polygon, [-1.0, 1.0], [-1.0, 1.0]) == (
        (0.0, 0.0), (0.2, 0.0), (0.1, 0.15), (0.0, 0.0))


def test_one_plane_puts_every_sphere_on_x():
    outline = support_outline(None, [-0.05, 0.2], [-0.05, 0.05])
    shapes = balance_markers(outline, [PlanePoint(0, 1.0, zmp=0.03, reference=0.1, com=0.02)])
    by_ns = {s.namespace: s for s in shapes}
    assert [s.namespace for s in shapes] == ["support", "zmp", "reference", "com"]
    assert all(s.id == 0 for s in shapes)
    assert by_ns["support"].kind == "line_strip"
    assert by_ns["support"].points == tuple((x, y, 0.0) for x, y in outline)
    assert by_ns["zmp"].points == ((0.03, 0.0, 0.0),)
    assert by_ns["reference"].points == ((0.1, 0.0, 0.0),)
    assert by_ns["com"].points == ((0.02, 0.0, 0.0),)
    assert by_ns["zmp"].color == COLORS["zmp"] == (1.0, 0.0, 0.0, 1.0)
    assert by_ns["reference"].color[:3] == (0.0, 1.0, 0.0)
    assert by_ns["com"].color[:3] == (0.0, 0.0, 1.0)


def test_the_lateral_plane_is_minus_y():
    planes = [PlanePoint(0, 1.0, zmp=0.03, reference=0.1, com=0.02),
              PlanePoint(1, -1.0, zmp=0.01, reference=-0.02, com=0.005)]
    by_ns = {s.namespace: s for s in balance_markers([], planes)}
    assert "support" not in by_ns  # no outline, no line
    assert by_ns["zmp"].points == ((0.03, -0.01, 0.0),)
    assert by_ns["reference"].points == ((0.1, 0.02, 0.0),)
    assert by_ns["com"].points == ((0.02, -0.005, 0.0),)


def test_a_value_not_known_yet_leaves_its_sphere_out():
    shapes = balance_markers([(0.0, 0.0), (1.0, 0.0)],
                             [PlanePoint(0, 1.0, zmp=0.03, reference=math.nan, com=0.02),
                              PlanePoint(1, -1.0, zmp=math.nan, reference=0.0, com=0.0)])
    assert [s.namespace for s in shapes] == ["support", "com"]
    assert balance_markers([(math.inf, 0.0), (0.0, 0.0)], []) == []  # nothing non-finite


def test_plane_points_of_a_running_controller():
    config = controller_config({"planes": ["sagittal", "lateral"]})
    core = BalanceController(config, clock=lambda: 0.0)
    assert all(math.isnan(v) for p in plane_points(core.supervisor)
               for v in (p.zmp, p.reference, p.com))
    core.activate(0.0)
    names = ["ankle_pitch", "waist_pitch", "ankle_roll", "waist_roll"]
    core.on_zmp(0.015, -0.01, 0.0)
    core.on_joint_state(names, [0.02, 0.0, 0.01, -0.02], [0.0] * 4, 0.0)
    core.tick(0.0)
    sagittal, lateral = plane_points(core.supervisor)
    assert (sagittal.axis, sagittal.sign, lateral.axis, lateral.sign) == (0, 1.0, 1, -1.0)
    assert sagittal.zmp == pytest.approx(0.015) and lateral.zmp == pytest.approx(0.01)
    assert sagittal.reference == pytest.approx(0.015)  # the first measured ZMP, held
    robot, lateral_robot = config.planes[0].robot, config.planes[1].robot
    assert sagittal.com == pytest.approx(com_of_point_masses(robot, 0.02, 0.0)[0])
    assert lateral.com == pytest.approx(com_of_point_masses(lateral_robot, 0.01, -0.02)[0])
    com = {s.namespace: s for s in balance_markers([], [sagittal, lateral])}["com"]
    assert com.points[0][1] == pytest.approx(-lateral.com)
