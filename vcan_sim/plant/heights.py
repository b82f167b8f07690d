"""The terrain's heights on a regular grid: the sum of a scenario's layers (roughness,
slopes, a heightfield file), sampled once, interpolated bilinearly."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from vcan_sim.scenarios.model import HeightfieldFile, TerrainSpec, load_heightfield_array

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class HeightGrid:
    """Heights on a regular grid: ``heights[i, j]`` at ``(x0 + j*cell, y0 + i*cell)``."""

    origin_x_m: float
    origin_y_m: float
    cell_m: float
    heights: FloatArray

    @property
    def shape(self) -> tuple[int, int]:
        """(rows along y, columns along x)."""
        ny, nx = self.heights.shape
        return ny, nx

    @property
    def is_flat(self) -> bool:
        """True when every height is zero (the plane z = 0 stands in for it)."""
        return not bool(np.any(self.heights))

    def height_at(self, x_m: float, y_m: float) -> float:
        """Ground height at (x, y), bilinear; clamped to the grid's edge outside it."""
        ny, nx = self.heights.shape
        fx = min(max((x_m - self.origin_x_m) / self.cell_m, 0.0), nx - 1.000001)
        fy = min(max((y_m - self.origin_y_m) / self.cell_m, 0.0), ny - 1.000001)
        j = int(fx)
        i = int(fy)
        tx = fx - j
        ty = fy - i
        h = self.heights
        top = h[i, j] * (1 - tx) + h[i, j + 1] * tx
        bottom = h[i + 1, j] * (1 - tx) + h[i + 1, j + 1] * tx
        return float(top * (1 - ty) + bottom * ty)

    def heights_at(self, xs: FloatArray, ys: FloatArray) -> FloatArray:
        """Vectorised :meth:`height_at` for arrays of the same shape."""
        ny, nx = self.heights.shape
        fx = np.clip((xs - self.origin_x_m) / self.cell_m, 0.0, nx - 1.000001)
        fy = np.clip((ys - self.origin_y_m) / self.cell_m, 0.0, ny - 1.000001)
        j = fx.astype(np.int64)
        i = fy.astype(np.int64)
        tx = fx - j
        ty = fy - i
        h = self.heights
        top = h[i, j] * (1 - tx) + h[i, j + 1] * tx
        bottom = h[i + 1, j] * (1 - tx) + h[i + 1, j + 1] * tx
        return np.asarray(top * (1 - ty) + bottom * ty, dtype=np.float64)

    def normal_at(self, x_m: float, y_m: float) -> tuple[float, float, float]:
        """Unit upward normal of the ground at (x, y), from central differences."""
        d = self.cell_m
        gx = (self.height_at(x_m + d, y_m) - self.height_at(x_m - d, y_m)) / (2 * d)
        gy = (self.height_at(x_m, y_m + d) - self.height_at(x_m, y_m - d)) / (2 * d)
        n = math.sqrt(gx * gx + gy * gy + 1.0)
        return (-gx / n, -gy / n, 1.0 / n)


def build_height_grid(spec: TerrainSpec, *, seed: int) -> HeightGrid:
    """Sample the terrain's layers (roughness, slopes, heightfield file) onto its grid."""
    x0, y0, x1, y1 = spec.extent_m
    cell = spec.cell_m
    nx = math.ceil((x1 - x0) / cell) + 1
    ny = math.ceil((y1 - y0) / cell) + 1
    xs = x0 + cell * np.arange(nx, dtype=np.float64)
    ys = y0 + cell * np.arange(ny, dtype=np.float64)
    gx, gy = np.meshgrid(xs, ys)  # shape (ny, nx)
    heights = np.zeros((ny, nx), dtype=np.float64)
    if spec.roughness is not None:
        rng = np.random.default_rng(seed)
        amplitude = spec.roughness.amplitude_m
        wavelength = spec.roughness.wavelength_m
        for _ in range(spec.roughness.octaves):
            heights += amplitude * _value_noise(rng, nx=nx, ny=ny, cells_per_wave=wavelength / cell)
            amplitude /= 2.0
            wavelength /= 2.0
    for slope in spec.slopes:
        s = (gx - slope.foot_x_m) * math.cos(slope.uphill_heading_rad) + (
            gy - slope.foot_y_m
        ) * math.sin(slope.uphill_heading_rad)
        if slope.length_m is not None:
            s = np.clip(s, 0.0, slope.length_m)
        elif not slope.both_sides:
            s = np.maximum(s, 0.0)
        heights += math.tan(slope.angle_rad) * s
    if spec.heightfield is not None:
        heights += _resample_heightfield(spec.heightfield, gx, gy)
    return HeightGrid(origin_x_m=x0, origin_y_m=y0, cell_m=cell, heights=heights)


def _value_noise(
    rng: np.random.Generator, *, nx: int, ny: int, cells_per_wave: float
) -> FloatArray:
    """Smooth noise in [-1, 1]: a random lattice (one value per wavelength), bicubic."""
    cx = max(2, math.ceil(nx / max(cells_per_wave, 1.0)) + 1)
    cy = max(2, math.ceil(ny / max(cells_per_wave, 1.0)) + 1)
    lattice = rng.uniform(-1.0, 1.0, size=(cy, cx)).astype(np.float32)
    up = cv2.resize(lattice, (nx, ny), interpolation=cv2.INTER_CUBIC)
    return np.clip(up.astype(np.float64), -1.0, 1.0)


def _resample_heightfield(hf: HeightfieldFile, gx: FloatArray, gy: FloatArray) -> FloatArray:
    source = load_heightfield_array(hf).astype(np.float32)
    map_x = ((gx - hf.origin_x_m) / hf.cell_m).astype(np.float32)
    map_y = ((gy - hf.origin_y_m) / hf.cell_m).astype(np.float32)
    out = cv2.remap(source, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.astype(np.float64)
