"""Footprints on the ground plane for the demo's report and plots: the rover and the rocks.

More: ``docs/demo.md`` (vcan_sim.demo.footprints).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from vcan_sim.plant.params import DEFAULT_PARAMS, GeometryParams
from vcan_sim.plant.surfaces import rock_mesh
from vcan_sim.scenarios.model import Rock, RockShape

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class RoverFootprint:
    """The rover's footprint rectangle in its body frame: x in ±half_length, y in ±half_width."""

    half_length_m: float
    half_width_m: float

    @staticmethod
    def of(geometry: GeometryParams = DEFAULT_PARAMS.geometry) -> RoverFootprint:
        """The rectangle the wheels span (see the module docstring)."""
        reach_x = max(abs(x) for x in geometry.wheel_x_m) + geometry.wheel_radius_m
        return RoverFootprint(reach_x, geometry.track_m / 2.0 + geometry.wheel_width_m / 2.0)

    @property
    def circumradius_m(self) -> float:
        return math.hypot(self.half_length_m, self.half_width_m)

    def corners(self, x_m: float, y_m: float, yaw_rad: float) -> FloatArray:
        """The four corners (4 × 2, counter-clockwise) of the footprint at a pose."""
        local = np.array(
            [
                [self.half_length_m, self.half_width_m],
                [-self.half_length_m, self.half_width_m],
                [-self.half_length_m, -self.half_width_m],
                [self.half_length_m, -self.half_width_m],
            ]
        )
        return _place(local, x_m, y_m, yaw_rad)


def rock_outline(rock: Rock) -> FloatArray:
    """The rock's ground footprint (V × 2, convex, counter-clockwise), world frame."""
    if rock.shape is RockShape.BOX:
        hx, hy = rock.size_m[0] / 2.0, rock.size_m[1] / 2.0
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    else:
        local = _above_ground_hull(*rock_mesh(rock)[:2])
    return _place(local, rock.x_m, rock.y_m, rock.yaw_rad)


def _above_ground_hull(vertices: FloatArray, indices: list[int]) -> FloatArray:
    """The convex hull (counter-clockwise) of the part of a mesh above z = 0, seen from
    above: its vertices above ground and the points where its edges cross the ground."""
    tri = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    a = vertices[np.concatenate([tri[:, 0], tri[:, 1], tri[:, 2]])]
    b = vertices[np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])]
    crossing = (a[:, 2] > 0.0) != (b[:, 2] > 0.0)
    a, b = a[crossing], b[crossing]
    t = (a[:, 2] / (a[:, 2] - b[:, 2]))[:, None]
    ground = a[:, :2] + t * (b[:, :2] - a[:, :2])
    above = vertices[vertices[:, 2] >= 0.0][:, :2]
    points = np.concatenate([above, ground]).astype(np.float32)
    hull = cv2.convexHull(points, clockwise=False).reshape(-1, 2)
    return hull.astype(np.float64)


def _place(local: FloatArray, x_m: float, y_m: float, yaw_rad: float) -> FloatArray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    rotation = np.array([[c, -s], [s, c]])
    placed: FloatArray = local @ rotation.T + np.array([x_m, y_m])
    return placed


def _outline_radius_m(outline: FloatArray) -> tuple[FloatArray, float]:
    centre = outline.mean(axis=0)
    return centre, float(np.max(np.linalg.norm(outline - centre, axis=1)))


def clearances_m(
    poses: FloatArray,
    outlines: list[FloatArray],
    footprint: RoverFootprint,
    *,
    beyond_m: float = 1.0,
) -> FloatArray:
    """Distance (m) from the rover's footprint to each rock's, for every pose.

    ``poses`` is N × 3 (x_m, y_m, yaw_rad) in the world frame; the result is N × R (one
    column per outline). Where the rock is certainly further than ``beyond_m`` the value
    is only a lower bound above ``beyond_m`` (the centre distance minus both radii), which
    keeps a long traverse among many rocks cheap.
    """
    n = len(poses)
    result = np.full((n, len(outlines)), np.inf)
    if n == 0:
        return result
    xy = poses[:, :2]
    for j, outline in enumerate(outlines):
        centre, radius = _outline_radius_m(outline)
        rough = np.linalg.norm(xy - centre, axis=1) - radius - footprint.circumradius_m
        result[:, j] = rough
        near = np.flatnonzero(rough < beyond_m)
        if near.size:
            result[near, j] = _exact(poses[near], outline, footprint)
    return result


