"""The side bands: obstacles the cameras see beside the 3×3 grid, for the obstacle memory.

The paper's grid is 1 m wide, but the hazard cameras see wider than that in its medium
and far rows (at the plant's 80° horizontal field, ±0.9 m at the grid's middle, ±1.3 m at
its far edge). A rock seen there is not in any of the nine cells, so the expert system
does not act on it; but a moment later it can be beside the rover, where a turn swings
the wheels into it. The side bands keep what the cameras saw there: on each side of the
grid, ``ElevationParams.side_columns`` more columns of coarse cells of the grid's own size
(a third of its width × half a metre along x), with their own local ground plane (a plane
fitted to the band's points: a plane fitted in the grid and extrapolated a metre sideways
would be off by the terrain's roll), the same high-elevation test and the grid's
occupancy filter with one fine cell less (``side_occupied_count_threshold``). Only their
obstacle fine cells are returned; they go to the obstacle memory
(``pilot.avoidance.memory.ObstacleMemory``), never to the rules.

Frames: body (x forward, y left), m.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from pilot.elevation.grid import per_coarse_cell, per_fine_cell
from pilot.elevation.ground import fit_ground
from pilot.elevation.params import ElevationParams

FloatArray = npt.NDArray[np.float64]


def side_obstacle_points(points: npt.NDArray[np.float32], params: ElevationParams) -> FloatArray:
    """Body-frame centres (N × 2) of the fine cells counted as obstacles in both side
    bands, from body-frame ``points`` (N × 3) that lie in the bands' x range (the grid's)
    and anywhere in y (those outside the bands are ignored)."""
    if params.side_columns == 0 or not len(points):
        return np.zeros((0, 2))
    half = params.grid_width_m / 2.0
    reach = half + params.side_width_m
    found = []
    for side in (1.0, -1.0):
        outward = points[:, 1] * side  # distance from the axis toward this side
        band = points[(outward >= half) & (outward < reach)]
        found.append(_band_obstacles(band, side, params))
    return np.vstack(found)


def _band_obstacles(
    band: npt.NDArray[np.float32], side: float, params: ElevationParams
) -> FloatArray:
    """Obstacle fine-cell centres of one band (``side`` +1: left, −1: right)."""
    if len(band) < params.ground_min_points:
        return np.zeros((0, 2))  # too little seen there to tell ground from rock
    ground = fit_ground(band, params)
    high = ground.height_m(band) > params.high_elevation_m
    cell_x, cell_y = params.fine_cell_m
    fx, fy = params.fine_cells_per_coarse_x, params.fine_cells_per_coarse_y
    rows, cols = 3 * fx, params.side_columns * fy
    half = params.grid_width_m / 2.0
    ix = ((band[:, 0] - params.grid_near_x_m) / cell_x).astype(np.intp)
    iy = ((band[:, 1] * side - half) / cell_y).astype(np.intp)  # 0 at the grid's edge
    np.clip(ix, 0, rows - 1, out=ix)
    np.clip(iy, 0, cols - 1, out=iy)
    flat = ix * cols + iy
    high_counts = np.bincount(flat[high], minlength=rows * cols).reshape(rows, cols)
    high_fine = high_counts >= params.min_high_points_per_fine_cell
    counts = per_coarse_cell(high_fine.astype(np.int64), params)
    occupied = counts > params.side_occupied_count_threshold
    r, c = np.nonzero(high_fine & per_fine_cell(occupied, params))
    x = params.grid_near_x_m + (r + 0.5) * cell_x
    y = side * (half + (c + 0.5) * cell_y)
    return np.column_stack([x, y]).astype(np.float64)
