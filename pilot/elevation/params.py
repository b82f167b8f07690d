"""Tunables of the stereo elevation map, with their defaults and why (``docs/elevation-map.md``).

Lengths in m, angles in rad, disparities and image sizes in pixels. Frames: the rover body
frame of ``pilot.geometry`` (x forward, y left, z up, origin on the ground under the centre
of the wheel footprint).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True, kw_only=True)
class ElevationParams:
    """Everything the elevation mapper can be tuned with; the defaults are the design.

    Matching (OpenCV ``StereoSGBM``, ``MODE_SGBM_3WAY``):

    - ``processing_width_px`` × ``processing_height_px``: frames larger than this are
      area-averaged down to it (intrinsics scaled alike); 320×240 keeps one frame well
      under 15 ms on this machine. Smaller frames are used as they are.
    - ``num_disparities_px``: disparity search range (multiple of 16). 64 px covers depths
      from ``fx·baseline/64`` (0.23 m for the plant's cameras) outwards.
    - ``block_size_px``: matching window (odd). ``uniqueness_ratio_pct``,
      ``speckle_window_px``, ``speckle_range_px``, ``disp12_max_diff_px``: OpenCV's
      post-filters that reject ambiguous matches and small disparity blobs.
    - ``pad_left``: pad both images on the left by ``num_disparities_px`` before matching
      so that SGBM does not blank the left ``num_disparities_px`` columns of the left image
      (about a fifth of the field of view at 320 px); the pixels whose true match would lie
      left of the right image still come out invalid.

    Grid (paper §5, Fig. 9: 1.5 m long × 1 m wide in front of the rover):

    - ``grid_near_x_m``: body x where the grid starts, the rover's front edge (the paper's
      cameras range "from the edge of the rover up to 1.5 meters"; Rocky 7 is 60 cm long and
      the body origin is at the centre of the footprint, so 0.30 m).
    - ``grid_length_m`` × ``grid_width_m``: 1.5 m along x, 1 m across (centred on y = 0).
    - ``fine_cells_per_coarse_x`` × ``fine_cells_per_coarse_y``: the fine elevation grid
      inside each of the 3×3 coarse cells; 10 × 6 gives 5.0 cm × 5.6 cm fine cells (the
      coarse cells are 0.5 m × 1/3 m, so square fine cells would not tile them).
    - ``side_columns``: columns of coarse cells of the same size mapped on each side of
      the grid, for the obstacle memory only (``pilot.elevation.side``): 3 reach ±1.5 m,
      beyond what the cameras see (±1.3 m at the far edge); 0 maps the grid alone.
    - ``side_occupied_count_threshold``: the side bands' filter, as
      ``occupied_count_threshold`` for the grid: a side cell holds obstacles when more
      of its fine cells than this are high. 1 (two fine cells): a rock beside the grid is
      seen obliquely, at the field's edge, often in part; with the grid's 2, marsyard
      seed 9 (0.1 m/s) ran a wheel onto a 15 cm rock beside its path, with 1 it did not
      (and seeds 1–10 went from 7 to 8 without contact, ``docs/elevation-map.md`` §5b).

    Obstacles:

    - ``elevation_threshold_m``: the obstacle height: rocks taller than this above the
      local ground are obstacles to avoid. 0.08 m is ~0.6 of the 13 cm wheel: lower rocks
      are climbed by the rocker-bogie, higher ones are avoided.
    - ``detection_margin_m``: a 3-D point is a "high elevation" when it lies more than
      ``elevation_threshold_m − detection_margin_m`` (``high_elevation_m``, 5 cm) above
      the fitted ground plane. Without a margin a rock just over the obstacle height
      shows almost nothing above it (a half-buried 9 cm rock 12 cm across has a 5 cm
      wide cap above 8 cm: one fine cell, never an occupied cell); with 3 cm its part
      above 5 cm is ~10 cm across, which the count below sees.
    - ``min_high_points_per_fine_cell``: a fine cell counts as high when at least this many
      of its points are high elevations (a single mismatched pixel does not make a rock).
    - ``occupied_count_threshold``: a coarse cell is occupied when its number of high fine
      cells is *bigger than* this (the paper's "predefined value used as a filter
      threshold"). 2 means at least three high fine cells, ~85 cm² of rock top.

    Local ground plane (elevations are measured from it, not from z = 0, so a slope ahead
    is not an obstacle):

    - ``ground_candidates``: random three-point planes tried (besides z = 0) before the
      refits; the one with the most points within the band wins.
    - ``ground_band_m``: points within this of a plane count as its ground points.
    - ``ground_iterations``: least-squares refits over the band of the current plane.
    - ``ground_max_slope_rad``: a fitted plane steeper than this relative to the body is
      refused and z = 0 used instead (a wall of rock filling the view is not ground).
    - ``ground_min_points``: fewer ground points than this: use z = 0.
    - ``ground_max_points``: the fit uses at most this many points (evenly strided).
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
