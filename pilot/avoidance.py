"""Obstacle detection and the avoidance expert system of the paper (§5), on a plain 3×3 grid.

The grid (paper Fig. 9) lies in front of the rover, 1.5 m long × 1 m wide; a cell label is
row then column: row C (close), M (medium), F (far); column L (left), F (front),
R (right)::

    FL FF FR      far
    ML MF MR      medium
    CL CF CR      close       (the rover is below this row)

The three ordered rules, and how this module reads them (``docs/piloting.md`` §4 gives
the reasons):

1. *If the obstacle is very close then back up a bit.* "Very close" is an input flag (the
   pilot sets it when the elevation map's nearest obstacle is within
   ``AvoidanceParams.very_close_m``). It only counts when an obstacle is detected.
2. *Otherwise search for the first free cell, scanning right to left and bottom to top.*
   Bottom is the close row (the rover's end of the map), so the scan order is
   CR CF CL, MR MF ML, FR FF FL. All nine cells are candidates; an occupied cell — the
   obstacle's own — is never free, so it is never selected.
3. *If there are no free cells, select MR.*

Rule 2 holds only when "no collision is assured", so a cell counts as one *to go to* only
when its manoeuvre is: with a ``reachable`` check (the pilot's: the manoeuvre's swept
footprint against the obstacles its last maps saw, ``sweep_is_clear``), the scan skips
cells whose two turns would sweep the rover into a remembered obstacle, and when no free
cell (or, for rule 3, MR) can be reached the rover backs up a bit instead, as rule 1.

The selected cell then gives a two-turn manoeuvre that shifts the rover sideways onto the
lateral line of the *hypothetical cell beside the selected one*, away from the obstacle,
and ends facing the original heading: first an arc toward that side, then an arc back.
The side is right for a right-column cell and left for the front and left columns (a
front cell is only selected when the cell on its right is occupied, by the scan order), so
the shift is −2/3, +1/3 or +2/3 of the grid width for columns R, F, L.

Obstacle detection: an obstacle is detected when at least one of the nine cells is
occupied.

>>> d = decide(occupancy_from_bits(0b000_010_000), very_close=False)  # MF occupied
>>> d.rule, d.cell, d.side, round(d.lateral_shift_m, 3)
(2, 'CR', -1, -0.667)
"""

from __future__ import annotations

import enum
import itertools
import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from pilot.commands import ArcTurn, ObstacleBackup, QueuedCommand
from pilot.forward import wrap_angle_rad

ROWS: tuple[str, ...] = ("C", "M", "F")
"""Rows from close to far (bottom to top of the map)."""
COLUMNS: tuple[str, ...] = ("L", "F", "R")
"""Columns from left to right."""
CELLS: tuple[str, ...] = tuple(r + c for r in ROWS for c in COLUMNS)
"""The nine labels, row-major from the close row: CL CF CR ML MF MR FL FF FR."""
SCAN_ORDER: tuple[str, ...] = tuple(r + c for r in ROWS for c in reversed(COLUMNS))
"""Rule 2's order: right to left within a row, rows bottom (close) to top (far)."""
DEFAULT_CELL = "MR"
"""Rule 3's cell when none is free."""

_COLUMN_LATERAL = {"L": 1.0, "F": 0.0, "R": -1.0}
"""Column centre in cell widths, + to the left (body frame y)."""


class Action(enum.Enum):
    """What the expert system decided."""

    BACKUP = "backup"
    TWO_TURN = "two_turn"


@dataclass(frozen=True, slots=True)
class Decision:
    """The outcome of the three rules.

    ``cell`` is the selected cell (None for a backup); ``side`` is +1 (left) or −1
    (right), the side the manoeuvre moves to (0 for a backup); ``lateral_shift_m`` the
    signed sideways shift of the two-turn manoeuvre, + to the left (0 for a backup).
    """

    rule: int
    action: Action
    cell: str | None
    side: int
    lateral_shift_m: float


