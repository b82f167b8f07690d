"""``ObstacleAvoidance``: the pilot's avoidance reasoning between maps and manoeuvres.

Each new elevation map is remembered (``memory``) and goes through obstacle detection,
which raises ``obstacle.detected`` with an ``ObstacleSighting`` payload when the map
calls for a new decision. The reaction to it (``plan``) runs the expert system
(``rules``) with the sweep check as its reachability test and turns the decision into
directives (``manoeuvre``). Every cycle the driven track follows the rover, and the turn
of a command that asks for it is gated by the remembered obstacles (``gate``).
``docs/piloting.md`` §4 explains the choices.
"""

from __future__ import annotations

import dataclasses

from pilot import events
from pilot.avoidance.clearance import clear_backup_m, gated_curvature_1_m, sweep_is_clear
from pilot.avoidance.grid import CELLS, obstacle_detected, occupancy_bits
from pilot.avoidance.manoeuvre import manoeuvre
from pilot.avoidance.memory import ObstacleMemory
from pilot.avoidance.params import AvoidanceParams
from pilot.avoidance.rules import Action, Decision, decide
from pilot.avoidance.track import DrivenTrack
from pilot.commands import ObstacleGate, QueuedCommand
from pilot.elevation import ElevationMap, ElevationParams
from pilot.events import ObstacleSighting
from pilot.motion import BodyMotion
from pilot.types import Event, EventValue, Pose2D

MIN_BACKUP_M = 0.02
"""A backup blocked behind still moves this far: it ends, and the next map decides."""


