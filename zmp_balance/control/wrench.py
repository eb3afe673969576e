"""The ZMP from foot force/torque sensor wrenches (ROS-free).

A 6-axis force/torque sensor between ankle and sole reads the wrench (f, τ_S) that the sole
transmits to the robot above it: the ground reaction less the sole's own weight and inertia
(nothing, for a sole of negligible mass). Its frame has z normal to the sole, pointing up, and
its origin S at ``height`` d above the sole plane (REP 103 axes: x forward, y left).

The moment of that wrench about a point P of the sole plane is τ_P = τ_S + (S − P) × f. The
ZMP (centre of pressure) is the P where τ_P has no x and y components (Kajita et al.,
*Introduction to Humanoid Robotics*, eq. 3.26):

    p_x = −(τ_y + d f_x) / f_z,        p_y = (τ_x − d f_y) / f_z,

in the sensor frame, on the sole plane. With two feet in contact, each foot's ZMP in a common
frame is weighted by its normal force: p = Σ p_i f_z,i / Σ f_z,i.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["FootWrench", "NoContactError", "combined_zmp", "zmp_from_wrench"]


@dataclass(frozen=True, slots=True)
class FootWrench:
    """One sensor's reading [N, N·m] in its own frame, and where that frame is.

    ``position``: the sensor frame's origin (x, y) in the common frame [m] (its axes are
    parallel to the common frame's); ``height``: d, the origin's height above the sole [m].
    """

    force: tuple[float, float, float]
    torque: tuple[float, float, float]
    position: tuple[float, float] = (0.0, 0.0)
    height: float = 0.0


class NoContactError(ValueError):
    """No foot presses on the floor with at least the minimum normal force: no ZMP exists."""


def zmp_from_wrench(force: Sequence[float], torque: Sequence[float], height: float = 0.0,
                    min_normal_force: float = 0.0) -> tuple[float, float]:
    """The ZMP (x, y) [m] on the sole plane, in the sensor frame, of one foot's wrench.

    Raises NoContactError when f_z <= ``min_normal_force`` (a foot in the air, or pulled up:
    no centre of pressure), ValueError for a non-finite wrench.
    """
    fx, fy, fz = (float(v) for v in force)
    tx, ty, _ = (float(v) for v in torque)
    if not all(math.isfinite(v) for v in (fx, fy, fz, tx, ty, height)):
        raise ValueError("wrench has non-finite entries")
    if not fz > max(min_normal_force, 0.0):
        raise NoContactError(f"normal force {fz:.6g} N is not above {min_normal_force:g} N")
    return -(ty + height * fx) / fz, (tx - height * fy) / fz


def combined_zmp(wrenches: Sequence[FootWrench], min_normal_force: float = 0.0
                 ) -> tuple[float, float]:
    """The ZMP (x, y) [m] of one or more feet, in the common frame.

    Feet whose normal force is not above ``min_normal_force`` are out of contact and left out;
    NoContactError when none is left (the robot is not standing: no ZMP to control).
    """
    total = px = py = 0.0
    for wrench in wrenches:
        try:
            x, y = zmp_from_wrench(wrench.force, wrench.torque, wrench.height, min_normal_force)
        except NoContactError:
            continue
        fz = float(wrench.force[2])
        total += fz
        px += (wrench.position[0] + x) * fz
        py += (wrench.position[1] + y) * fz
    if total <= 0.0:
        raise NoContactError(f"no foot has a normal force above {min_normal_force:g} N")
    return px / total, py / total
