"""The receive path of one side of the bus: decode, sequence check, count.

Every received ``can.Message`` goes through ``ReceivePath.process`` exactly once and ends
as one of: an accepted ``Frame``; a counted ``Rejection``; or ``None`` for a frame this
side ignores (one of its own ids, heard back on ``udp_multicast``). Nothing raises.
"""

from __future__ import annotations

from collections.abc import Iterable

import can

from drivers.bus_stats import BusStats
from drivers.codec import Codec, Frame, Rejection, RejectReason
from drivers.sequence import SequenceChecker


class ReceivePath:
    """``process(msg)`` -> ``Frame | Rejection | None``, all of it counted in ``stats``."""

    def __init__(self, codec: Codec, *, stats: BusStats, ignore_ids: Iterable[int] = ()) -> None:
        self.codec = codec
        self.stats = stats
        self.sequences = SequenceChecker()
        self._ignore_ids = frozenset(ignore_ids)

    def process(self, msg: can.Message, *, now_s: float) -> Frame | Rejection | None:
        stats = self.stats
        stats.record_rx(msg, now_s=now_s)
        if msg.arbitration_id in self._ignore_ids and not msg.is_extended_id:
            stats.record_ignored()
            return None
        result = self.codec.decode(msg)
        if isinstance(result, Frame) and not self.sequences.check(result.frame_id, result.sequence):
            result = Rejection(
                RejectReason.REPEATED_COUNTER,
                result.frame_id,
                result.name,
                f"sequence {result.sequence} repeated",
                result.timestamp_s,
            )
        if isinstance(result, Rejection):
            stats.record_rejection(result)
        else:
            stats.record_accepted()
        return result
