"""Per-id sequence check: a repeated counter or SYNC echo is a stuck or duplicated frame.

AUTOSAR E2E profile 1 style, reduced to what the protocol needs: a frame whose sequence
(4-bit counter or 8-bit SYNC echo) equals that of the last accepted frame of the same id
is rejected; any other value is accepted (lost frames show up elsewhere: as missing SYNC
answers or a silent heartbeat). The first frame of an id is always accepted.

>>> checker = SequenceChecker()
>>> checker.check(0x701, 3), checker.check(0x701, 3), checker.check(0x701, 4)
(True, False, True)
"""

from __future__ import annotations


class SequenceChecker:
    """Remembers the last accepted sequence of each CAN id."""

    def __init__(self) -> None:
        self._last: dict[int, int] = {}

    def check(self, frame_id: int, sequence: int) -> bool:
        """True (and remembered) unless ``sequence`` repeats the last one of ``frame_id``."""
        if self._last.get(frame_id) == sequence:
            return False
        self._last[frame_id] = sequence
        return True

    def forget(self, frame_id: int | None = None) -> None:
        """Drop what is remembered (of one id, or of all): e.g. after a node reset."""
        if frame_id is None:
            self._last.clear()
        else:
            self._last.pop(frame_id, None)
