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

import pytest

from pilot.avoidance import (
    CELLS,
    Action,
    AvoidanceParams,
    check_occupancy,
    decide,
    manoeuvre,
    obstacle_detected,
    occupancy_from_bits,
    turn_angle_rad,
)
from pilot.commands import ArcTurn, Backup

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
    assert isinstance(item, Backup)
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
