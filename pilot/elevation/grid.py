"""The elevation grid of paper Fig. 9: a fine height grid and its 3×3 labelled cells.

Layout (body frame): rows run along x from the rover's front edge outwards (row 0 is the
closest), columns run along y from left (+y) to right (−y). The 3×3 arrays use the same
orientation, so ``occupied[0, 0]`` is CL and ``occupied[2, 2]`` is FR::

        row 0: CL CF CR    (Close:  grid_near_x … +0.5 m)
        row 1: ML MF MR    (Medium: +0.5 … +1.0 m)
        row 2: FL FF FR    (Far:    +1.0 … +1.5 m)

Seen from above with the rover at the bottom of a page, the picture is these rows upside
down (far on top), as in Fig. 9.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pilot.elevation.params import ElevationParams

CELL_LABELS: tuple[tuple[str, str, str], ...] = (
    ("CL", "CF", "CR"),
    ("ML", "MF", "MR"),
    ("FL", "FF", "FR"),
)
"""Labels of the 3×3 cells; first letter distance (Close, Medium, Far), second letter
side (Left, Front, Right); indexed ``[row][column]`` like the 3×3 arrays."""


@dataclass(frozen=True, slots=True)
class BinnedPoints:
    """Per fine cell: the number of points, of high points and the highest elevation."""

    point_counts: npt.NDArray[np.int64]
    high_counts: npt.NDArray[np.int64]
    max_height_m: npt.NDArray[np.float32]
    """NaN where the fine cell holds no point."""
    nearest_high_x_m: npt.NDArray[np.float32]
    """Smallest body x among the high points of each fine cell (inf if none)."""


def fine_indices(points: npt.NDArray[np.float32], params: ElevationParams) -> npt.NDArray[np.intp]:
    """Flat fine-cell index of every point (all points must lie inside the grid; the
    indices are clipped so that a point on the far or right boundary stays in)."""
    rows, cols = params.fine_shape
    cell_x, cell_y = params.fine_cell_m
    half_width = params.grid_width_m / 2.0
    ix = ((points[:, 0] - params.grid_near_x_m) / cell_x).astype(np.intp)
    iy = ((half_width - points[:, 1]) / cell_y).astype(np.intp)
    np.clip(ix, 0, rows - 1, out=ix)
    np.clip(iy, 0, cols - 1, out=iy)
    flat: npt.NDArray[np.intp] = ix * cols + iy
    return flat


def bin_points(
    points: npt.NDArray[np.float32],
    heights_m: npt.NDArray[np.float32],
    flat: npt.NDArray[np.intp],
    params: ElevationParams,
) -> BinnedPoints:
    """Bin points already inside the grid (``flat`` = their fine-cell indices)."""
    rows, cols = params.fine_shape
    n_cells = rows * cols
    high = heights_m > params.high_elevation_m
    point_counts = np.bincount(flat, minlength=n_cells)
    high_counts = np.bincount(flat[high], minlength=n_cells)
    max_height = np.full(n_cells, -np.inf, dtype=np.float32)
    np.maximum.at(max_height, flat, heights_m)
    max_height[point_counts == 0] = np.nan
    nearest_x = np.full(n_cells, np.inf, dtype=np.float32)
    np.minimum.at(nearest_x, flat[high], points[high, 0])
    shape = (rows, cols)
    return BinnedPoints(
        point_counts.reshape(shape),
        high_counts.reshape(shape),
        max_height.reshape(shape),
        nearest_x.reshape(shape),
    )


def per_coarse_cell(fine: npt.NDArray[np.int64], params: ElevationParams) -> npt.NDArray[np.int64]:
    """Sum a fine-grid array over each coarse cell (3×3 for the grid; a side band's
    fine array of ``side_columns`` coarse columns gives 3 × ``side_columns``)."""
    fx, fy = params.fine_cells_per_coarse_x, params.fine_cells_per_coarse_y
    rows, cols = fine.shape
    result: npt.NDArray[np.int64] = fine.reshape(rows // fx, fx, cols // fy, fy).sum(axis=(1, 3))
    return result


def per_fine_cell(coarse: npt.NDArray[np.bool_], params: ElevationParams) -> npt.NDArray[np.bool_]:
    """A coarse-cell array spread over the fine cells each coarse cell holds (the inverse
    layout of ``per_coarse_cell``)."""
    fx, fy = params.fine_cells_per_coarse_x, params.fine_cells_per_coarse_y
    result: npt.NDArray[np.bool_] = np.repeat(np.repeat(coarse, fx, axis=0), fy, axis=1)
    return result
