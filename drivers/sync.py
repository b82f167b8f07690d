"""The SYNC producer: an extended cycle counter inside, its low 8 bits on the wire.

>>> from drivers.codec import Codec
>>> sync = SyncProducer(Codec.load(), first_cycle=255)
>>> [(k, msg.data[0]) for k, msg in (sync.next(), sync.next())]
[(255, 255), (256, 0)]
"""

from __future__ import annotations

import can

from drivers.codec import Codec
from drivers.protocol import SYNC_MODULUS


class SyncProducer:
    """Numbers the cycles. ``next()`` -> (extended counter k, the SYNC frame for k)."""

    def __init__(self, codec: Codec, *, first_cycle: int = 0) -> None:
        if first_cycle < 0:
            raise ValueError("first_cycle must be >= 0")
        self._codec = codec
        self._next = first_cycle
        self.last: int | None = None
        """The extended counter of the last SYNC produced (None before the first)."""

    def next(self) -> tuple[int, can.Message]:
        k = self._next
        self._next += 1
        self.last = k
        return k, self._codec.encode("SYNC", {}, sequence=k % SYNC_MODULUS)
