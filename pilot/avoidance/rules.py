"""The avoidance expert system of the paper (§5): three ordered rules on the 3×3 grid.

1. *If the obstacle is very close then back up a bit.* "Very close" is an input flag
   (obstacle detection sets it when the nearest obstacle is within
   ``AvoidanceParams.very_close_m``).
2. *Otherwise search for the first free cell, scanning right to left and bottom to top*
   (``grid.SCAN_ORDER``: CR CF CL, MR MF ML, FR FF FL). An occupied cell is never free.
3. *If there are no free cells, select MR.*

A cell counts only when its manoeuvre is reachable (the ``reachable`` check: no
remembered obstacle in its swept footprint); when none is, the rover backs up as in
rule 1. The selected cell gives a two-turn manoeuvre that shifts the rover onto the
lateral line of the hypothetical cell beside it, away from the obstacle: −2/3, +1/3 or
+2/3 of the grid width for columns R, F, L. ``docs/piloting.md`` §4 gives the reasons.

>>> from pilot.avoidance.grid import occupancy_from_bits
>>> d = decide(occupancy_from_bits(0b000_010_000), very_close=False)  # MF occupied
>>> d.rule, d.cell, d.side, round(d.lateral_shift_m, 3)
(2, 'CR', -1, -0.667)
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from pilot.avoidance.grid import DEFAULT_CELL, SCAN_ORDER, obstacle_detected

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
