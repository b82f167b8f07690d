"""``PilotParams``: the tunables of the reasoning half of the pilot."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

from pilot.avoidance.params import AvoidanceParams, TrapParams


@dataclass(frozen=True, slots=True, kw_only=True)
class PilotParams:
    """Tunables of the reasoning half of the pilot (SI units; defaults are the design).

    Speeds: ``cruise_speed_m_s`` (the paper's 0.1 m/s) up to ``max_speed_m_s``.
    Queues: ``mission_capacity`` planner commands, plus ``recovery_reserve`` slots kept
    free for recovery directives; ``event_capacity`` for the event LIFO;
    ``nominal_capacity`` for the nominal-feedback FIFO.
    Tilt: ``tilt_limit_rad`` / ``tilt_clear_rad`` (hysteresis); recovery backs down
    ``back_down_m`` at ``back_down_speed_fraction`` of cruise, at most
    ``tilt_recoveries`` times per planner command before the mission is held.
    Temperature: pause over ``hot_c``, resume at or under ``resume_c`` (°C), hold the
    mission if cooling takes longer than ``cool_timeout_s``.
    Final condition: ``passed_goal_radius_m`` for the passed-goal monitor;
    ``final_condition_enabled`` False deactivates the whole detector — arrival within a
    goal's tolerance and passing it — as in the paper's Fig. 11 experiment.
    Steering jam: ``steer_jam_tolerance_rad`` for longer than ``steer_jam_timeout_s``.
    Obedience: a wheel outside its drive model's band (ramp ``obey_accel_rad_s2``, margin
    ``obey_tolerance_rad_s``) for ``obey_timeout_s``, or a steering drive moving more than
    ``steer_jam_tolerance_rad`` away from its command
    (``pilot.monitors.obedience.ObedienceMonitor``).
    Silent nodes: a safe stop caused only by silent nodes ends by itself when every node
    answers again within ``silent_resume_s`` of the stop (0: never; ``docs/faults.md``
    says why 0.1 s is safe).
    Perception: driving with no new elevation map for longer than ``max_map_age_s``
    holds the mission (0: not checked).
    Traps: ``trap`` (``pilot.avoidance.params.TrapParams``), detection and escape.
    ``max_dispatch_per_cycle``: commands completed and dispatched within one cycle.

    ``PilotingLayer.reconfigure`` replaces them while the pilot runs, except the queue
    sizes (``FIXED_WHILE_RUNNING``); ``pilot.tunables`` lists those an operator may change.
    """

    FIXED_WHILE_RUNNING: ClassVar[tuple[str, ...]] = (
        "mission_capacity",
        "recovery_reserve",
        "event_capacity",
        "nominal_capacity",
    )

    cruise_speed_m_s: float = 0.10
    max_speed_m_s: float = 0.50
    mission_capacity: int = 256
    recovery_reserve: int = 8
    event_capacity: int = 64
    nominal_capacity: int = 16
    avoidance: AvoidanceParams = field(default_factory=AvoidanceParams)
    tilt_limit_rad: float = math.radians(25.0)
    tilt_clear_rad: float = math.radians(20.0)
    back_down_m: float = 0.50
    back_down_speed_fraction: float = 0.5
    tilt_recoveries: int = 1
    hot_c: float = 70.0
    resume_c: float = 55.0
    cool_timeout_s: float = 900.0
    passed_goal_radius_m: float = 0.30
    final_condition_enabled: bool = True
    steer_jam_tolerance_rad: float = math.radians(10.0)
    steer_jam_timeout_s: float = 1.0
    obey_accel_rad_s2: float = 15.0
    obey_tolerance_rad_s: float = 0.5
    obey_timeout_s: float = 0.06
    silent_resume_s: float = 0.1
    max_map_age_s: float = 0.0
    trap: TrapParams = field(default_factory=TrapParams)
    max_dispatch_per_cycle: int = 4

    def __post_init__(self) -> None:
        if not 0 < self.cruise_speed_m_s <= self.max_speed_m_s:
            raise ValueError(
                f"need 0 < cruise_speed_m_s <= max_speed_m_s, got {self.cruise_speed_m_s}, "
                f"{self.max_speed_m_s}"
            )
        for name in (
            "mission_capacity",
            "recovery_reserve",
            "event_capacity",
            "nominal_capacity",
            "max_dispatch_per_cycle",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        if self.tilt_recoveries < 0:
            raise ValueError("tilt_recoveries must be >= 0")
        floats = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        bad = [n for n, v in floats.items() if isinstance(v, float) and not math.isfinite(v)]
        if bad:
            raise ValueError(f"must be finite: {', '.join(bad)}")
        if self.back_down_m <= 0 or not 0 < self.back_down_speed_fraction <= 1:
            raise ValueError("need back_down_m > 0 and 0 < back_down_speed_fraction <= 1")
        if not 0 < self.tilt_clear_rad <= self.tilt_limit_rad < math.pi / 2:
            raise ValueError(
                "need 0 < tilt_clear_rad <= tilt_limit_rad < pi/2, got "
                f"{self.tilt_clear_rad:.4f}, {self.tilt_limit_rad:.4f} rad"
            )
        for name in ("silent_resume_s", "max_map_age_s", "obey_timeout_s"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.resume_c < self.hot_c:
            raise ValueError(f"need resume_c < hot_c, got {self.resume_c}, {self.hot_c} degC")
        for name in (
            "cool_timeout_s",
            "passed_goal_radius_m",
            "steer_jam_tolerance_rad",
            "steer_jam_timeout_s",
            "obey_accel_rad_s2",
            "obey_tolerance_rad_s",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
