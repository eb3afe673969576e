"""Both planes on the point-mass engine (ROS-free): two independent two-mass plants.

``planes: [sagittal, lateral]`` models the robot as two decoupled planar robots (docs/planes.md):
the sagittal plant (``PlantSimulator`` of ``config``: pitch joints, ZMP x) and the lateral
plant (``PlantSimulator`` of ``config.lateral``: roll joints, its own robot parameters and
limits). The lateral plant's ZMP p is the lateral model's coordinate p = −y
(``params.LATERAL_ZMP_SIGN``): by REP 103 a roll θ about +x takes a point at height z to
y = −z sin θ, so the two-mass model of the sagittal plane, written for x with pitch, gives −y
with roll. This is the 3-D robot with the planes decoupled: a point mass at
(x_i, y_i, z_i) whose x follows the pitch angles and y the roll angles, each plane with its
own masses and lengths, and no term of one plane's motion in the other's ZMP.

The foot force/torque reading combines them so that its centre of pressure is (x, y) of the
two plants: f = (f_x, −f_p, f_z) and τ = (y f_z, τ_y, 0) with f_x, f_z, τ_y the sagittal
plant's ground wrench, f_p the lateral plant's horizontal force and y its true ZMP; then
``zmp_from_wrench`` gives x = −τ_y / f_z and y = τ_x / f_z exactly (the normal force is the
sagittal plant's: one robot has one weight).
"""

from __future__ import annotations

import math
from dataclasses import replace

from zmp_balance.control.model import LATERAL_ZMP_SIGN
from zmp_balance.plants.base import PlantSample
from zmp_balance.plants.options import PlantConfig
from zmp_balance.plants.point_mass import PlantSimulator

__all__ = ["PlanesPlant"]


class PlanesPlant:
    """The sagittal and the lateral point-mass plants, stepped together.

    Presents the engine interface the node uses (``advance_to``, ``sample``, counters, the
    sagittal ``command``/``push``) plus :meth:`command_planes`, :meth:`push_lateral` and
    :attr:`lateral_sample`, the lateral plant's newest sample (ZMP in p = −y)."""

    def __init__(self, config: PlantConfig, start_time: float = 0.0) -> None:
        if config.lateral is None:
            raise ValueError("PlanesPlant needs planes [sagittal, lateral]")
        self.config = config
        self.sagittal = PlantSimulator(config, start_time)
        self.lateral = PlantSimulator(config.lateral, start_time)
        self.lateral_sample: PlantSample | None = None
        self.zmp_y = 0.0  # the published (noisy) lateral ZMP y [m]
        self.zmp_y_true = 0.0

    # -- counters and time of the pair ---------------------------------------------------

    @property
    def time(self) -> float:
        return self.sagittal.time

    @property
    def steps(self) -> int:
        return self.sagittal.steps

    @property
    def dropped_steps(self) -> int:
        return self.sagittal.dropped_steps

    @property
    def commands(self) -> int:
        return self.sagittal.commands

    @property
    def commands_clipped(self) -> int:
        return self.sagittal.commands_clipped + self.lateral.commands_clipped

    @property
    def commands_rejected(self) -> int:
        return self.sagittal.commands_rejected

    @commands_rejected.setter
    def commands_rejected(self, value: int) -> None:
        self.sagittal.commands_rejected = value

    @property
    def pushes(self) -> int:
        return self.sagittal.pushes + self.lateral.pushes

    # -- inputs --------------------------------------------------------------------------

    def command_planes(self, u: tuple[float, float, float, float], now: float) -> bool:
        """[θ̈1, θ̈2 sagittal, θ̈1, θ̈2 lateral]: both planes, or (one non-finite) neither."""
        if not all(math.isfinite(x) for x in u):
            self.sagittal.commands_rejected += 1
            return False
        return self.sagittal.command(u[0], u[1], now) and self.lateral.command(u[2], u[3], now)

    def command(self, u1: float, u2: float, now: float) -> bool:
        raise ValueError("planes [sagittal, lateral]: the command has 4 values "
                         "(command_planes)")

    def push(self, delta_dtheta1: float, delta_dtheta2: float) -> bool:
        """Velocity impulse on the sagittal joints."""
        return self.sagittal.push(delta_dtheta1, delta_dtheta2)

    def push_lateral(self, delta_dtheta1: float, delta_dtheta2: float) -> bool:
        """Velocity impulse [rad/s] on the lateral (roll) joints."""
        return self.lateral.push(delta_dtheta1, delta_dtheta2)

    # -- time and outputs ----------------------------------------------------------------

    def advance_to(self, now: float) -> int:
        count = self.sagittal.advance_to(now)
        self.lateral.advance_to(now)
        return count

    def sample(self) -> PlantSample:
        """The sagittal sample with the combined foot wrench and support-edge flag; the
        lateral one in :attr:`lateral_sample`, its ZMP y in :attr:`zmp_y`."""
        sagittal = self.sagittal.sample()
        lateral = self.lateral.sample()
        self.lateral_sample = lateral
        sign = LATERAL_ZMP_SIGN
        self.zmp_y = sign * lateral.zmp
        self.zmp_y_true = y = sign * lateral.zmp_true
        fx, _, fz = sagittal.force
        fp = lateral.force[0]
        return replace(sagittal, at_support_edge=sagittal.at_support_edge
                       or lateral.at_support_edge,
                       force=(fx, sign * fp, fz), torque=(y * fz, sagittal.torque[1], 0.0))
