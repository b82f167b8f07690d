"""Obstacle memory: where the last few elevation maps saw obstacles, in the world frame.

One map sees 1.5 m × 1 m in front of the rover; once the rover turns or drives on, an
obstacle it saw leaves the grid although it is still there, beside or under the front of
the rover. The memory keeps, for each of the maps seen within the last
``keep_distance_m`` of travel (6 m; at most ``maps_kept``, 40: 80 s at the 2 s frame
period, ``docs/elevation-map.md``), the centres of the fine cells counted as
obstacles (high fine cells inside an occupied coarse cell: the same filter as the 3×3
occupancy), placed in the world frame with the pose the pilot had when the map was
applied, and those the cameras saw in the side bands beside the grid
(``ElevationMap.side_obstacles_xy``). The avoidance manoeuvre is checked against them
(``pilot.avoidance.clearance``), so a turn does not swing the rover into a rock that
has left the cameras' view.

Frames: world (x, y) in m as ``pilot.types.Pose2D``; body x forward, y left.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import numpy.typing as npt

from pilot.elevation.mapper import ElevationMap
from pilot.elevation.params import ElevationParams
from pilot.types import Pose2D

FloatArray = npt.NDArray[np.float64]


class ObstacleMemory:
    """The obstacle points of the last ``maps_kept`` maps (world frame, N × 2, m), of
    those seen within the last ``keep_distance_m`` of travel."""

    def __init__(
        self,
        params: ElevationParams | None = None,
        *,
        maps_kept: int = 40,
        keep_distance_m: float = 6.0,
    ) -> None:
        if maps_kept < 1:
            raise ValueError(f"maps_kept must be >= 1, got {maps_kept}")
        if not keep_distance_m > 0.0:
            raise ValueError(f"keep_distance_m must be > 0, got {keep_distance_m}")
        self.params = params or ElevationParams()
        self.keep_distance_m = keep_distance_m
        self._maps: deque[tuple[float, FloatArray]] = deque(maxlen=maps_kept)
        self.version = 0
        """Counts the changes of what is remembered (a reader can tell it is unchanged)."""

    @property
    def maps_kept(self) -> int:
        """How many maps the memory holds (the oldest is forgotten first)."""
        maxlen = self._maps.maxlen
        assert maxlen is not None
        return maxlen

    def add(self, elevation_map: ElevationMap, pose: Pose2D, *, odometer_m: float = 0.0) -> None:
        """Remember ``elevation_map``'s obstacle cells, seen from ``pose`` (world frame)
        with ``odometer_m`` driven (forward and back, m); maps seen more than
        ``keep_distance_m`` of travel before it are forgotten."""
        points = self.obstacle_points_body(elevation_map) @ _rotation(pose).T + _xy(pose)
        while self._maps and odometer_m - self._maps[0][0] > self.keep_distance_m:
            self._maps.popleft()
        self._maps.append((odometer_m, points))
        self.version += 1

    def clear(self) -> None:
        """Forget everything (the rover was moved by hand, or its estimate reset)."""
        self._maps.clear()
        self.version += 1

    def points(self) -> FloatArray:
        """Every remembered obstacle point, world frame (N × 2, m)."""
        if not self._maps:
            return np.zeros((0, 2))
        return np.vstack([points for _, points in self._maps])

    def obstacle_points_body(self, elevation_map: ElevationMap) -> FloatArray:
        """Body-frame centres (N × 2, m) of the map's fine cells counted as obstacles: in
        its occupied cells, then in the side bands beside the grid."""
        p = self.params
        fx, fy = p.fine_cells_per_coarse_x, p.fine_cells_per_coarse_y
        high = elevation_map.high_fine_cells
        if high.shape != p.fine_shape:
            raise ValueError(
                f"map fine grid is {high.shape}, the memory's params say {p.fine_shape}"
            )
        in_occupied = np.repeat(np.repeat(elevation_map.occupied, fx, axis=0), fy, axis=1)
        rows, cols = np.nonzero(high & in_occupied)
        cell_x, cell_y = p.fine_cell_m
        x = p.grid_near_x_m + (rows + 0.5) * cell_x
        y = p.grid_width_m / 2.0 - (cols + 0.5) * cell_y
        in_grid = np.column_stack([x, y]).astype(np.float64)
        side = elevation_map.side_obstacles_xy
        if side is None or not len(side):
            return in_grid
        return np.vstack([in_grid, np.asarray(side, dtype=np.float64).reshape(-1, 2)])


def _rotation(pose: Pose2D) -> FloatArray:
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    return np.array([[c, -s], [s, c]])


def _xy(pose: Pose2D) -> FloatArray:
    return np.array([pose.x_m, pose.y_m])
