"""The avoidance expert system over all 512 occupancy patterns, against the paper's rules.

The oracle below is written from the paper's text (§5) on the grid *as the figure draws it*
(a 3×3 picture, far row on top, close row at the bottom, left column on the left), with
no code shared with ``pilot.avoidance``:

1. If the obstacle is very close then back up a bit.
2. Otherwise search for the first free cell scanning the map from right to left and from
   bottom to top.
3. If there are no free cells then select MR.

Documented interpretations it encodes (``docs/piloting.md`` §4): an obstacle is detected
when any cell is occupied; "very close" is a flag that only matters when an obstacle is
detected; every cell is a candidate (occupied ones are never free); the manoeuvre shifts
toward the right for a right-column cell, else toward the left, onto the hypothetical cell
beside the selected one.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from pilot.avoidance import (
    BACKUP,
    CELLS,
    Action,
    AvoidanceParams,
    Decision,
    arc_clearance_m,
    check_occupancy,
    clear_backup_m,
    decide,
    gated_curvature_1_m,
    manoeuvre,
    obstacle_detected,
    occupancy_from_bits,
    sweep_is_clear,
    turn_angle_rad,
)
from pilot.commands import ArcTurn, ObstacleBackup
from pilot.geometry import ROCKY7

# The picture of Fig. 9: top row far, bottom row close; columns left, front, right.
PICTURE = (
    ("FL", "FF", "FR"),
    ("ML", "MF", "MR"),
    ("CL", "CF", "CR"),
)


def oracle(occupied: set[str], very_close: bool) -> tuple[int, str | None, float] | None:
    """(rule, selected cell, lateral shift in cell widths, + left) or None: no obstacle."""
    if not occupied:
        return None
    if very_close:
        return (1, None, 0.0)
    selected = None
    for row in reversed(PICTURE):  # bottom to top
        for cell in reversed(row):  # right to left
            if cell not in occupied:
                selected = cell
                break
        if selected:
            break
    rule = 2
    if selected is None:
        rule, selected = 3, "MR"
    # Beside the selected cell, away from the obstacle: a right cell goes further right,
    # a front cell (its right neighbour is occupied) to the left, a left cell further left.
    shift = {"R": -2.0, "F": 1.0, "L": 2.0}[selected[1]]
    return (rule, selected, shift)


ALL_PATTERNS = list(itertools.product(range(512), (False, True)))


@pytest.mark.parametrize(("bits", "very_close"), ALL_PATTERNS)
def test_decide_agrees_with_the_paper_rules(bits: int, very_close: bool) -> None:
    occupancy = occupancy_from_bits(bits)
    occupied = {c for c, busy in occupancy.items() if busy}
    expected = oracle(occupied, very_close)
    got = decide(occupancy, very_close=very_close, grid_width_m=1.5)
    if expected is None:
        assert got is None
        return
    assert got is not None
    rule, cell, shift_cells = expected
    assert (got.rule, got.cell) == (rule, cell)
    if rule == 1:
        assert got.action is Action.BACKUP
        assert (got.side, got.lateral_shift_m) == (0, 0.0)
    else:
        assert got.action is Action.TWO_TURN
        assert got.side == (1 if shift_cells > 0 else -1)
        assert got.lateral_shift_m == pytest.approx(shift_cells * 1.5 / 3)
        assert got.cell not in occupied or rule == 3


def test_bits_cover_every_pattern_once() -> None:
    patterns = {
        tuple(sorted(c for c, b in occupancy_from_bits(i).items() if b)) for i in range(512)
    }
    assert len(patterns) == 512
    with pytest.raises(ValueError, match="9 bits"):
        occupancy_from_bits(512)


def test_detection_is_any_occupied_cell() -> None:
    for bits in range(512):
        assert obstacle_detected(occupancy_from_bits(bits)) is (bits != 0)


def test_occupancy_must_have_exactly_the_nine_labels() -> None:
    full = dict.fromkeys(CELLS, False)
    check_occupancy(full)
    partial = dict(full)
    del partial["MR"]
    with pytest.raises(ValueError, match=r"missing \['MR'\]"):
        decide(partial, very_close=False)
    with pytest.raises(ValueError, match=r"unknown \['XX'\]"):
        check_occupancy({**full, "XX": True})


def _drive(
    items: list[ArcTurn], heading_rad: float, dt_s: float = 0.01
) -> tuple[float, float, float]:
    """Integrate the arcs exactly as the commands ask (a unicycle reference point)."""
    x = y = 0.0
    h = heading_rad
    for item in items:
        turned = 0.0
        while True:
            remaining = item.target_heading_rad - h
            remaining = math.atan2(math.sin(remaining), math.cos(remaining))
            if (remaining if item.curvature_1_m > 0 else -remaining) <= 0:
                break
            ds = 0.1 * dt_s
            h += ds * item.curvature_1_m
            x += ds * math.cos(h)
            y += ds * math.sin(h)
            turned += ds * abs(item.curvature_1_m)
            assert turned < math.pi, "the arc never reached its heading"
    return x, y, h


@pytest.mark.parametrize("cell_bits", [0b000_010_000, 0b000_000_100, 0b000_000_110, 0b111_111_111])
@pytest.mark.parametrize("heading_rad", [0.0, 2.0, -3.0])
def test_two_turns_shift_the_rover_onto_the_hypothetical_cell(
    cell_bits: int, heading_rad: float
) -> None:
    params = AvoidanceParams(turn_radius_m=0.5, grid_width_m=1.0)
    decision = decide(occupancy_from_bits(cell_bits), very_close=False)
    assert decision is not None
    items = manoeuvre(decision, heading_rad=heading_rad, cruise_speed_m_s=0.1, params=params)
    assert [type(i) for i in items] == [ArcTurn, ArcTurn]
    first, second = items
    assert isinstance(first, ArcTurn)
    assert isinstance(second, ArcTurn)
    assert math.copysign(1, first.curvature_1_m) == decision.side  # first toward the side
    assert second.curvature_1_m == -first.curvature_1_m  # then back
    x, y, h = _drive([first, second], heading_rad)
    # In the frame of the decision: the lateral shift is the decision's, heading restored.
    lateral = -x * math.sin(heading_rad) + y * math.cos(heading_rad)
    assert lateral == pytest.approx(decision.lateral_shift_m, abs=0.01)
    assert math.cos(h - heading_rad) == pytest.approx(1.0, abs=1e-4)


def test_rule_1_backs_up_a_bit() -> None:
    params = AvoidanceParams(backup_m=0.4)
    decision = decide(occupancy_from_bits(0b000_000_010), very_close=True)
    assert decision is not None
    assert decision.rule == 1
    (item,) = manoeuvre(decision, heading_rad=0.0, cruise_speed_m_s=0.1, params=params)
    assert isinstance(item, ObstacleBackup)
    assert item.distance_m == 0.4


def test_turn_angle_inverts_the_shift_of_two_arcs() -> None:
    for shift in (0.1, 1 / 3, 2 / 3, 0.9):
        a = turn_angle_rad(shift, 0.5)
        assert 2 * 0.5 * (1 - math.cos(a)) == pytest.approx(shift)
    assert turn_angle_rad(5.0, 0.5) == pytest.approx(math.pi / 2)  # capped


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="turn_radius_m"):
        AvoidanceParams(turn_radius_m=0.2, grid_width_m=1.0)
    with pytest.raises(ValueError, match="speed_fraction"):
        AvoidanceParams(speed_fraction=0.0)
    with pytest.raises(ValueError, match="positive"):
        AvoidanceParams(backup_m=0.0)


# --- the sweep check: a manoeuvre must not swing the rover into a remembered obstacle -----

PARAMS = AvoidanceParams()
PIVOT_X_M = ROCKY7.pivot_x_m


def two_turn_via(cell: str) -> Decision:
    decision = decide(
        occupancy_from_bits(sum(1 << i for i, c in enumerate(CELLS) if c != cell)),
        very_close=False,
    )
    assert decision is not None
    assert decision.cell == cell
    return decision


def clear(decision: Decision, *points_body: tuple[float, float], heading_rad: float = 0.0) -> bool:
    """The sweep check from world (1, 2) at ``heading_rad``, points given in that body frame."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    world = np.array([(1.0 + c * x - s * y, 2.0 + s * x + c * y) for x, y in points_body])
    return sweep_is_clear(
        decision,
        pose_xyh=(1.0, 2.0, heading_rad),
        obstacles_xy=world.reshape(-1, 2),
        params=PARAMS,
        pivot_x_m=PIVOT_X_M,
    )


