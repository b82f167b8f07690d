"""Tunables of the stereo elevation map, with their defaults and why (``docs/elevation-map.md``).

Lengths in m, angles in rad, disparities and image sizes in pixels. Frames: the rover body
frame of ``pilot.geometry`` (x forward, y left, z up, origin on the ground under the centre
of the wheel footprint).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True, kw_only=True)
class ElevationParams:
    """Everything the elevation mapper can be tuned with (SI; the defaults are the design).

    - Matching (OpenCV ``StereoSGBM``, ``MODE_SGBM_3WAY``): frames are area-averaged down to
      ``processing_width_px`` × ``processing_height_px``; ``num_disparities_px``,
      ``block_size_px``, ``uniqueness_ratio_pct``, ``speckle_window_px``,
      ``speckle_range_px``, ``disp12_max_diff_px`` are OpenCV's; ``pad_left`` pads the images
      so the left columns are matched too.
    - Grid (paper Fig. 9): from body x ``grid_near_x_m`` (the rover's front edge),
      ``grid_length_m`` × ``grid_width_m``, each of the 3×3 cells split into
      ``fine_cells_per_coarse_x`` × ``fine_cells_per_coarse_y`` fine cells; ``side_columns``
      coarse columns mapped on each side for the obstacle memory only, filtered by
      ``side_occupied_count_threshold``.
    - Obstacles: taller than ``elevation_threshold_m`` above the local ground; a point is
      high above ``elevation_threshold_m − detection_margin_m``; a fine cell is high with
      ``min_high_points_per_fine_cell`` high points; a coarse cell is occupied with more than
      ``occupied_count_threshold`` high fine cells (the paper's filter threshold).
    - Local ground plane: ``ground_candidates`` random planes and ``ground_iterations``
      refits over a ``ground_band_m`` band; a plane steeper than ``ground_max_slope_rad``, or
      with fewer than ``ground_min_points`` points, gives way to z = 0; at most
      ``ground_max_points`` points are fitted.

    ``docs/elevation-map.md`` gives each one's meaning, default and reason.
    """

    processing_width_px: int = 320
    processing_height_px: int = 240
    num_disparities_px: int = 64
    block_size_px: int = 5
    uniqueness_ratio_pct: int = 10
    speckle_window_px: int = 100
    speckle_range_px: int = 2
    disp12_max_diff_px: int = 1
    pad_left: bool = True

    grid_near_x_m: float = 0.30
    grid_length_m: float = 1.5
    grid_width_m: float = 1.0
    fine_cells_per_coarse_x: int = 10
    fine_cells_per_coarse_y: int = 6
    side_columns: int = 3
    side_occupied_count_threshold: int = 1

    elevation_threshold_m: float = 0.08
    detection_margin_m: float = 0.03
    min_high_points_per_fine_cell: int = 2
    occupied_count_threshold: int = 2

    ground_candidates: int = 24
    ground_band_m: float = 0.05
    ground_iterations: int = 3
    ground_max_slope_rad: float = 0.35
    ground_min_points: int = 200
    ground_max_points: int = 2000

    def __post_init__(self) -> None:
        checks = {
            "processing_width_px": self.processing_width_px >= 32,
            "processing_height_px": self.processing_height_px >= 32,
            "num_disparities_px": self.num_disparities_px > 0 and self.num_disparities_px % 16 == 0,
            "block_size_px": self.block_size_px >= 1 and self.block_size_px % 2 == 1,
            "grid_length_m": self.grid_length_m > 0.0,
            "grid_width_m": self.grid_width_m > 0.0,
            "fine_cells_per_coarse_x": self.fine_cells_per_coarse_x >= 1,
            "fine_cells_per_coarse_y": self.fine_cells_per_coarse_y >= 1,
            "side_columns": self.side_columns >= 0,
            "side_occupied_count_threshold": self.side_occupied_count_threshold >= 0,
            "elevation_threshold_m": self.elevation_threshold_m > 0.0,
            "detection_margin_m": 0.0 <= self.detection_margin_m < self.elevation_threshold_m,
            "min_high_points_per_fine_cell": self.min_high_points_per_fine_cell >= 1,
            "occupied_count_threshold": self.occupied_count_threshold >= 0,
            "ground_candidates": self.ground_candidates >= 0,
            "ground_band_m": self.ground_band_m > 0.0,
            "ground_iterations": self.ground_iterations >= 1,
            "ground_max_slope_rad": 0.0 < self.ground_max_slope_rad < 1.5,
            "ground_min_points": self.ground_min_points >= 3,
            "ground_max_points": self.ground_max_points >= self.ground_min_points,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"invalid ElevationParams: {', '.join(bad)}")

    @property
    def high_elevation_m(self) -> float:
        """Height above the ground plane over which a point is a high elevation."""
        return self.elevation_threshold_m - self.detection_margin_m

    @property
    def side_width_m(self) -> float:
        """Width of each side band beside the grid (``side_columns`` thirds of its width)."""
        return self.side_columns * self.grid_width_m / 3.0

    @property
    def fine_shape(self) -> tuple[int, int]:
        """(rows along x, near to far; columns along y, left to right) of the fine grid."""
        return 3 * self.fine_cells_per_coarse_x, 3 * self.fine_cells_per_coarse_y

    @property
    def fine_cell_m(self) -> tuple[float, float]:
        """Size of one fine cell: (along x, along y)."""
        rows, cols = self.fine_shape
        return self.grid_length_m / rows, self.grid_width_m / cols
