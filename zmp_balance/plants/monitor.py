"""What the plant simulator says about the robot (ROS-free): edges, contact, commands, falls.

:class:`PlantMonitor` watches each published sample of a :class:`~zmp_balance.plants.plant.Plant`
and returns what changed as log lines (the ZMP reached an edge of the support and came back,
the foot lost and regained contact, the commands stopped and came back, the robot fell), keeps
the worst tilt and slip since the start, and assembles the node's foot diagnostics. The node
logs the lines and publishes the flags; nothing here knows ROS.
"""

from __future__ import annotations

import math
from typing import Any

from zmp_balance.plants.base import FootState, PlantSample
from zmp_balance.plants.plant import Plant

__all__ = ["ERROR", "INFO", "OK", "WARN", "PlantMonitor", "SLIP_WARN", "TILT_WARN"]

OK, WARN, ERROR = 0, 1, 2
"""Diagnostic levels (diagnostic_msgs/DiagnosticStatus's)."""
INFO = 0
"""Level of a log line that is no warning."""

TILT_WARN = math.radians(1.0)
SLIP_WARN = 0.005
"""Foot diagnostics turn WARN above this tilt [rad] or slip [m], or out of contact; ERROR once
fallen."""

TIMEOUT_ACTION = {"acceleration": "bringing the joints to rest",
                  "velocity": "the drives bring their velocity setpoints to 0",
                  "position": "the drives hold their last position setpoints"}
"""What the simulated drives do when their commands stop (plants/drives.py)."""


class PlantMonitor:
    """The plant's edge, contact, command and fall states (module docstring); ``topic``:
    the command topic, named in the log lines."""

    def __init__(self, plant: Plant, topic: str) -> None:
        self.plant = plant
        self.config = plant.config
        self.topic = topic
        self.edge: bool | None = None
        self.commanded: bool | None = None
        self.in_contact: bool | None = None
        self.foot: FootState | None = None
        self.max_tilt = self.max_slip = 0.0
        self.contact_losses = 0
        self.fell_at: float | None = None

    @property
    def fallen(self) -> bool:
        return self.fell_at is not None

    def update(self, sample: PlantSample) -> list[tuple[int, str]]:
        """The lines to log for ``sample`` (level, text), in the order things happened."""
        lines: list[tuple[int, str]] = []
        foot = sample.foot
        self.foot = foot
        self.max_tilt = max(self.max_tilt, abs(foot.tilt))  # signed on the tipping engine
        self.max_slip = max(self.max_slip, foot.slip)
        if foot.fallen:
            self.fell_at = self.plant.time
            reason = self.plant.fall_reason or "the foot state says fallen"
            lines.append((WARN, f"the robot has fallen ({reason}; tilt "
                                f"{math.degrees(foot.tilt):.1f} deg, slip "
                                f"{1000 * foot.slip:.1f} mm): no longer simulated, "
                                f"joint_states, zmp/measured and foot/wrench stopped; restart "
                                f"plant_simulator to stand it up"))
            return lines
        if foot.in_contact != self.in_contact:
            previous, self.in_contact = self.in_contact, foot.in_contact
            if not foot.in_contact:
                self.contact_losses += 1
                lines.append((WARN, "the foot lost contact with the floor"))
            elif previous is not None:
                lines.append((INFO, "the foot is back on the floor"))
        if sample.at_support_edge != self.edge:
            previous, self.edge = self.edge, sample.at_support_edge
            if sample.at_support_edge:
                lines.append((WARN, self._edge_text(sample)))
            elif previous is not None:
                lines.append((INFO, "ZMP back inside the support interval"))
        if sample.commanded != self.commanded:
            previous, self.commanded = self.commanded, sample.commanded
            if sample.commanded:
                lines.append((INFO, f"{self.topic} arriving: following it"))
            elif previous is not None:
                lines.append((WARN, f"no {self.topic} for {self.config.command_timeout:g} s: "
                                    f"{TIMEOUT_ACTION[self.config.drive.interface]}"))
        return lines

    def _edge_text(self, sample: PlantSample) -> str:
        tips = ("the foot may tip" if self.config.engine == "mujoco" or self.config.tipping
                else "a real foot would tip")
        for plane in self.config.planes:
            coordinate = sample.zmp_true[plane.axis]
            low, high = plane.support_interval
            p = plane.sign * coordinate
            if low < p < high:
                continue
            bounds = sorted((plane.sign * low, plane.sign * high))
            if plane.axis == 0:
                side = "toe" if p >= high else "heel"
                return (f"ZMP at the {side} edge of the support interval [{bounds[0]:g}, "
                        f"{bounds[1]:g}] m: x = {coordinate:.4f} m ({tips})")
            return (f"ZMP at an edge of the lateral support interval [{bounds[0]:g}, "
                    f"{bounds[1]:g}] m: y = {coordinate:.4f} m ({tips})")
        return f"ZMP at an edge of the support: the foot is off the floor ({tips})"

    def diagnostics(self) -> tuple[int, str, dict[str, Any]]:
        """(level, message, values) of the foot diagnostics."""
        foot = self.foot
        plant = self.plant
        drive = plant.drive
        if self.fallen:
            level, message = ERROR, "fallen: no longer simulated"
        elif foot is None:
            level, message = OK, "starting"
        elif not foot.in_contact:
            level, message = WARN, "foot off the floor"
        elif foot.tilt > TILT_WARN or foot.slip > SLIP_WARN:
            level, message = WARN, "foot tilting or slipping"
        else:
            level, message = OK, "foot flat on the floor"
        values = {
            "engine": self.config.engine,
            "tipping": self.config.tipping,
            "planes": ",".join(self.config.plane_names),
            "command_interface": drive.interface,
            "tilt_deg": math.degrees(foot.tilt) if foot else 0.0,
            "slip_m": foot.slip if foot else 0.0,
            "in_contact": bool(foot.in_contact) if foot else True,
            "fallen": self.fallen,
            "max_tilt_deg": math.degrees(self.max_tilt),
            "max_slip_m": self.max_slip,
            "contact_losses": self.contact_losses,
            "fell_at_s": "" if self.fell_at is None else f"{self.fell_at:.3f}",
            "physics_steps": plant.steps,
            "dropped_steps": plant.dropped_steps,
            "commands": drive.commands,
            "commands_clipped": drive.commands_clipped,
            "commands_rejected": drive.commands_rejected,
            "pushes": plant.pushes,
        }
        return level, message, values
