"""Clearance and sweep checks: the rover's footprint against the remembered obstacles.

The footprint is ``AvoidanceParams.body_half_length_m`` × ``body_half_width_m`` around
the body origin; arcs are those of the pivot point (``pivot_x_m``) the commands steer.
Obstacle points are world x, y (N × 2, m), as ``pilot.avoidance.memory`` keeps them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from pilot.avoidance.manoeuvre import turn_angle_rad
from pilot.avoidance.params import AvoidanceParams
from pilot.avoidance.rules import Action, Decision


def sweep_is_clear(
    decision: Decision,
    *,
    pose_xyh: tuple[float, float, float],
    obstacles_xy: npt.NDArray[np.float64],
    params: AvoidanceParams,
    pivot_x_m: float,
) -> bool:
    """Whether the manoeuvre of ``decision``, driven from ``pose_xyh``, keeps the rover off
    every point of ``obstacles_xy`` (``arcs_are_clear``); a backup always is (it retraces
    the path)."""
    if decision.action is Action.BACKUP:
        return True
    angle = turn_angle_rad(decision.lateral_shift_m, params.turn_radius_m)
    curvature = decision.side / params.turn_radius_m
    return arcs_are_clear(
        ((curvature, angle), (-curvature, angle)),
        pose_xyh=pose_xyh,
        obstacles_xy=obstacles_xy,
        params=params,
        pivot_x_m=pivot_x_m,
    )


def arcs_are_clear(
    arcs: Sequence[tuple[float, float]],
    *,
    pose_xyh: tuple[float, float, float],
    obstacles_xy: npt.NDArray[np.float64],
    params: AvoidanceParams,
    pivot_x_m: float,
    step_m: float = 0.02,
) -> bool:
    """Whether driving ``arcs`` — (curvature 1/m, + left; heading change rad ≥ 0) each —
    from ``pose_xyh`` (world x, y of the body origin and heading, m and rad) keeps the
    rover's footprint, grown by ``params.sweep_clearance_m``, off every point of
    ``obstacles_xy`` (world, N × 2, m).

    The arcs are those of the body point at ``pivot_x_m`` (the point the commands steer),
    followed in ``step_m`` steps. Points already under the footprint at the start are
    left out: no manoeuvre avoids them (the rover is on or against that rock already).
    """
    points = np.asarray(obstacles_xy, dtype=np.float64).reshape(-1, 2)
    x0, y0, h0 = pose_xyh
    points = points[~_inside_footprint(np.array([[x0, y0, h0]]), points, params)[0]]
    if not len(points):
        return True
    poses = _poses_along(arcs, pose_xyh=pose_xyh, pivot_x_m=pivot_x_m, step_m=step_m)
    if not len(poses):
        return True
    return not bool(_inside_footprint(poses, points, params).any())


def clear_backup_m(
    *,
    pose_xyh: tuple[float, float, float],
    obstacles_xy: npt.NDArray[np.float64],
    params: AvoidanceParams,
    step_m: float = 0.02,
) -> float:
    """How far, up to ``params.backup_m``, the rover can back straight up from
    ``pose_xyh`` with its grown footprint off every point of ``obstacles_xy`` (world,
    N × 2): all of it when nothing is in the way, else a multiple of ``step_m`` short of
    the first blocked step (0 when even the first one is). Points already
    under the footprint are left out, as in ``arcs_are_clear``."""
    x0, y0, h0 = pose_xyh
    points = np.asarray(obstacles_xy, dtype=np.float64).reshape(-1, 2)
    points = points[~_inside_footprint(np.array([[x0, y0, h0]]), points, params)[0]]
    steps = max(1, math.floor(params.backup_m / step_m + 1e-9))
    if not len(points):
        return params.backup_m
    back = -np.arange(1, steps + 1) * step_m
    poses = np.column_stack(
        [x0 + back * math.cos(h0), y0 + back * math.sin(h0), np.full(steps, h0)]
    )
    hit = _inside_footprint(poses, points, params).any(axis=1)
    if not hit.any():
        return params.backup_m
    return min(int(np.argmax(hit)) * step_m, params.backup_m)


def _inside_footprint(
    poses: npt.NDArray[np.float64], points: npt.NDArray[np.float64], params: AvoidanceParams
) -> npt.NDArray[np.bool_]:
    """M × N: point n inside the grown footprint of the body at pose m (x, y, heading)."""
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    dx = points[None, :, 0] - poses[:, 0:1]
    dy = points[None, :, 1] - poses[:, 1:2]
    along, across = c * dx + s * dy, -s * dx + c * dy
    grow = params.sweep_clearance_m
    inside: npt.NDArray[np.bool_] = (np.abs(along) <= params.body_half_length_m + grow) & (
        np.abs(across) <= params.body_half_width_m + grow
    )
    return inside


def gated_curvature_1_m(
    curvature_1_m: float,
    *,
    pose_xyh: tuple[float, float, float],
    obstacles_xy: npt.NDArray[np.float64],
    params: AvoidanceParams,
    pivot_x_m: float,
    lookahead_m: float = 0.5,
    steps: int = 3,
    min_fraction: float = 0.0,
    turn_away: bool = False,
) -> float | None:
    """The goal-seeking curvature (1/m, + left) gated by the remembered obstacles, or
    None when no candidate is clear (``docs/piloting.md`` §4).

    The arc of ``curvature_1_m`` followed for ``lookahead_m`` from ``pose_xyh`` is checked
    against ``obstacles_xy`` (world, N × 2); when it is not clear the turn is eased toward
    straight ahead in ``steps`` equal steps, down to ``min_fraction`` of it. With
    ``turn_away``, when even the least of them is blocked, turns the other way are tried,
    a ``steps``-th of ``1 / params.turn_radius_m`` at a time up to all of it. A candidate
    is clear when its ``arc_clearance_m`` is at least ``params.gate_clearance_m``; when
    none is, with ``turn_away``, the one keeping the most clearance is returned if it
    keeps more than the command's own.
    """
    if lookahead_m <= 0 or steps < 1 or not 0.0 <= min_fraction <= 1.0:
        raise ValueError(
            "lookahead_m must be > 0, steps >= 1 and min_fraction in [0, 1]: "
            f"{lookahead_m}, {steps}, {min_fraction}"
        )
    points = np.asarray(obstacles_xy, dtype=np.float64).reshape(-1, 2)
    x0, y0, h0 = pose_xyh
    reach_m = lookahead_m + pivot_x_m + params.body_half_length_m + params.body_half_width_m
    points = points[np.hypot(points[:, 0] - x0, points[:, 1] - y0) <= reach_m]
    if not len(points):
        return curvature_1_m
    candidates = [
        curvature_1_m * k / steps for k in range(steps, -1, -1) if k >= min_fraction * steps - 1e-9
    ]
    if turn_away:
        side = math.copysign(1.0, curvature_1_m) if abs(curvature_1_m) > 1e-6 else 0.0
        if side == 0.0:
            across = -math.sin(h0) * (points[:, 0] - x0) + math.cos(h0) * (points[:, 1] - y0)
            mean = float(np.mean(across))
            side = 0.0 if abs(mean) < 1e-3 else math.copysign(1.0, mean)
        away = -side / params.turn_radius_m
        if away != 0.0:
            candidates += [away * k / steps for k in range(1, steps + 1)]
    clearances = []
    for candidate in candidates:
        clearance_m = arc_clearance_m(
            candidate,
            lookahead_m,
            pose_xyh=pose_xyh,
            points=points,
            params=params,
            pivot_x_m=pivot_x_m,
        )
        if clearance_m >= params.gate_clearance_m:
            return candidate
        clearances.append(clearance_m)
    if turn_away:
        best = int(np.argmax(clearances))
        if clearances[best] > clearances[0] + 1e-3:
            return candidates[best]  # nothing keeps the clearance: the most that can be kept
    return None


def arc_clearance_m(
    curvature_1_m: float,
    length_m: float,
    *,
    pose_xyh: tuple[float, float, float],
    points: npt.NDArray[np.float64],
    params: AvoidanceParams,
    pivot_x_m: float,
    step_m: float = 0.02,
) -> float:
    """The least distance (m) between the rover's footprint (not grown) and the points
    (world, N × 2) while its pivot point at ``pivot_x_m`` follows an arc of
    ``curvature_1_m`` (1/m, + left; ~0 is straight) for ``length_m`` from ``pose_xyh``;
    0 for a collision, inf with no point. Points already under the footprint at the
    start are left out, as in ``arcs_are_clear``."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    pts = pts[_footprint_distance_m(np.array([pose_xyh]), pts, params)[0] > 0.0]
    if not len(pts):
        return math.inf
    curvature = curvature_1_m if abs(curvature_1_m) > 1e-6 else 1e-6
    poses = _poses_along(
        ((curvature, abs(curvature) * length_m),),
        pose_xyh=pose_xyh,
        pivot_x_m=pivot_x_m,
        step_m=step_m,
    )
    if not len(poses):
        return math.inf
    return float(_footprint_distance_m(poses, pts, params).min())