@dataclass(frozen=True, slots=True, kw_only=True)
class AvoidanceParams:
    """Tunables of the avoidance manoeuvres (m, m/s, rad).

    - ``very_close_m``: nearest obstacle distance (as the elevation map measures it, along
      body x from the grid's near edge, the rover's front) at or under which rule 1 fires.
    - ``backup_m``: how far rule 1 backs up ("a bit": Fig. 13 shows 0.4 m).
    - ``turn_radius_m``: radius of both arcs of the two-turn manoeuvre.
    - ``grid_width_m``: width of the 3×3 grid (the cells are a third of it).
    - ``speed_fraction``: manoeuvre speed as a fraction of the cruise speed (1: continuous
      driving, no slowdown).
    - ``body_half_length_m`` × ``body_half_width_m``: the rover's footprint around the body
      origin for the sweep check (Rocky 7: wheels reach x = ±0.315 m, y = ±0.205 m), grown
      by ``sweep_clearance_m`` on every side for the pose estimate's and the arcs' errors
      (2 cm: with 5 cm no cell was left for passes the arcs clear by 10–15 cm).
    - ``gate_clearance_m``: the same growth for the goal-seeking gate
      (``gated_curvature_1_m``), which steers the rover past remembered obstacles every
      cycle: 5 cm, since a remembered point is a fine cell's centre, up to ~3 cm inside
      the rock's edge (with 2 cm, marsyard rocks beside the path were scraped by wheels
      the check passed 1–2 cm clear of them).
    """

    very_close_m: float = 0.30
    backup_m: float = 0.40
    turn_radius_m: float = 0.50
    grid_width_m: float = 1.0
    speed_fraction: float = 1.0
    body_half_length_m: float = 0.32
    body_half_width_m: float = 0.21
    sweep_clearance_m: float = 0.02
    gate_clearance_m: float = 0.05

    def __post_init__(self) -> None:
        if self.very_close_m < 0 or self.backup_m <= 0 or self.grid_width_m <= 0:
            raise ValueError(f"avoidance: distances must be positive: {self}")
        if not 0 < self.speed_fraction <= 1:
            raise ValueError(f"avoidance: speed_fraction must be in (0, 1]: {self}")
        if min(self.body_half_length_m, self.body_half_width_m) <= 0 or (
            min(self.sweep_clearance_m, self.gate_clearance_m) < 0
        ):
            raise ValueError(f"avoidance: the footprint must be positive: {self}")
        # The largest shift is two cell widths; two arcs of radius r shift at most 2 r.
        if self.turn_radius_m < self.grid_width_m / 3.0:
            raise ValueError(
                "avoidance: turn_radius_m must be at least grid_width_m / 3 "
                f"so that two arcs can shift two cells sideways: {self}"
            )


def check_occupancy(occupancy: Mapping[str, bool]) -> None:
    """Raise ``ValueError`` unless ``occupancy`` has exactly the nine labels."""
    keys = set(occupancy)
    if keys != set(CELLS):
        missing = sorted(set(CELLS) - keys)
        extra = sorted(keys - set(CELLS))
        raise ValueError(f"occupancy needs the cells {CELLS}: missing {missing}, unknown {extra}")


def occupancy_from_bits(bits: int) -> dict[str, bool]:
    """Occupancy from a 9-bit pattern; bit i (LSB = 0) is ``CELLS[i]``."""
    if not 0 <= bits < 512:
        raise ValueError(f"an occupancy pattern has 9 bits, got {bits}")
    return {cell: bool(bits >> i & 1) for i, cell in enumerate(CELLS)}


def obstacle_detected(occupancy: Mapping[str, bool]) -> bool:
    """Obstacle detection: at least one occupied cell."""
    check_occupancy(occupancy)
    return any(occupancy[c] for c in CELLS)


BACKUP = Decision(rule=1, action=Action.BACKUP, cell=None, side=0, lateral_shift_m=0.0)
"""Rule 1's decision."""


def decide(
    occupancy: Mapping[str, bool],
    *,
    very_close: bool,
    grid_width_m: float = 1.0,
    reachable: Callable[[Decision], bool] | None = None,
) -> Decision | None:
    """The expert system: None when no obstacle is detected, else the first rule that holds.

    ``reachable`` (None: every manoeuvre is) tells whether a two-turn decision can be
    driven without a collision; cells whose manoeuvre cannot are skipped, and when none
    is left the decision is rule 1's backup (see the module docstring).
    """
    if not obstacle_detected(occupancy):
        return None
    if very_close:
        return BACKUP
    free = [c for c in SCAN_ORDER if not occupancy[c]]
    candidates = [(2, c) for c in free] if free else [(3, DEFAULT_CELL)]
    for rule, cell in candidates:
        decision = _two_turn(rule, cell, grid_width_m)
        if reachable is None or reachable(decision):
            return decision
    return BACKUP


def _two_turn(rule: int, cell: str, grid_width_m: float) -> Decision:
    column = cell[1]
    side = -1 if column == "R" else 1
    shift_cells = _COLUMN_LATERAL[column] + side
    return Decision(
        rule=rule,
        action=Action.TWO_TURN,
        cell=cell,
        side=side,
        lateral_shift_m=shift_cells * grid_width_m / 3.0,
    )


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