@pytest.mark.parametrize("heading_rad", [0.0, 1.2, -2.5])
def test_a_rock_beside_the_rover_blocks_the_turn_toward_it_only(heading_rad: float) -> None:
    """fig13's collision of 2026-12-13: a rock out of the grid's view (front right, 0.7 m
    to the side) is in the sweep of a right two-turn and not of a left one."""
    beside_right = (0.35, -0.7)
    assert not clear(two_turn_via("CR"), beside_right, heading_rad=heading_rad)
    assert clear(two_turn_via("CL"), beside_right, heading_rad=heading_rad)
    assert clear(two_turn_via("CR"), (0.35, 0.7), heading_rad=heading_rad)  # mirrored
    assert clear(two_turn_via("CR"), heading_rad=heading_rad)  # nothing remembered
    assert clear(BACKUP, beside_right, heading_rad=heading_rad)


def test_arc_clearance_is_the_least_distance_from_the_footprint() -> None:
    """A point 0.1 m beside the left side, driving straight: 0.1 m all along; turning
    left toward it the side closes in (less), turning right it opens (more); a point
    ahead on the path is hit (0); a point under the rover is left out (inf)."""

    def clearance(curvature_1_m: float, x_m: float, y_m: float) -> float:
        return arc_clearance_m(
            curvature_1_m,
            0.5,
            pose_xyh=(0.0, 0.0, 0.0),
            points=np.array([[x_m, y_m]]),
            params=PARAMS,
            pivot_x_m=PIVOT_X_M,
        )

    side_m = PARAMS.body_half_width_m + 0.1
    assert clearance(0.0, 0.0, side_m) == pytest.approx(0.1, abs=1e-6)
    assert clearance(1.0, 0.3, side_m) < 0.1
    assert clearance(-1.0, 0.3, side_m) > 0.1
    assert clearance(0.0, 0.6, 0.0) == 0.0
    assert clearance(0.0, 0.0, 0.0) == math.inf


