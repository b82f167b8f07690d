"""The stereo elevation map of paper §5 (Figs. 8–9): a stereo pair in, the 3×3 grid out.

``ElevationMapper(params).process(frame)`` runs, for one ``StereoFrame``:

1. validation and downsampling to the processing size (``stereo.prepare``);
2. OpenCV StereoSGBM disparity (``stereo.DisparityMatcher``);
3. 3-D points in the rover body frame from intrinsics, baseline and camera pose;
4. the local ground plane, fitted robustly to the points in the grid (``ground``);
5. binning into the fine grid (elevation above that plane) and counting, per coarse cell,
   the fine cells holding "high elevations"; a coarse cell is occupied when that count is
   bigger than ``occupied_count_threshold`` (``grid``);
6. the same test in the side bands beside the grid (``side``), whose obstacles are only
   remembered (``ObstacleMemory``), never given to the rules.

It is pure computation on the frame it is given (no clock, no I/O); the only state kept
between frames is the SGBM matcher and the per-pixel rays of the last calibration seen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pilot.elevation.grid import (
    CELL_LABELS,
    bin_points,
    fine_indices,
    per_coarse_cell,
    per_fine_cell,
)
from pilot.elevation.ground import GroundPlane, fit_ground
from pilot.elevation.params import ElevationParams
from pilot.elevation.side import side_obstacle_points
from pilot.elevation.stereo import DisparityMatcher, PixelRays, points_from_disparity, prepare
from pilot.stereo_frame import StereoFrame


@dataclass(frozen=True, slots=True)
class ElevationMap:
    """The elevation map of one stereo frame (grid layout: see ``pilot.elevation.grid``).

    - ``height_m``: fine grid (rows near → far along x, columns left → right along y) of
      the highest elevation above the local ground plane in each fine cell, NaN where
      stereo gave no point (the white areas of Fig. 8).
    - ``high_fine_cells``: the fine cells counted as high elevations.
    - ``counts``: 3×3 number of high fine cells per coarse cell.
    - ``coverage``: 3×3 fraction of each coarse cell's fine cells that hold any point; a
      cell with little coverage is unknown rather than free (the paper does not say what
      to do with it; the map only reports it).
    - ``occupied``: 3×3 occupancy, ``counts > occupied_count_threshold``.
    - ``nearest_obstacle_m``: distance along body x from the grid's near edge (the rover's
      front edge) to the closest high point of an occupied cell; None when no cell is
      occupied. The avoidance expert system's "very close" rule compares it.
    - ``ground``: the plane elevations were measured from.
    - ``valid_disparity_fraction``: share of pixels with a stereo match.
    - ``cell_nearest_m``: 3×3, the same distance per occupied cell (inf for a free one);
      None when the map was made without it (then ``nearest_in_m`` falls back on
      ``nearest_obstacle_m``).
    - ``side_obstacles_xy``: body-frame centres (N × 2, m) of the obstacle fine cells seen
      in the side bands beside the grid (``pilot.elevation.side``); None when not mapped.
    """

    cycle: int
    stamp_s: float
    height_m: npt.NDArray[np.float32]
    high_fine_cells: npt.NDArray[np.bool_]
    counts: npt.NDArray[np.int64]
    coverage: npt.NDArray[np.float64]
    occupied: npt.NDArray[np.bool_]
    nearest_obstacle_m: float | None
    ground: GroundPlane
    valid_disparity_fraction: float
    cell_nearest_m: npt.NDArray[np.float64] | None = None
    side_obstacles_xy: npt.NDArray[np.float64] | None = None

    def nearest_in_m(self, labels: tuple[str, ...]) -> float | None:
        """Distance to the closest obstacle among the occupied cells ``labels`` (from the
        grid's near edge, as ``nearest_obstacle_m``); None when none of them is occupied."""
        found: float | None = None
        for row, names in enumerate(CELL_LABELS):
            for col, label in enumerate(names):
                if label not in labels or not self.occupied[row, col]:
                    continue
                if self.cell_nearest_m is None:
                    return self.nearest_obstacle_m
                distance = float(self.cell_nearest_m[row, col])
                found = distance if found is None else min(found, distance)
        return found

    @property
    def cells(self) -> dict[str, bool]:
        """Occupancy by label: ``{"CL": False, "CF": True, ...}`` (all nine labels)."""
        return {
            label: bool(self.occupied[row, col])
            for row, labels in enumerate(CELL_LABELS)
            for col, label in enumerate(labels)
        }

    @property
    def occupied_labels(self) -> tuple[str, ...]:
        """Labels of the occupied cells, in row-major order (CL first, FR last)."""
        return tuple(label for label, busy in self.cells.items() if busy)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready form (NaN heights become None) for ``telemetry/elevation``."""
        heights = [
            [None if math.isnan(h) else round(float(h), 4) for h in row] for row in self.height_m
        ]
        return {
            "cycle": self.cycle,
            "stamp_s": self.stamp_s,
            "labels": [list(row) for row in CELL_LABELS],
            "occupied": self.occupied.tolist(),
            "counts": self.counts.tolist(),
            "coverage": np.round(self.coverage, 3).tolist(),
            "nearest_obstacle_m": self.nearest_obstacle_m,
            "height_m": heights,
            "ground": {
                "slope_x": self.ground.slope_x,
                "slope_y": self.ground.slope_y,
                "offset_m": self.ground.offset_m,
                "fitted": self.ground.fitted,
            },
            "valid_disparity_fraction": self.valid_disparity_fraction,
        }


class ElevationMapper:
    """Turns stereo frames into elevation maps; see the module docstring for the steps."""

    def __init__(self, params: ElevationParams | None = None) -> None:
        self.params = params or ElevationParams()
        self._matcher = DisparityMatcher(self.params)
        self._rays: PixelRays | None = None

    def disparity(self, frame: StereoFrame) -> npt.NDArray[np.int16]:
        """The raw fixed-point (×16) SGBM disparity of ``frame`` at processing size."""
        pair = prepare(frame, self.params)
        return self._matcher.compute(pair.left, pair.right)

    def process(self, frame: StereoFrame) -> ElevationMap:
        """The elevation map of ``frame``; ValueError (nothing kept) if the frame is bad."""
        p = self.params
        pair = prepare(frame, p)
        disparity = self._matcher.compute(pair.left, pair.right)
        key = (pair.intrinsics, frame.camera_pose)
        if self._rays is None or self._rays.key != key:
            self._rays = PixelRays.build(pair.intrinsics, frame.camera_pose)
        half_width = p.grid_width_m / 2.0
        reach = half_width + p.side_width_m
        seen = points_from_disparity(
            disparity,
            self._rays,
            fx_baseline_px_m=pair.intrinsics.fx_px * frame.baseline_m,
            x_range_m=(p.grid_near_x_m, p.grid_near_x_m + p.grid_length_m),
            y_range_m=(-reach, reach),
        )
        in_grid = (seen[:, 1] >= -half_width) & (seen[:, 1] < half_width)
        points = seen[in_grid]
        side_obstacles = side_obstacle_points(seen[~in_grid], p)
        flat = fine_indices(points, p)
        ground = fit_ground(points, p)
        heights = ground.height_m(points)
        binned = bin_points(points, heights, flat, p)

        high_fine = binned.high_counts >= p.min_high_points_per_fine_cell
        counts = per_coarse_cell(high_fine.astype(np.int64), p)
        fine_per_cell = p.fine_cells_per_coarse_x * p.fine_cells_per_coarse_y
        coverage = per_coarse_cell((binned.point_counts > 0).astype(np.int64), p) / fine_per_cell
        occupied = counts > p.occupied_count_threshold

        # High fine cells that belong to an occupied coarse cell: the obstacles proper.
        obstacle = high_fine & per_fine_cell(occupied, p)
        nearest: float | None = None
        if obstacle.any():
            nearest = max(0.0, float(binned.nearest_high_x_m[obstacle].min()) - p.grid_near_x_m)
        fine_nearest = np.where(obstacle, binned.nearest_high_x_m, np.inf).astype(np.float64)
        fx, fy = p.fine_cells_per_coarse_x, p.fine_cells_per_coarse_y
        cell_nearest = np.maximum(
            fine_nearest.reshape(3, fx, 3, fy).min(axis=(1, 3)) - p.grid_near_x_m, 0.0
        )

        return ElevationMap(
            cycle=frame.cycle,
            stamp_s=frame.stamp_s,
            height_m=binned.max_height_m,
            high_fine_cells=high_fine,
            counts=counts,
            coverage=coverage,
            occupied=occupied,
            nearest_obstacle_m=nearest,
            ground=ground,
            valid_disparity_fraction=float(np.count_nonzero(disparity > 0)) / disparity.size,
            cell_nearest_m=cell_nearest,
            side_obstacles_xy=side_obstacles,
        )
