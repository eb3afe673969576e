"""What the controller shows in RViz or Foxglove, as plain marker descriptions (ROS-free).

:func:`balance_markers` gives the markers of ``zmp/markers`` (the node turns them into a
``visualization_msgs/MarkerArray`` in ``frame_id``): the support polygon as a line strip on
the floor, and three spheres on the floor, the measured ZMP (red), its reference (green) and
the projection of the two-mass model's centre of mass (blue). Each has a namespace of its own
and id 0, so every message replaces the previous one.

Floor coordinates (x forward, y left, z up, REP 103) come from the planes: a plane's
coordinate p (ZMP, reference, CoM) is on the floor at sign · p along the plane's axis
(``PlaneConfig.axis``, ``PlaneConfig.sign``: x for the sagittal plane, −p on y for the
lateral one); with one plane the other coordinate is 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from zmp_balance.control.model import RobotParameters

__all__ = [
    "COLORS",
    "LINE_WIDTH",
    "SPHERE_DIAMETER",
    "MarkerShape",
    "PlanePoint",
    "balance_markers",
    "com_position",
    "plane_points",
    "support_outline",
]

LINE_WIDTH = 0.005
"""Width of the support polygon's line [m]."""
SPHERE_DIAMETER = 0.03
"""Diameter of the ZMP, reference and CoM spheres [m]."""
COLORS = {
    "support": (0.9, 0.9, 0.9, 1.0),
    "zmp": (1.0, 0.0, 0.0, 1.0),
    "reference": (0.0, 1.0, 0.0, 1.0),
    "com": (0.0, 0.0, 1.0, 1.0),
}
"""RGBA of each namespace."""


@dataclass(frozen=True)
class MarkerShape:
    """One marker: ``namespace`` and ``id`` (stable), ``kind`` ``line_strip`` or ``sphere``,
    ``points`` [(x, y, z)] [m] in frame_id (a sphere: its centre), ``scale`` [m] (line width
    or sphere diameter), ``color`` RGBA in [0, 1]."""

    namespace: str
    id: int
    kind: str
    points: tuple[tuple[float, float, float], ...]
    scale: float
    color: tuple[float, float, float, float]


@dataclass(frozen=True)
class PlanePoint:
    """One plane's values in its own coordinate p [m]: ``axis`` 0 (x) or 1 (y) and ``sign``
    (floor = sign · p), the measured ZMP, the reference and the CoM projection (NaN: not
    known yet)."""

    axis: int
    sign: float
    zmp: float
    reference: float
    com: float


def com_position(robot: RobotParameters, theta1: float, theta2: float) -> float:
    """The horizontal coordinate [m] of the two point masses' centre of mass from the ankle,
    in the plane: (m1 l1 sin θ1 + m2 (l1 sin θ1 + l2 sin(θ1 + θ2))) / (m1 + m2); θ1 [rad]
    the lower link from the vertical, θ2 [rad] the upper link relative to it."""
    m1, m2, l1, l2 = robot.m1, robot.m2, robot.l1, robot.l2
    x1 = l1 * math.sin(theta1)
    x2 = x1 + l2 * math.sin(theta1 + theta2)
    return (m1 * x1 + m2 * x2) / (m1 + m2)


def support_outline(polygon: Sequence[Sequence[float]] | None,
                    x_interval: Sequence[float], y_interval: Sequence[float]
                    ) -> tuple[tuple[float, float], ...]:
    """The support polygon's vertices [(x, y)] [m], closed (the first vertex repeated last):
    ``polygon`` as given, or without one the rectangle ``x_interval`` × ``y_interval``
    ([low, high] each, on the floor) counterclockwise from (x_low, y_low)."""
    if polygon:
        vertices = [(float(x), float(y)) for x, y in polygon]
    else:
        x0, x1 = (float(v) for v in x_interval)
        y0, y1 = (float(v) for v in y_interval)
        vertices = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    return (*vertices, vertices[0])


def _floor(planes: Sequence[PlanePoint], field: str) -> tuple[float, float, float] | None:
    if not planes:
        return None
    xy = [0.0, 0.0]
    for plane in planes:
        value = getattr(plane, field)
        if not math.isfinite(value):
            return None
        xy[plane.axis] = plane.sign * value
    return xy[0], xy[1], 0.0


def balance_markers(outline: Sequence[Sequence[float]], planes: Sequence[PlanePoint]
                    ) -> list[MarkerShape]:
    """The markers of ``zmp/markers``: ``support`` (the closed ``outline`` [(x, y)] as a
    line strip at z = 0), then the spheres ``zmp``, ``reference`` and ``com`` on the floor
    (z = 0) where every plane knows the value (a sphere of a value not known yet is left
    out). Every coordinate is finite."""
    shapes = []
    points = tuple((float(x), float(y), 0.0) for x, y in outline)
    if points and all(math.isfinite(c) for p in points for c in p):
        shapes.append(MarkerShape("support", 0, "line_strip", points, LINE_WIDTH,
                                  COLORS["support"]))
    for namespace in ("zmp", "reference", "com"):
        centre = _floor(planes, namespace)
        if centre is not None:
            shapes.append(MarkerShape(namespace, 0, "sphere", (centre,), SPHERE_DIAMETER,
                                      COLORS[namespace]))
    return shapes


def plane_points(supervisor: Any) -> list[PlanePoint]:
    """Each plane's :class:`PlanePoint` from a running ``control.supervisor.Supervisor``: the
    newest measured ZMP and joints (NaN until they arrived after the last restart), the
    reference in use (NaN before the first command)."""
    out = []
    for sup in supervisor.planes:
        plane = sup.plane
        has_zmp = sup.zmp_time != -math.inf
        has_state = sup.state_time != -math.inf
        out.append(PlanePoint(
            axis=plane.axis, sign=plane.sign,
            zmp=sup.zmp if has_zmp else math.nan,
            reference=sup.reference if sup.reference is not None else math.nan,
            com=com_position(plane.robot, sup.theta1, sup.theta2) if has_state else math.nan))
    return out
