"""The 3×3 grid in front of the rover (paper Fig. 9) and obstacle detection on it.

The grid lies 1.5 m long × 1 m wide in front of the rover; a cell label is row then
column: row C (close), M (medium), F (far); column L (left), F (front), R (right)::

    FL FF FR      far
    ML MF MR      medium
    CL CF CR      close       (the rover is below this row)

An obstacle is detected when at least one of the nine cells is occupied. On the wire
(the ``pattern`` of an ``obstacle.detected`` event) an occupancy is 9 bits, bit i
(LSB = 0) for ``CELLS[i]``.
"""

from __future__ import annotations

from collections.abc import Mapping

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


def check_occupancy(occupancy: Mapping[str, bool]) -> None:
    """Raise ``ValueError`` unless ``occupancy`` has exactly the nine labels."""
    keys = set(occupancy)
    if keys != set(CELLS):
        missing = sorted(set(CELLS) - keys)
        extra = sorted(keys - set(CELLS))
        raise ValueError(f"occupancy needs the cells {CELLS}: missing {missing}, unknown {extra}")


def occupancy_bits(occupancy: Mapping[str, bool]) -> int:
    """The 9-bit pattern of an occupancy; bit i (LSB = 0) is ``CELLS[i]``."""
    return sum(1 << i for i, c in enumerate(CELLS) if occupancy[c])


def occupancy_from_bits(bits: int) -> dict[str, bool]:
    """Occupancy from a 9-bit pattern; bit i (LSB = 0) is ``CELLS[i]``."""
    if not 0 <= bits < 512:
        raise ValueError(f"an occupancy pattern has 9 bits, got {bits}")
    return {cell: bool(bits >> i & 1) for i, cell in enumerate(CELLS)}


def obstacle_detected(occupancy: Mapping[str, bool]) -> bool:
    """Obstacle detection: at least one occupied cell."""
    check_occupancy(occupancy)
    return any(occupancy[c] for c in CELLS)