def _poses_along(
    arcs: Sequence[tuple[float, float]],
    *,
    pose_xyh: tuple[float, float, float],
    pivot_x_m: float,
    step_m: float,
) -> npt.NDArray[np.float64]:
    """Body poses (M × 3: x, y, heading) every ``step_m`` along ``arcs`` (curvature,
    heading change ≥ 0) of the pivot point, from ``pose_xyh`` (the start left out)."""
    x0, y0, h0 = pose_xyh
    px, py, h = x0 + pivot_x_m * math.cos(h0), y0 + pivot_x_m * math.sin(h0), h0
    poses = []
    for curvature, turn_rad in arcs:
        length_m = abs(turn_rad / curvature)
        steps = max(1, math.ceil(length_m / step_m))
        ds = length_m / steps
        for _ in range(steps):
            mid = h + 0.5 * curvature * ds
            px, py, h = px + ds * math.cos(mid), py + ds * math.sin(mid), h + curvature * ds
            poses.append((px - pivot_x_m * math.cos(h), py - pivot_x_m * math.sin(h), h))
    return np.array(poses, dtype=np.float64).reshape(-1, 3)


def _footprint_distance_m(
    poses: npt.NDArray[np.float64], points: npt.NDArray[np.float64], params: AvoidanceParams
) -> npt.NDArray[np.float64]:
    """M × N: distance from point n to the (not grown) footprint at pose m, 0 inside."""
    c, s = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    dx = points[None, :, 0] - poses[:, 0:1]
    dy = points[None, :, 1] - poses[:, 1:2]
    out_along = np.maximum(np.abs(c * dx + s * dy) - params.body_half_length_m, 0.0)
    out_across = np.maximum(np.abs(-s * dx + c * dy) - params.body_half_width_m, 0.0)
    distance: npt.NDArray[np.float64] = np.hypot(out_along, out_across)
    return distance
