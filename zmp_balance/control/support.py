"""The support region on the floor (ROS-free): a convex polygon, shrunk by a margin, and the
nearest point inside it.

With ``planes: [sagittal, lateral]`` and a ``support_polygon`` (the hull of both soles in
double support, ``zmp_analysis fit`` prints it) the ZMP is bounded in x and y together: the
support MPC keeps its prediction inside the polygon less ``mpc.zmp_margin``
(control/mpc.py), and the supervisor clamps every reference (x, y) to the polygon less
``reference_margin`` (:meth:`SupportPolygon.clamp`): a reference inside the rectangle of the
two support intervals but past a cut corner would otherwise sit beyond the MPC's bound and
wind the integrators up against it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from zmp_balance.control.mpc import polygon_half_planes

__all__ = ["SupportPolygon"]


class SupportPolygon:
    """A convex polygon ``vertices`` [(x, y), ...] [m] (counterclockwise) shrunk by
    ``margin`` [m]; ValueError (one line) for a polygon that is not convex and
    counterclockwise, or a margin that leaves nothing inside."""

    def __init__(self, vertices: Sequence[Sequence[float]], margin: float = 0.0) -> None:
        self.vertices = tuple((float(x), float(y)) for x, y in vertices)
        self.margin = float(margin)
        self.normals, self.offsets = polygon_half_planes(self.vertices, self.margin)
        # The shrunk polygon's corners: where consecutive edges' shifted lines meet.
        a, b = self.normals, self.offsets
        corners = []
        for k in range(len(b)):
            m = np.array([a[k - 1], a[k]])
            corners.append(np.linalg.solve(m, np.array([b[k - 1], b[k]])))
        self.corners = np.array(corners)

    def contains(self, x: float, y: float, tol: float = 1e-12) -> bool:
        return bool(np.all(self.normals @ np.array([x, y]) <= self.offsets + tol))

    def clamp(self, x: float, y: float) -> tuple[float, float]:
        """(x, y) itself when inside the shrunk polygon, else its nearest point on the edge."""
        if self.contains(x, y):
            return x, y
        point = np.array([x, y])
        best, best_gap = point, np.inf
        corners = self.corners
        for k in range(len(corners)):
            start, end = corners[k], corners[(k + 1) % len(corners)]
            edge = end - start
            t = float(np.clip(np.dot(point - start, edge) / np.dot(edge, edge), 0.0, 1.0))
            candidate = start + t * edge
            gap = float(np.hypot(*(candidate - point)))
            if gap < best_gap:
                best, best_gap = candidate, gap
        return float(best[0]), float(best[1])

    def bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The shrunk polygon's x and y ranges [m]."""
        return ((float(self.corners[:, 0].min()), float(self.corners[:, 0].max())),
                (float(self.corners[:, 1].min()), float(self.corners[:, 1].max())))
