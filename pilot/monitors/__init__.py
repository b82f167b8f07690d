"""Non-nominal monitors: discrepancies between actual and allowable states (paper §2, §5).

Each monitor is a small object updated once per cycle with that cycle's data; it returns
the events it raises *on a change of condition* (edge-triggered, with hysteresis where a
value is noisy), declares them in ``EMITS``, and reports its state in ``telemetry()``.
The recovery each event leads to is applied by the reaction FSM (``pilot.reactions``)
and is listed with each monitor in its module and in ``docs/piloting.md``.

One monitor family a module; ``Monitors`` below is where each is registered (its
``EMITS``, its construction, ``configure`` and ``telemetry``).
"""

from __future__ import annotations

from typing import ClassVar

from pilot.monitors.nodes import NodeMonitor
from pilot.monitors.obedience import ObedienceMonitor
from pilot.monitors.passed_goal import PassedGoalMonitor
from pilot.monitors.perception import PerceptionMonitor
from pilot.monitors.steering import SteeringJamMonitor
from pilot.monitors.temperature import OverTemperatureMonitor
from pilot.monitors.tilt import TiltMonitor
from pilot.monitors.trap import TrapMonitor
from pilot.params import PilotParams
from pilot.types import EventSpec, EventValue


class Monitors:
    """The monitors of one pilot, with their thresholds from ``PilotParams``."""

    EMITS: ClassVar[tuple[EventSpec, ...]] = (
        *TiltMonitor.EMITS,
        *OverTemperatureMonitor.EMITS,
        *PassedGoalMonitor.EMITS,
        *NodeMonitor.EMITS,
        *SteeringJamMonitor.EMITS,
        *ObedienceMonitor.EMITS,
        *PerceptionMonitor.EMITS,
        *TrapMonitor.EMITS,
    )

    def __init__(self, p: PilotParams) -> None:
        self.tilt = TiltMonitor(limit_rad=p.tilt_limit_rad, clear_rad=p.tilt_clear_rad)
        self.temperature = OverTemperatureMonitor(hot_c=p.hot_c, resume_c=p.resume_c)
        self.passed_goal = PassedGoalMonitor(
            radius_m=p.passed_goal_radius_m, enabled=p.final_condition_enabled
        )
        self.nodes = NodeMonitor()
        self.steering = SteeringJamMonitor(
            tolerance_rad=p.steer_jam_tolerance_rad, timeout_s=p.steer_jam_timeout_s
        )
        self.obedience = ObedienceMonitor(
            accel_rad_s2=p.obey_accel_rad_s2,
            tolerance_rad_s=p.obey_tolerance_rad_s,
            tolerance_rad=p.steer_jam_tolerance_rad,
            timeout_s=p.obey_timeout_s,
        )
        self.perception = PerceptionMonitor(max_map_age_s=p.max_map_age_s)
        self.trap = TrapMonitor(p.trap)

    def configure(self, p: PilotParams) -> None:
        """New thresholds from ``p`` (validated by ``PilotParams``); states are kept."""
        self.tilt.limit_rad, self.tilt.clear_rad = p.tilt_limit_rad, p.tilt_clear_rad
        self.temperature.hot_c, self.temperature.resume_c = p.hot_c, p.resume_c
        self.passed_goal.radius_m = p.passed_goal_radius_m
        self.passed_goal.enabled = p.final_condition_enabled
        self.steering.tolerance_rad = p.steer_jam_tolerance_rad
        self.steering.timeout_s = p.steer_jam_timeout_s
        self.obedience.accel_rad_s2 = p.obey_accel_rad_s2
        self.obedience.tolerance_rad_s = p.obey_tolerance_rad_s
        self.obedience.tolerance_rad = p.steer_jam_tolerance_rad
        self.obedience.timeout_s = p.obey_timeout_s
        self.perception.max_map_age_s = p.max_map_age_s
        self.trap.params = p.trap

    def telemetry(self) -> dict[str, dict[str, EventValue]]:
        return {
            "tilt": self.tilt.telemetry(),
            "temperature": self.temperature.telemetry(),
            "passed_goal": self.passed_goal.telemetry(),
            "nodes": self.nodes.telemetry(),
            "steering": self.steering.telemetry(),
            "obedience": self.obedience.telemetry(),
            "perception": self.perception.telemetry(),
            "trap": self.trap.telemetry(),
        }
