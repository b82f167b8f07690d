"""The pilot's live tunables, as one flat list for the operator edge (MAVLink PARAM).

``pilot_tunables(pilot)`` lists every value an operator may change while the rover runs:
each ``PilotTunable`` has a MAVLink-ready ``name`` (1–16 characters of ``A-Z 0-9 _``), a
``default`` (the pilot's value when the list is made: call it once, when the service is
built, so the defaults are the configuration), the closed range ``[min_value,
max_value]``, the ``unit`` (SI: m, m/s, rad, 1/m, degC), a ``description``, and ``get`` /
``set`` bound to that pilot. ``set`` validates — a value that is not finite, outside the
range or inconsistent with another tunable (TILT_CLEAR above TILT_MAX, TEMP_RESUME at or
above TEMP_HOT) raises ``ValueError`` naming the tunable, and nothing changes — and takes
effect from the next ``PilotingLayer.step``. The setters go through the pilot's own inputs
(``set_speed``, ``retune``, ``reconfigure``) and, for the two map thresholds, through the
elevation mapper's parameters; ``docs/piloting.md`` §7 has the table.

The forward controllers' ranges, units and meanings come from their parameter
dataclasses (``pilot.forward.describe``), so the list cannot drift from them.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pilot.forward import describe
from pilot.layer import PilotingLayer
from pilot.outputs import Reply

MAX_NAME_CHARS = 16
_NAME_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_")


@dataclass(frozen=True, slots=True, kw_only=True)
class PilotTunable:
    """One live tunable of a pilot: its operator-facing description and its accessors.

    ``get()`` reads the value in use; ``set(value)`` changes it from the next cycle or
    raises ``ValueError`` (the message names the tunable), changing nothing.
    """

    name: str
    default: float
    min_value: float
    max_value: float
    unit: str
    description: str
    get: Callable[[], float]
    set: Callable[[float], None]

    def __post_init__(self) -> None:
        if not 1 <= len(self.name) <= MAX_NAME_CHARS or not set(self.name) <= _NAME_CHARS:
            raise ValueError(
                f"tunable name {self.name!r}: 1 to {MAX_NAME_CHARS} characters of A-Z 0-9 _"
            )
        if not self.min_value <= self.default <= self.max_value:
            raise ValueError(
                f"{self.name}: default {self.default} outside [{self.min_value}, {self.max_value}]"
            )


def pilot_tunables(pilot: PilotingLayer) -> list[PilotTunable]:
    """Every live tunable of ``pilot``, in a fixed order (the map thresholds only when
    the pilot has an elevation mapper)."""
    tunables = [_cruise_speed(pilot)]
    tunables += _forward_tunables(pilot)
    tunables += _monitor_tunables(pilot)
    tunables += _avoidance_tunables(pilot)
    tunables += _map_tunables(pilot)
    return tunables


# --- building blocks -----------------------------------------------------------------------


def _tunable(
    name: str,
    *,
    lo: float,
    hi: float,
    unit: str,
    description: str,
    get: Callable[[], float],
    apply: Callable[[float], None],
) -> PilotTunable:
    """A tunable whose setter checks finiteness and range, then ``apply``s the value."""

    def set_value(value: float) -> None:
        if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"{name} = {value!r} outside [{lo:g}, {hi:g}] {unit}".rstrip())
        try:
            apply(float(value))
        except ValueError as exc:
            raise ValueError(f"{name} = {value:g}: {exc}") from exc

    return PilotTunable(
        name=name,
        default=get(),
        min_value=lo,
        max_value=hi,
        unit=unit,
        description=description,
        get=get,
        set=set_value,
    )


def _accept(reply: Reply) -> None:
    if not reply.accepted:
        raise ValueError(reply.reason)


def _cruise_speed(pilot: PilotingLayer) -> PilotTunable:
    return _tunable(
        "CRUISE_SPEED",
        lo=0.01,
        hi=pilot.params.max_speed_m_s,
        unit="m/s",
        description="driving speed of every planner command (the paper drove at 0.1 m/s)",
        get=lambda: pilot.cruise_speed_m_s,
        apply=lambda v: _accept(pilot.set_speed(v)),
    )


# --- forward control: ForwardTuning, through PilotingLayer.retune ---------------------------

_CONTROLLERS = {
    "waypoint": "go to a waypoint (MOVE_TO)",
    "vector": "go to a vector (REACH)",
    "tracking": "follow a line (FOLLOW, CLIMB)",
    "border": "border a rock (BORDER)",
}

_FORWARD = (
    ("WP_BAND", "waypoint", "band_rad"),
    ("WP_CURV_MAX", "waypoint", "max_curvature_1_m"),
    ("VEC_BAND", "vector", "band_rad"),
    ("VEC_CURV_MAX", "vector", "max_curvature_1_m"),
    ("VEC_AIM_FRAC", "vector", "aim_fraction"),
    ("LINE_APPROACH", "tracking", "approach_angle_rad"),
    ("LINE_OFS_BAND", "tracking", "offset_band_m"),
    ("LINE_CURV_MAX", "tracking", "max_curvature_1_m"),
    ("BDR_APPROACH", "border", "approach_angle_rad"),
    ("BDR_OFS_BAND", "border", "offset_band_m"),
    ("BDR_CURV_MAX", "border", "max_curvature_1_m"),
)
"""(name, ForwardTuning field, parameter): the controllers' own speeds are not listed
(the cruise speed replaces them), nor BORDER's clearance (each BORDER item has its own;
BDR_CLEAR_MIN is the floor)."""


def _forward_tunables(pilot: PilotingLayer) -> list[PilotTunable]:
    tunables = [_forward(pilot, name, group, param) for name, group, param in _FORWARD]
    clearance = {i.name: i for i in describe(type(pilot.tuning.border))}["clearance_m"]

    def set_floor(value: float) -> None:
        tuning = dataclasses.replace(pilot.tuning, min_border_clearance_m=value)
        _accept(pilot.retune(tuning))

    tunables.append(
        _tunable(
            "BDR_CLEAR_MIN",
            lo=clearance.lo,
            hi=clearance.hi,
            unit="m",
            description=(
                "border a rock (BORDER): least clearance from the reference point to the "
                "rock's edge; a BORDER asking for less is driven at this"
            ),
            get=lambda: pilot.tuning.min_border_clearance_m,
            apply=set_floor,
        )
    )
    return tunables


def _forward(pilot: PilotingLayer, name: str, group: str, param: str) -> PilotTunable:
    info = {i.name: i for i in describe(type(getattr(pilot.tuning, group)))}[param]

    def get() -> float:
        return float(getattr(getattr(pilot.tuning, group), param))

    def apply(value: float) -> None:
        params = dataclasses.replace(getattr(pilot.tuning, group), **{param: value})
        _accept(pilot.retune(dataclasses.replace(pilot.tuning, **{group: params})))

    return _tunable(
        name,
        lo=info.lo,
        hi=info.hi,
        unit=info.unit,
        description=f"{_CONTROLLERS[group]}: {info.doc}",
        get=get,
        apply=apply,
    )


# --- monitors and avoidance: PilotParams, through PilotingLayer.reconfigure -----------------


def _param(
    pilot: PilotingLayer,
    name: str,
    field: str,
    *,
    lo: float,
    hi: float,
    unit: str,
    description: str,
) -> PilotTunable:
    def get() -> float:
        return float(getattr(pilot.params, field))

    def apply(value: float) -> None:
        change: dict[str, Any] = {field: value}
        _accept(pilot.reconfigure(dataclasses.replace(pilot.params, **change)))

    return _tunable(name, lo=lo, hi=hi, unit=unit, description=description, get=get, apply=apply)


def _monitor_tunables(pilot: PilotingLayer) -> list[PilotTunable]:
    return [
        _param(
            pilot,
            "TILT_MAX",
            "tilt_limit_rad",
            lo=0.05,
            hi=0.8,
            unit="rad",
            description="roll or pitch over which the rover stops and backs down",
        ),
        _param(
            pilot,
            "TILT_CLEAR",
            "tilt_clear_rad",
            lo=0.02,
            hi=0.8,
            unit="rad",
            description="roll and pitch under which a large tilt is over (<= TILT_MAX)",
        ),
        _param(
            pilot,
            "TEMP_HOT",
            "hot_c",
            lo=30.0,
            hi=150.0,
            unit="degC",
            description="motor winding temperature over which the rover pauses to cool",
        ),
        _param(
            pilot,
            "TEMP_RESUME",
            "resume_c",
            lo=20.0,
            hi=140.0,
            unit="degC",
            description="winding temperature at or under which driving resumes (< TEMP_HOT)",
        ),
        _param(
            pilot,
            "GOAL_PASSED_R",
            "passed_goal_radius_m",
            lo=0.05,
            hi=5.0,
            unit="m",
            description="a goal passed abeam or behind within this distance is done",
        ),
    ]


def _avoidance_tunables(pilot: PilotingLayer) -> list[PilotTunable]:
    def avoidance(name: str, field: str, **spec: Any) -> PilotTunable:
        def get() -> float:
            return float(getattr(pilot.params.avoidance, field))

        def apply(value: float) -> None:
            params = pilot.params
            changed = dataclasses.replace(params.avoidance, **{field: value})
            _accept(pilot.reconfigure(dataclasses.replace(params, avoidance=changed)))

        return _tunable(name, get=get, apply=apply, **spec)

    grid_width_m = pilot.params.avoidance.grid_width_m
    return [
        avoidance(
            "AVOID_CLOSE",
            "very_close_m",
            lo=0.0,
            hi=1.5,
            unit="m",
            description="obstacle this close to the front edge: back up first (rule 1)",
        ),
        avoidance(
            "AVOID_BACKUP",
            "backup_m",
            lo=0.05,
            hi=1.5,
            unit="m",
            description="how far rule 1 backs up",
        ),
        avoidance(
            "AVOID_TURN_R",
            "turn_radius_m",
            lo=grid_width_m / 3.0,
            hi=5.0,
            unit="m",
            description="radius of both arcs of the two-turn avoidance manoeuvre",
        ),
        avoidance(
            "AVOID_SPD_FRAC",
            "speed_fraction",
            lo=0.1,
            hi=1.0,
            unit="",
            description="avoidance manoeuvre speed, as a fraction of the cruise speed",
        ),
    ]


# --- the elevation map's thresholds: the mapper's ElevationParams ---------------------------


def _map_tunables(pilot: PilotingLayer) -> list[PilotTunable]:
    mapper = pilot.mapper
    if mapper is None:
        return []
    fine_per_cell = mapper.params.fine_cells_per_coarse_x * mapper.params.fine_cells_per_coarse_y

    def set_count(value: float) -> None:
        if value != round(value):
            raise ValueError("a count of fine cells must be a whole number")
        mapper.params = dataclasses.replace(mapper.params, occupied_count_threshold=round(value))

    def set_height(value: float) -> None:
        mapper.params = dataclasses.replace(mapper.params, elevation_threshold_m=value)

    return [
        _tunable(
            "OBST_COUNT",
            lo=0.0,
            hi=float(fine_per_cell - 1),
            unit="",
            description="a 3x3 cell is occupied when more of its fine cells than this are high",
            get=lambda: float(mapper.params.occupied_count_threshold),
            apply=set_count,
        ),
        _tunable(
            "OBST_HEIGHT",
            lo=round(mapper.params.detection_margin_m + 0.01, 3),
            hi=0.5,
            unit="m",
            description="obstacle height above the local ground plane (points from the "
            "detection margin under it count as high); at least the margin + 1 cm",
            get=lambda: mapper.params.elevation_threshold_m,
            apply=set_height,
        ),
    ]


__all__ = ["MAX_NAME_CHARS", "PilotTunable", "pilot_tunables"]
