"""Stereo elevation map (paper §5, Figs. 8–9): a stereo pair → the 3×3 obstacle grid.

Public API: ``ElevationMapper(params).process(frame) -> ElevationMap``, ``ElevationParams``,
``CELL_LABELS``. The obstacles of the last maps are kept by
``pilot.avoidance.memory.ObstacleMemory``.
Details and the interpretation of the paper: ``docs/elevation-map.md``.
"""

from pilot.elevation.grid import CELL_LABELS
from pilot.elevation.ground import GroundPlane
from pilot.elevation.mapper import ElevationMap, ElevationMapper
from pilot.elevation.params import ElevationParams

__all__ = [
    "CELL_LABELS",
    "ElevationMap",
    "ElevationMapper",
    "ElevationParams",
    "GroundPlane",
]