class DrivenTrack:
    """The last ``length_m`` of the path the rover's reference point drove forward over
    (world x, y, m), one point every ``spacing_m``: ground its body has just covered, so a
    backup that retraces it backs into nothing (the cameras look ahead only; a straight
    backup after a turn leaves the path and can meet a rock it passed, beside the turn).

    ``update`` each cycle with the reference point (the point at ``pivot_x_m`` that moves
    along the body axis), heading and signed speed: driving forward adds points; backing
    up removes those it has passed (they are ahead of the reference point again), so a
    second backup continues along the older path rather than toward where the first one
    began.
    """

    def __init__(self, *, spacing_m: float = 0.02, length_m: float = 3.0) -> None:
        if spacing_m <= 0 or length_m < spacing_m:
            raise ValueError(f"need 0 < spacing_m <= length_m, got {spacing_m}, {length_m}")
        self.spacing_m = spacing_m
        self._points: deque[tuple[float, float]] = deque(maxlen=math.ceil(length_m / spacing_m) + 1)

    def clear(self) -> None:
        """Forget the path (the rover may have been moved while disarmed)."""
        self._points.clear()

    def update(self, ref_xy: tuple[float, float], heading_rad: float, speed_m_s: float) -> None:
        """One cycle: the reference point (world, m), heading (rad), signed speed (m/s)."""
        x, y = ref_xy
        if speed_m_s > 0.0:
            last = self._points[-1] if self._points else None
            if last is None or math.hypot(x - last[0], y - last[1]) >= self.spacing_m:
                self._points.append((x, y))
        elif speed_m_s < 0.0:
            c, s = math.cos(heading_rad), math.sin(heading_rad)
            while self._points:
                px, py = self._points[-1]
                if c * (px - x) + s * (py - y) <= 0.0:
                    break
                self._points.pop()

    def behind(self, ref_xy: tuple[float, float]) -> tuple[tuple[float, float], ...]:
        """The path from ``ref_xy`` back: the reference point, then the track's points,
        nearest (newest) first."""
        return (ref_xy, *reversed(self._points))

    def length_m(self, ref_xy: tuple[float, float]) -> float:
        """Path length from ``ref_xy`` back to the track's oldest point (0 when empty)."""
        path = self.behind(ref_xy)
        return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(path))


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


def turn_angle_rad(lateral_shift_m: float, turn_radius_m: float) -> float:
    """Heading change of each arc so that two opposite arcs shift ``|lateral_shift_m|``.

    Two arcs of radius r turning by a and back shift the rover by 2 r (1 − cos a)
    sideways, so a = acos(1 − |d| / (2 r)); capped at π/2 (the shift is then 2 r).
    """
    ratio = min(abs(lateral_shift_m) / (2.0 * turn_radius_m), 1.0)
    return math.acos(1.0 - ratio)


def manoeuvre(
    decision: Decision,
    *,
    heading_rad: float,
    cruise_speed_m_s: float,
    params: AvoidanceParams,
    track_xy: Sequence[tuple[float, float]] = (),
    pivot_x_m: float = 0.0,
) -> list[QueuedCommand]:
    """The directives of a decision, to insert in front of the current command.

    Rule 1: one ``ObstacleBackup`` of ``params.backup_m``, along ``track_xy`` when given (the
    reference point's driven path, nearest first: ``DrivenTrack.behind``), else straight.
    Rules 2 and 3: two ``ArcTurn``s of radius ``params.turn_radius_m`` — toward
    ``decision.side`` by ``turn_angle_rad``, then back to ``heading_rad`` (the heading at
    the decision, world frame) — which shift the rover ``decision.lateral_shift_m``
    sideways.
    """
    if decision.action is Action.BACKUP:
        return [
            ObstacleBackup(
                distance_m=params.backup_m,
                speed_fraction=params.speed_fraction,
                cruise_speed_m_s=cruise_speed_m_s,
                track_xy=track_xy,
                pivot_x_m=pivot_x_m,
            )
        ]
    angle = turn_angle_rad(decision.lateral_shift_m, params.turn_radius_m)
    curvature = decision.side / params.turn_radius_m
    common = {"speed_fraction": params.speed_fraction, "cruise_speed_m_s": cruise_speed_m_s}
    return [
        ArcTurn(
            target_heading_rad=wrap_angle_rad(heading_rad + decision.side * angle),
            curvature_1_m=curvature,
            turn_rad=angle,
            **common,
        ),
        ArcTurn(
            target_heading_rad=wrap_angle_rad(heading_rad),
            curvature_1_m=-curvature,
            turn_rad=angle,
            returning=True,
            **common,
        ),
    ]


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
    None when no candidate is clear.

    After a manoeuvre the goal-seeking controller turns the rover back toward the goal,
    and that turn can swing its side into a rock that has left the cameras' view. The arc
    of ``curvature_1_m`` followed for ``lookahead_m`` from ``pose_xyh`` is checked against
    ``obstacles_xy`` (world, N × 2) with ``arcs_are_clear``; when it is not clear, the
    turn is eased toward straight ahead in ``steps`` equal steps, down to ``min_fraction``
    of it (the return arc of a manoeuvre keeps turning: a third of its curvature at least),
    and the first clear one is returned. With ``turn_away`` (MOVE_TO's steering), when
    even the least of them is blocked — the rock is beside the rover's front, on the side
    it turns to, or beside a straight path — turns the other way are tried next (away
    from the turn, or for a straight command away from the side the blocking points are
    on), a ``steps``-th of the manoeuvre curvature (``1 / params.turn_radius_m``) at a
    time up to all of it: the rover swings off the rock and the goal-seeking turns it
    back once it is passed. A candidate is clear when its ``arc_clearance_m`` is at least
    ``params.gate_clearance_m``: points within that of the rover's side at the start
    count (only those under the footprint itself are left out), so a rock the rover is
    already brushing blocks every candidate; then, with ``turn_away``, the candidate that
    keeps the most clearance is returned if it keeps more than the command's own.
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