def _exact(poses: FloatArray, outline: FloatArray, footprint: RoverFootprint) -> FloatArray:
    """Polygon distance between the footprint at each pose and one rock outline (K poses)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    # The rock's vertices in each pose's body frame: K × V × 2.
    dx = outline[None, :, 0] - poses[:, None, 0]
    dy = outline[None, :, 1] - poses[:, None, 1]
    bx = c[:, None] * dx + s[:, None] * dy
    by = -s[:, None] * dx + c[:, None] * dy
    hx, hy = footprint.half_length_m, footprint.half_width_m
    # Rock vertices to the rectangle (0 inside it).
    ex = np.maximum(np.abs(bx) - hx, 0.0)
    ey = np.maximum(np.abs(by) - hy, 0.0)
    vertex_to_rect = np.sqrt(ex * ex + ey * ey).min(axis=1)
    # Rectangle corners to the rock's edges: K × 4 corners × V edges.
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    ax, ay = bx, by
    bx2, by2 = np.roll(bx, -1, axis=1), np.roll(by, -1, axis=1)
    ex_, ey_ = bx2 - ax, by2 - ay
    length2 = np.maximum(ex_ * ex_ + ey_ * ey_, 1e-18)
    px = corners[None, :, 0, None] - ax[:, None, :]
    py = corners[None, :, 1, None] - ay[:, None, :]
    t = np.clip((px * ex_[:, None, :] + py * ey_[:, None, :]) / length2[:, None, :], 0.0, 1.0)
    qx = px - t * ex_[:, None, :]
    qy = py - t * ey_[:, None, :]
    corner_to_edges = np.sqrt(qx * qx + qy * qy).min(axis=(1, 2))
    distance: FloatArray = np.minimum(vertex_to_rect, corner_to_edges)
    # Separating axes: the rectangle's two and every rock edge's normal.
    overlap = np.ones(len(poses), dtype=bool)
    for axis_x, axis_y in (
        (np.ones_like(c), np.zeros_like(c)),
        (np.zeros_like(c), np.ones_like(c)),
    ):
        overlap &= _overlap_on(axis_x[:, None], axis_y[:, None], bx, by, corners)
    overlap &= _overlap_on(-ey_, ex_, bx, by, corners, per_edge=True)
    distance[overlap] = 0.0
    return distance


def _overlap_on(
    nx: FloatArray,
    ny: FloatArray,
    bx: FloatArray,
    by: FloatArray,
    corners: FloatArray,
    *,
    per_edge: bool = False,
) -> npt.NDArray[np.bool_]:
    """Whether the projections of the rock (bx, by) and the rectangle overlap on the axes
    (nx, ny): K × A axes; True for a pose only when they overlap on every axis."""
    if not per_edge:
        nx = np.broadcast_to(nx, (bx.shape[0], 1))
        ny = np.broadcast_to(ny, (bx.shape[0], 1))
    # Projections: rock K × A × V, rectangle K × A × 4.
    rock = nx[:, :, None] * bx[:, None, :] + ny[:, :, None] * by[:, None, :]
    rect = nx[:, :, None] * corners[None, None, :, 0] + ny[:, :, None] * corners[None, None, :, 1]
    apart = (rock.max(axis=2) < rect.min(axis=2)) | (rect.max(axis=2) < rock.min(axis=2))
    result: npt.NDArray[np.bool_] = ~apart.any(axis=1)
    return result


__all__ = ["RoverFootprint", "clearances_m", "rock_outline"]
