"""Several planes, one robot (ROS-free): a :class:`~zmp_balance.control.supervisor.Supervisor`
per plane under one watchdog (docs/planes.md).

Each plane is the paper's two-mass servo on its own joint pair, with its own configuration
(``ControllerConfig.plane_configs()``): the sagittal plane (ZMP x, pitch joints) and, with
``planes: [sagittal, lateral]``, the lateral plane (ZMP y, roll joints). The lateral plane is
the same two-mass model in the roll angles with the ZMP coordinate p = −y
(``params.LATERAL_ZMP_SIGN``): by REP 103 a positive roll about +x takes the body towards −y,
where a positive pitch about +y takes it towards +x. So its supervisor reads −y of the
measured ZMP and of the reference, and its support interval is the y interval mirrored; the
joint angles and commands pass unchanged.

:class:`PlanesSupervisor` feeds every plane's supervisor from the same messages (each finds its
own joints by name in a joint state) and decides staleness once for the whole robot: when any
plane's joint state or ZMP is older than ``state_timeout`` (or no foot is in contact), every
plane is in safe mode, and all resume together. The command is the planes' commands in the
order of ``plane_configs()``: [θ̈ joint_names..., θ̈ lateral.joint_names...]. With one plane
it is the plane's Supervisor, call for call (the default behaves as before planes existed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from zmp_balance.control.supervisor import Mode, Rejection, Supervisor
from zmp_balance.params import LATERAL_ZMP_SIGN, ControllerConfig

__all__ = ["PlanesSupervisor"]


class PlanesSupervisor:
    """A Supervisor per plane, one watchdog and one safe mode for all of them."""

    def __init__(self, config: ControllerConfig, controllers: Sequence[Any]) -> None:
        planes = config.plane_configs()
        if len(controllers) != len(planes):
            raise ValueError(f"{len(planes)} plane(s) but {len(controllers)} controller(s)")
        self.names = tuple(name for name, _ in planes)
        self.supervisors = tuple(Supervisor(plane_config, controller)
                                 for (_, plane_config), controller in zip(planes, controllers,
                                                                          strict=True))
        self.sagittal = self.supervisors[0]
        self.lateral = self.supervisors[1] if len(self.supervisors) > 1 else None

    @property
    def mode(self) -> Mode:
        """The robot's watchdog state (every plane's: they change together)."""
        return self.sagittal.mode

    def configure(self, config: ControllerConfig) -> None:
        for supervisor, (_, plane_config) in zip(self.supervisors, config.plane_configs(),
                                                 strict=True):
            supervisor.configure(plane_config)

    # -- inputs ------------------------------------------------------------------------------

    def on_joint_state(self, names: Sequence[str], positions: Sequence[float],
                       velocities: Sequence[float], now: float
                       ) -> tuple[Supervisor, Rejection] | None:
        """Every plane reads its joints; the first plane that rejects the message and why."""
        rejected = None
        for supervisor in self.supervisors:
            rejection = supervisor.on_joint_state(names, positions, velocities, now)
            if rejection is not None and rejected is None:
                rejected = (supervisor, rejection)
        return rejected

    def on_zmp(self, x: float, y: float, now: float) -> tuple[Supervisor, Rejection] | None:
        """The measured ZMP (x, y) [m]; y only matters to the lateral plane (p = −y)."""
        rejected = None
        rejection = self.sagittal.on_zmp(x, now)
        if rejection is not None:
            rejected = (self.sagittal, rejection)
        if self.lateral is not None:
            rejection = self.lateral.on_zmp(LATERAL_ZMP_SIGN * y, now)
            if rejection is not None and rejected is None:
                rejected = (self.lateral, rejection)
        return rejected

    def on_reference(self, x: float, y: float) -> tuple[Supervisor, Rejection] | None:
        """The ZMP reference (x, y) [m], each clamped to its plane's support interval."""
        rejected = None
        rejection = self.sagittal.on_reference(x)
        if rejection is not None:
            rejected = (self.sagittal, rejection)
        if self.lateral is not None:
            rejection = self.lateral.on_reference(LATERAL_ZMP_SIGN * y)
            if rejection is not None and rejected is None:
                rejected = (self.lateral, rejection)
        return rejected

    def on_wrench(self, index: int, frame_id: str, force: Sequence[float],
                  torque: Sequence[float], now: float) -> Rejection | None:
        """A foot wrench (``zmp_source: wrench``): the sagittal supervisor validates it and
        computes the ZMP (x, y); a new one also gives the lateral plane its y."""
        sagittal = self.sagittal
        measured = sagittal.counters.zmp_measurements
        rejection = sagittal.on_wrench(index, frame_id, force, torque, now)
        if (self.lateral is not None and rejection is None
                and sagittal.counters.zmp_measurements != measured):
            self.lateral.on_zmp(LATERAL_ZMP_SIGN * sagittal.zmp_y, now)
        return rejection

    # -- the loop ----------------------------------------------------------------------------

    def stale(self, now: float) -> bool:
        return any(supervisor.stale(now) for supervisor in self.supervisors)

    def tick(self, now: float) -> tuple[float, ...] | None:
        """Every plane's command, [sagittal θ̈1, θ̈2, lateral θ̈1, θ̈2]; None while any plane
        still waits for its first inputs."""
        if self.lateral is None:
            return self.sagittal.tick(now)
        supervisors = self.supervisors
        for supervisor in supervisors:
            if supervisor.mode is Mode.WAITING and (supervisor.state_time == -math.inf
                                                    or supervisor.zmp_time == -math.inf):
                return None
        stale = any(supervisor.stale(now) for supervisor in supervisors)
        command: list[float] = []
        for supervisor in supervisors:
            out = supervisor.tick(now, stale)
            assert out is not None  # every plane has had its inputs
            command.extend(out)
        return tuple(command)
