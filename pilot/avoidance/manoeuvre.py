"""Manoeuvre geometry: the directives a decision of the expert system becomes."""

from __future__ import annotations

import math
from collections.abc import Sequence

from pilot.avoidance.params import AvoidanceParams
from pilot.avoidance.rules import Action, Decision
from pilot.commands import ArcTurn, ObstacleBackup, QueuedCommand
from pilot.forward import wrap_angle_rad


def turn_angle_rad(lateral_shift_m: float, turn_radius_m: float) -> float:
    """Heading change of each arc so that two opposite arcs shift ``|lateral_shift_m|``.

    Two arcs of radius r turning by a and back shift the rover by 2 r (1 − cos a)
    sideways, so a = acos(1 − |d| / (2 r)); capped at π/2 (the shift is then 2 r).
    """
    ratio = min(abs(lateral_shift_m) / (2.0 * turn_radius_m), 1.0)
    return math.acos(1.0 - ratio)


def manoeuvre(
    decision: Decision,
    *,
    heading_rad: float,
    cruise_speed_m_s: float,
    params: AvoidanceParams,
    track_xy: Sequence[tuple[float, float]] = (),
    pivot_x_m: float = 0.0,
) -> list[QueuedCommand]:
    """The directives of a decision, to insert in front of the current command.

    Rule 1: one ``ObstacleBackup`` of ``params.backup_m``, along ``track_xy`` when given (the
    reference point's driven path, nearest first: ``DrivenTrack.behind``), else straight.
    Rules 2 and 3: two ``ArcTurn``s of radius ``params.turn_radius_m`` — toward
    ``decision.side`` by ``turn_angle_rad``, then back to ``heading_rad`` (the heading at
    the decision, world frame) — which shift the rover ``decision.lateral_shift_m``
    sideways.
    """
    if decision.action is Action.BACKUP:
        return [
            ObstacleBackup(
                distance_m=params.backup_m,
                speed_fraction=params.speed_fraction,
                cruise_speed_m_s=cruise_speed_m_s,
                track_xy=track_xy,
                pivot_x_m=pivot_x_m,
            )
        ]
    angle = turn_angle_rad(decision.lateral_shift_m, params.turn_radius_m)
    curvature = decision.side / params.turn_radius_m
    return [
        ArcTurn(
            target_heading_rad=wrap_angle_rad(heading_rad + decision.side * angle),
            curvature_1_m=curvature,
            turn_rad=angle,
            speed_fraction=params.speed_fraction,
            cruise_speed_m_s=cruise_speed_m_s,
        ),
        ArcTurn(
            target_heading_rad=wrap_angle_rad(heading_rad),
            curvature_1_m=-curvature,
            turn_rad=angle,
            speed_fraction=params.speed_fraction,
            cruise_speed_m_s=cruise_speed_m_s,
            returning=True,
        ),
    ]