def test_a_rock_far_enough_ahead_of_the_sweep_is_clear() -> None:
    """Two arcs of 0.5 m shifting 0.67 m end ~0.94 m further on: a rock 2 m ahead on the
    rover's line is beyond them, one 1 m ahead on the new line is not."""
    via_cr = two_turn_via("CR")
    assert clear(via_cr, (2.0, 0.0))
    assert not clear(via_cr, (1.0, -0.67))


def test_points_already_under_the_rover_are_left_out() -> None:
    assert clear(two_turn_via("CR"), (0.1, 0.0), (-0.25, 0.15))


def test_decide_skips_cells_it_cannot_reach_and_backs_up_when_none_is_left() -> None:
    occupancy = occupancy_from_bits(0b000_010_000)  # MF: rule 2 picks CR first
    no_right = decide(occupancy, very_close=False, reachable=lambda d: d.side > 0)
    assert no_right is not None
    assert (no_right.rule, no_right.cell) == (2, "CF")
    nowhere = decide(occupancy, very_close=False, reachable=lambda d: False)
    assert nowhere == BACKUP
    assert nowhere.rule == 1
    full = occupancy_from_bits(511)
    rule3 = decide(full, very_close=False, reachable=lambda d: True)
    assert rule3 is not None
    assert (rule3.rule, rule3.cell) == (3, "MR")
    assert decide(full, very_close=False, reachable=lambda d: False) == BACKUP
    asked: list[str | None] = []

    def record(decision: Decision) -> bool:
        asked.append(decision.cell)
        return True

    assert decide(occupancy, very_close=True, reachable=record) == BACKUP
    assert asked == []  # rule 1 needs no check


def test_a_backup_stops_short_of_a_remembered_rock_behind() -> None:
    """Straight back from world (1, 2) heading 1.2 rad: nothing behind gives the whole
    0.4 m; a rock 0.18 m behind the grown rear edge leaves 0.16 m, the last 2 cm step
    short of it; one 1 cm behind that edge, none; one under the rover is left out."""
    heading = 1.2
    c, s = math.cos(heading), math.sin(heading)
    edge_m = PARAMS.body_half_length_m + PARAMS.sweep_clearance_m

    def clear_m(*behind_m: float) -> float:
        points = np.array([[1.0 - c * d, 2.0 - s * d] for d in behind_m]).reshape(-1, 2)
        return clear_backup_m(pose_xyh=(1.0, 2.0, heading), obstacles_xy=points, params=PARAMS)

    assert clear_m() == pytest.approx(0.40)
    assert clear_m(edge_m + 0.18) == pytest.approx(0.16)
    assert clear_m(edge_m + 0.01) == 0.0
    assert clear_m(edge_m - 0.04) == pytest.approx(0.40)
    assert clear_m(edge_m - 0.04, edge_m + 0.18) == pytest.approx(0.16)


