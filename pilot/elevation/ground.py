"""The local ground plane under the elevation grid, fitted robustly to the stereo points.

The plane is ``z = slope_x · x + slope_y · y + offset_m`` in the body frame. The fit is a
small deterministic RANSAC followed by least squares:

1. candidates: the rover's own support plane z = 0 (the body origin is on the ground) and
   ``ground_candidates`` planes through three points of an evenly strided sample (the
   triples come from a generator seeded with 0, so the same points give the same plane);
   candidates steeper than ``ground_max_slope_rad`` relative to the body are dropped;
2. the candidate with the most points within ``ground_band_m`` wins (z = 0 wins ties);
3. ``ground_iterations`` least-squares refits over the points within the band of the
   current plane.

Obstacles stand above the band and never enter the fit, and the ground is the plane most
points agree on, so a slope ahead is ground, not an obstacle. With too few points, or a
refit that comes out too steep, the fit is refused and z = 0 used: then the rover's own
plane is the best guess, and a report of "occupied" is the safe side of the error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pilot.elevation.params import ElevationParams


@dataclass(frozen=True, slots=True)
class GroundPlane:
    """``z = slope_x · x + slope_y · y + offset_m`` (body frame); ``fitted`` False means
    the fit was refused and this is the rover's support plane z = 0."""

    slope_x: float
    slope_y: float
    offset_m: float
    fitted: bool
    inliers: int

    def height_m(self, points: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Height of each point (N × 3) above the plane, along body z."""
        plane_z = self.slope_x * points[:, 0] + self.slope_y * points[:, 1] + self.offset_m
        result: npt.NDArray[np.float32] = (points[:, 2] - plane_z).astype(np.float32)
        return result


SUPPORT_PLANE = GroundPlane(0.0, 0.0, 0.0, fitted=False, inliers=0)


def fit_ground(points: npt.NDArray[np.float32], params: ElevationParams) -> GroundPlane:
    """Fit the local ground plane to body-frame ``points`` (N × 3) inside the grid."""
    stride = max(1, math.ceil(len(points) / params.ground_max_points))
    sample = points[::stride].astype(np.float64)
    if len(sample) < params.ground_min_points:
        return SUPPORT_PLANE
    design = np.column_stack([sample[:, 0], sample[:, 1], np.ones(len(sample))])
    max_slope = math.tan(params.ground_max_slope_rad)
    coeffs = _best_candidate(sample, design, params, max_slope)
    inliers = 0
    for _ in range(params.ground_iterations):
        mask = np.abs(sample[:, 2] - design @ coeffs) < params.ground_band_m
        inliers = int(mask.sum())
        if inliers < params.ground_min_points:
            return SUPPORT_PLANE
        coeffs, *_ = np.linalg.lstsq(design[mask], sample[mask, 2], rcond=None)
        if math.hypot(float(coeffs[0]), float(coeffs[1])) > max_slope:
            return SUPPORT_PLANE
    return GroundPlane(float(coeffs[0]), float(coeffs[1]), float(coeffs[2]), True, inliers)


def _best_candidate(
    sample: npt.NDArray[np.float64],
    design: npt.NDArray[np.float64],
    params: ElevationParams,
    max_slope: float,
) -> npt.NDArray[np.float64]:
    """The candidate plane (coefficients of ``design``) with the most points in the band."""
    rng = np.random.default_rng(0)
    triples = rng.integers(0, len(sample), size=(params.ground_candidates, 3))
    a, b, c = sample[triples[:, 0]], sample[triples[:, 1]], sample[triples[:, 2]]
    normals = np.cross(b - a, c - a)
    upright = np.abs(normals[:, 2]) > 1e-9
    normals, a = normals[upright], a[upright]
    slope_x = -normals[:, 0] / normals[:, 2]
    slope_y = -normals[:, 1] / normals[:, 2]
    offset = a[:, 2] - slope_x * a[:, 0] - slope_y * a[:, 1]
    gentle = np.hypot(slope_x, slope_y) <= max_slope
    candidates = np.vstack([np.zeros((1, 3)), np.column_stack([slope_x, slope_y, offset])[gentle]])
    residuals = np.abs(sample[:, 2][None, :] - candidates @ design.T)
    scores = np.count_nonzero(residuals < params.ground_band_m, axis=1)
    best: npt.NDArray[np.float64] = candidates[int(np.argmax(scores))]
    return best
