"""A one-plane :class:`~zmp_balance.control.supervisor.Supervisor` with the calls of its plane.

The tests of the supervisor's rules (validation, watchdog, safe mode, resume) were written for
one plane, where a ZMP is x and a command is (θ̈1, θ̈2). :class:`OnePlane` drives the robot's
Supervisor exactly as the controller does with ``planes: [sagittal]`` (a ZMP point (x, y) with
y unused) and reads the plane's state back; attributes it does not define are the sagittal
PlaneSupervisor's, then the robot Supervisor's.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from zmp_balance.control.options import ControllerConfig
from zmp_balance.control.supervisor import Rejection, Supervisor


class OnePlane:
    def __init__(self, config: ControllerConfig, controller: Any) -> None:
        assert len(config.planes) == 1
        self.robot = Supervisor(config, [controller])
        self.plane = self.robot.sagittal

    def on_joint_state(self, names: Sequence[str], positions: Sequence[float],
                       velocities: Sequence[float], now: float) -> Rejection | None:
        rejected = self.robot.on_joint_state(names, positions, velocities, now)
        return None if rejected is None else rejected[1]

    def on_zmp(self, x: float, now: float) -> Rejection | None:
        rejected = self.robot.on_zmp(x, 0.0, now)
        return None if rejected is None else rejected[1]

    def on_reference(self, x: float) -> Rejection | None:
        rejected = self.robot.on_reference(x, 0.0)
        return None if rejected is None else rejected[1]

    def on_wrench(self, index: int, frame_id: str, force: Sequence[float],
                  torque: Sequence[float], now: float) -> Rejection | None:
        return self.robot.on_wrench(index, frame_id, force, torque, now)

    def tick(self, now: float) -> tuple[float, float] | None:
        command = self.robot.tick(now)
        return None if command is None else (command[0], command[1])

    def configure(self, config: ControllerConfig) -> None:
        self.robot.configure(config)

    @property
    def zmp_y(self) -> float:
        return self.robot.zmp_xy[1]

    def __getattr__(self, name: str) -> Any:
        plane = self.__dict__["plane"]
        if hasattr(plane, name):
            return getattr(plane, name)
        return getattr(self.__dict__["robot"], name)

    def __setattr__(self, name: str, value: Any) -> None:
        if name in ("robot", "plane"):
            object.__setattr__(self, name, value)
        else:
            setattr(self.plane, name, value)