def test_the_turn_back_to_the_goal_is_eased_off_a_remembered_rock_beside() -> None:
    """A hard left turn toward the goal (2 1/m) with a rock that has left the view, 0.3 m
    left of the rover's side near its front: the full turn and the 2/3 one swing the
    front-left corner into it; the third of it does not, and that is what is driven.
    With nothing remembered, a rock far away, or the rock on the right, the turn is
    kept; with a rock straight ahead (the cameras' business) nothing is clear: None.
    Measured cause: marsyard seeds 6 and 9 of round 1 (docs/piloting.md §4)."""
    heading = 0.7
    c, s = math.cos(heading), math.sin(heading)

    def gated(
        curvature_1_m: float,
        *points_body: tuple[float, float],
        min_fraction: float = 0.0,
        turn_away: bool = False,
    ) -> float | None:
        world = np.array([(1.0 + c * x - s * y, 2.0 + s * x + c * y) for x, y in points_body])
        return gated_curvature_1_m(
            curvature_1_m,
            pose_xyh=(1.0, 2.0, heading),
            obstacles_xy=world.reshape(-1, 2),
            params=PARAMS,
            pivot_x_m=PIVOT_X_M,
            min_fraction=min_fraction,
            turn_away=turn_away,
        )

    beside_left = (0.45, 0.45)
    eased = gated(2.0, beside_left)
    assert eased is not None
    assert 0.0 < eased < 2.0
    assert eased == pytest.approx(2.0 / 3.0)
    assert gated(-2.0, beside_left) == -2.0  # turning away from it
    assert gated(2.0) == 2.0
    assert gated(2.0, (5.0, 5.0)) == 2.0
    assert gated(2.0, (0.45, -0.45)) == 2.0
    ahead = ((0.6, 0.0), (0.6, 0.1), (0.6, -0.1))
    assert gated(2.0, *ahead) is None
    assert gated(2.0, *ahead, turn_away=True) is None  # no way round within 0.5 m
    # Closer beside: only straight ahead clears it; a return arc (which must keep
    # turning, at a third of its curvature at least) finds nothing clear.
    close_left = (0.55, 0.30)
    assert gated(2.0, close_left) == 0.0
    assert gated(2.0, close_left, min_fraction=1.0 / 3.0) is None
    assert gated(2.0, beside_left, min_fraction=1.0 / 3.0) == pytest.approx(2.0 / 3.0)
    # Against the front-left corner: straight on scrapes it too; MOVE_TO's steering
    # (turn_away) swings right, by thirds of the manoeuvre's curvature (two here).
    corner_left = (0.5, 0.2)
    assert gated(2.0, corner_left) is None
    away = gated(2.0, corner_left, turn_away=True)
    assert away == pytest.approx(-2.0 / (3.0 * PARAMS.turn_radius_m))
    assert gated(-2.0, corner_left, turn_away=True) == -2.0  # already turning away
    # Driving straight along a rock just inside the grown width ahead on the left: the
    # blocking points are on the left, so the straight command turns right off them;
    # mirrored, left. Without turn_away nothing is clear.
    along_left = (0.7, 0.25)
    assert gated(0.0, along_left) is None
    right = gated(0.0, along_left, turn_away=True)
    assert right is not None
    assert right < 0.0
    left = gated(0.0, (0.7, -0.25), turn_away=True)
    assert left is not None
    assert left > 0.0
    # Already brushing a rock beside the front-left (3 cm off the side, inside the 5 cm
    # gate clearance): no candidate keeps 5 cm, so MOVE_TO's steering takes the one that
    # keeps the most, away to the right; without turn_away nothing is clear. Measured
    # cause: marsyard seed 10, a 9 cm rock the rover's side ran along at 2-3 cm.
    brushing = (0.2, 0.24)
    assert gated(0.0, brushing) is None
    swerve = gated(0.0, brushing, turn_away=True)
    assert swerve is not None
    assert swerve < 0.0
    with pytest.raises(ValueError, match="lookahead_m"):
        gated_curvature_1_m(
            1.0,
            pose_xyh=(0.0, 0.0, 0.0),
            obstacles_xy=np.zeros((0, 2)),
            params=PARAMS,
            pivot_x_m=PIVOT_X_M,
            lookahead_m=0.0,
        )
