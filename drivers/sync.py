"""The SYNC producer: an extended cycle counter inside, its wire counter in the frame.

The wire counter follows a ``SyncCounter``: rocky7's runs 0..255 (``k mod 256``); the
CiA 301 counter of a CiA 402 rover runs 1..240 (``k mod 240 + 1``, object 0x1019 = 240).

>>> from drivers.codec import Codec
>>> sync = SyncProducer(Codec.load(), first_cycle=255)
>>> [(k, msg.data[0]) for k, msg in (sync.next(), sync.next())]
[(255, 255), (256, 0)]
>>> CIA301_SYNC.wire(0), CIA301_SYNC.wire(239), CIA301_SYNC.wire(240)
(1, 240, 1)
"""

from __future__ import annotations

from dataclasses import dataclass

import can

from drivers.codec import Codec
from drivers.protocol import SYNC_MODULUS


@dataclass(frozen=True, slots=True)
class SyncCounter:
    """How the extended cycle counter k appears on the wire: ``first + k mod modulus``."""

    modulus: int = SYNC_MODULUS
    first: int = 0

    def wire(self, cycle: int) -> int:
        return self.first + cycle % self.modulus

    def cycle_of_first(self, wire: int) -> int:
        """The extended counter of the first SYNC heard, from its wire counter."""
        return wire - self.first

    def step(self, previous_wire: int, wire: int) -> int:
        """How many cycles from the SYNC with ``previous_wire`` to the one with ``wire``."""
        return (wire - previous_wire) % self.modulus


ROCKY7_SYNC = SyncCounter()
CIA301_SYNC = SyncCounter(modulus=240, first=1)


class SyncProducer:
    """Numbers the cycles. ``next()`` -> (extended counter k, the SYNC frame for k)."""

    def __init__(
        self, codec: Codec, *, first_cycle: int = 0, counter: SyncCounter = ROCKY7_SYNC
    ) -> None:
        if first_cycle < 0:
            raise ValueError("first_cycle must be >= 0")
        self._codec = codec
        self._next = first_cycle
        self.counter = counter
        self.last: int | None = None
        """The extended counter of the last SYNC produced (None before the first)."""

    def next(self) -> tuple[int, can.Message]:
        k = self._next
        self._next += 1
        self.last = k
        return k, self._codec.encode("SYNC", {}, sequence=self.counter.wire(k))