class ObstacleAvoidance:
    """Obstacle memory, driven track and the state of the last decision.

    ``pivot_x_m`` is the body x of the point the commands steer (the wheel geometry's);
    ``map_params`` the elevation grid the memory starts with.
    """

    EMITS = (events.OBSTACLE_DETECTED, events.AVOIDANCE_PLANNED)

    def __init__(self, *, pivot_x_m: float, map_params: ElevationParams | None = None) -> None:
        self.pivot_x_m = pivot_x_m
        self.memory = ObstacleMemory(map_params)
        self.track = DrivenTrack()
        self.last_map: ElevationMap | None = None
        """The last map detection looked at (None before the first)."""
        self._last_decision_cycle = -1
        self._manoeuvre_end_cycle = -1

    def reset(self) -> None:
        """Forget the obstacles and the track (the rover may have been moved)."""
        self.memory.clear()
        self.track.clear()

    def follow(
        self, reference_xy: tuple[float, float], heading_rad: float, speed_m_s: float
    ) -> None:
        """One cycle of the driven track: the reference point (world, m), heading, speed."""
        self.track.update(reference_xy, heading_rad, speed_m_s)

    def manoeuvre_ended(self, cycle: int) -> None:
        """The last directive of a manoeuvre completed at ``cycle``: maps taken until then
        saw the rover on its way through it."""
        self._manoeuvre_end_cycle = cycle

    def observe(
        self,
        elevation_map: ElevationMap,
        pose: Pose2D,
        *,
        odometer_m: float,
        map_params: ElevationParams | None,
    ) -> None:
        """Remember ``elevation_map``'s obstacles, seen from ``pose``, the estimated pose
        where its pair was taken; ``map_params`` the mapper's grid now (None: the
        memory's)."""
        self.last_map = elevation_map
        if map_params is not None:
            self.memory.params = map_params
        try:
            self.memory.add(elevation_map, pose, odometer_m=odometer_m)
        except ValueError:
            self.memory.clear()  # a map of another grid: what was kept no longer fits

    def detect(
        self,
        now_s: float,
        elevation_map: ElevationMap,
        *,
        params: AvoidanceParams,
        may_avoid: bool,
        running: QueuedCommand | None,
    ) -> Event | None:
        """``obstacle.detected`` when the map calls for a new decision, else None.

        ``may_avoid``: the rover drives a command that avoidance may interrupt now;
        ``running``: the manoeuvre directive at the front of the queue, if one runs.
        """
        cells = elevation_map.cells
        if not obstacle_detected(cells):
            return None
        if elevation_map.cycle <= max(self._last_decision_cycle, self._manoeuvre_end_cycle):
            # Taken before the last decision, or while the last manoeuvre ran (from
            # another heading): that view has been acted on.
            return None
        if not may_avoid:
            return None
        very_close_m = params.very_close_m
        if running is not None:
            # A started manoeuvre is completed (paper §5: the same procedure is repeated
            # when an obstacle is detected *again*, after it) unless a new danger appears:
            # an obstacle very close in the cells the arc now sweeps the front across (a
            # backup, away from what the cameras see, has none).
            danger = running.danger_cells()
            near = elevation_map.nearest_in_m(danger) if danger else None
            if near is None or near > very_close_m:
                return None
            nearest: float | None = near
        else:
            nearest = elevation_map.nearest_obstacle_m
        very_close = nearest is not None and nearest <= very_close_m
        sighting = ObstacleSighting(
            occupancy=dict(cells),
            very_close=very_close,
            nearest_m=nearest,
            map_cycle=elevation_map.cycle,
        )
        occupied = ",".join(c for c in CELLS if cells[c])
        data: dict[str, EventValue] = {
            "pattern": occupancy_bits(cells),
            "cells": occupied,
            "very_close": very_close,
        }
        if nearest is not None:
            data["nearest_m"] = nearest
        data["map_cycle"] = elevation_map.cycle
        return events.OBSTACLE_DETECTED.make_with(
            now_s, f"obstacle in {occupied}", sighting, **data
        )

    def plan(
        self,
        now_s: float,
        sighting: ObstacleSighting,
        *,
        pose: Pose2D,
        reference_xy: tuple[float, float],
        cycle: int,
        cruise_speed_m_s: float,
        params: AvoidanceParams,
    ) -> tuple[list[QueuedCommand], Event] | None:
        """The directives the expert system decides on for ``sighting``, seen from
        ``pose``, and the ``avoidance.planned`` event that says so; None when no cell is
        occupied (the event is only raised with one)."""
        decision = decide(
            sighting.occupancy,
            very_close=sighting.very_close,
            grid_width_m=params.grid_width_m,
            reachable=lambda d: self._reachable(d, pose, params),
        )
        if decision is None:
            return None
        self._last_decision_cycle = cycle
        track: tuple[tuple[float, float], ...] = ()
        if decision.action is Action.BACKUP:
            if self.track.length_m(reference_xy) >= params.backup_m:
                # Back along the path just driven: ground the body has covered.
                track = self.track.behind(reference_xy)
            else:
                # Straight back only as far as the remembered obstacles allow (a rock
                # passed in a turn can be behind); at least one step, so that the next
                # map decides again.
                clear_m = clear_backup_m(
                    pose_xyh=(pose.x_m, pose.y_m, pose.heading_rad),
                    obstacles_xy=self.memory.points(),
                    params=params,
                )
                params = dataclasses.replace(params, backup_m=max(clear_m, MIN_BACKUP_M))
        items = manoeuvre(
            decision,
            heading_rad=pose.heading_rad,
            cruise_speed_m_s=cruise_speed_m_s,
            params=params,
            track_xy=track,
            pivot_x_m=self.pivot_x_m,
        )
        planned = events.AVOIDANCE_PLANNED.make(
            now_s,
            f"rule {decision.rule}: {decision.action.value}"
            + (f" via {decision.cell}" if decision.cell else ""),
            rule=decision.rule,
            action=decision.action.value,
            cell=decision.cell or "",
            lateral_shift_m=decision.lateral_shift_m,
        )
        return items, planned

    def gate(
        self, motion: BodyMotion, gate: ObstacleGate, *, pose: Pose2D, params: AvoidanceParams
    ) -> BodyMotion | None:
        """``motion`` with its turn gated as ``gate`` says (``gated_curvature_1_m``); None
        when no candidate is clear."""
        curvature = gated_curvature_1_m(
            motion.curvature_1_m,
            pose_xyh=(pose.x_m, pose.y_m, pose.heading_rad),
            obstacles_xy=self.memory.points(),
            params=params,
            pivot_x_m=self.pivot_x_m,
            min_fraction=gate.min_fraction,
            turn_away=gate.turn_away,
        )
        if curvature is None:
            return None
        if curvature == motion.curvature_1_m:
            return motion
        return BodyMotion(motion.speed_m_s, curvature)

    def _reachable(self, decision: Decision, pose: Pose2D, params: AvoidanceParams) -> bool:
        """Rule 2's test of a cell: its manoeuvre sweeps no remembered obstacle."""
        return sweep_is_clear(
            decision,
            pose_xyh=(pose.x_m, pose.y_m, pose.heading_rad),
            obstacles_xy=self.memory.points(),
            params=params,
            pivot_x_m=self.pivot_x_m,
        )
