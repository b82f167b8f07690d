"""Obstacle avoidance (paper §5): detection, the expert system and its manoeuvres.

- ``grid``: the 3×3 cells in front of the rover, obstacle detection on them.
- ``rules``: the expert system's three ordered rules (``decide``).
- ``manoeuvre``: the directives a decision becomes (a backup, or two arcs).
- ``clearance``: the rover's footprint swept against the remembered obstacles.
- ``memory``: where the last maps saw obstacles, in the world frame.
- ``track``: the path just driven, for a backup to retrace.
- ``avoider``: ``ObstacleAvoidance``, the pilot's reasoning over all of them.
- ``params``: ``AvoidanceParams``.
"""

from pilot.avoidance.avoider import ObstacleAvoidance
from pilot.avoidance.clearance import (
    arc_clearance_m,
    arcs_are_clear,
    clear_backup_m,
    gated_curvature_1_m,
    sweep_is_clear,
)
from pilot.avoidance.grid import (
    CELLS,
    COLUMNS,
    DEFAULT_CELL,
    ROWS,
    SCAN_ORDER,
    check_occupancy,
    obstacle_detected,
    occupancy_bits,
    occupancy_from_bits,
)
from pilot.avoidance.manoeuvre import manoeuvre, turn_angle_rad
from pilot.avoidance.memory import ObstacleMemory
from pilot.avoidance.params import AvoidanceParams, TrapParams
from pilot.avoidance.rules import BACKUP, Action, Decision, decide
from pilot.avoidance.track import DrivenTrack

__all__ = [
    "BACKUP",
    "CELLS",
    "COLUMNS",
    "DEFAULT_CELL",
    "ROWS",
    "SCAN_ORDER",
    "Action",
    "AvoidanceParams",
    "Decision",
    "DrivenTrack",
    "ObstacleAvoidance",
    "ObstacleMemory",
    "TrapParams",
    "arc_clearance_m",
    "arcs_are_clear",
    "check_occupancy",
    "clear_backup_m",
    "decide",
    "gated_curvature_1_m",
    "manoeuvre",
    "obstacle_detected",
    "occupancy_bits",
    "occupancy_from_bits",
    "sweep_is_clear",
    "turn_angle_rad",
]
