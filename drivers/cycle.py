"""Assembling "all the answers to SYNC k", with missing and late answers per node.

For cycle k the expected answers are every node's per-SYNC frames (WHEEL_STATUS,
STEER_STATUS, IMU_RATE, IMU_TILT) plus the WHEEL_DIAG frames when k is a diagnostics
cycle. An answer whose SYNC echo is k (mod 256) belongs to the cycle; one with any other
echo answers an older SYNC: it is *late*, counted and not used. An expected answer that
has not arrived when the cycle is finished is *missing*. A node is *answered* in a cycle
when all its per-SYNC frames arrived; ``stale_cycles`` counts the cycles since it last
was (0: fresh this cycle), and is what ``RoverBus`` calls silent past a threshold.

>>> asm = CycleAssembler(per_sync={0x181: "WD_LF"}, diagnostics={0x281: "WD_LF"})
>>> asm.begin(1); asm.offer(0x181, "WD_LF", echo=1), asm.complete
(True, True)
>>> sorted(asm.finish())
['WD_LF']
>>> asm.begin(2); asm.offer(0x181, "WD_LF", echo=1)
False
>>> asm.finish(), asm.counters["WD_LF"].late_answers, asm.counters["WD_LF"].stale_cycles
(frozenset(), 1, 1)
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from drivers.protocol import SYNC_MODULUS, diag_due


@dataclass(slots=True)
class NodeCycleCounters:
    """Per-node answer accounting since start."""

    answered_cycles: int = 0
    missing_answers: int = 0
    """Expected frames that had not arrived when their cycle was finished."""
    late_answers: int = 0
    """Frames that arrived answering an older SYNC."""
    stale_cycles: int = 0
    """Cycles since the node last answered completely (0 = answered this cycle)."""
    late_while_stale: int = 0
    """Late frames since the node last answered completely: a stale node with some is
    *late* (answering after the deadline), one without is *silent*."""


class CycleAssembler:
    """Tracks which answers to the current SYNC have arrived."""

    def __init__(self, *, per_sync: Mapping[int, str], diagnostics: Mapping[int, str]) -> None:
        self._per_sync = dict(per_sync)
        self._diagnostics = dict(diagnostics)
        nodes = sorted(set(self._per_sync.values()) | set(self._diagnostics.values()))
        self.counters: dict[str, NodeCycleCounters] = {n: NodeCycleCounters() for n in nodes}
        self._primary_by_node: dict[str, frozenset[int]] = {
            n: frozenset(i for i, owner in self._per_sync.items() if owner == n) for n in nodes
        }
        self.cycle: int | None = None
        self._echo = -1
        self._expected: dict[int, str] = {}
        self._remaining: set[int] = set()

    def begin(self, cycle: int, *, echo: int | None = None) -> None:
        """Start cycle ``cycle`` (the extended SYNC counter just sent; ``echo``: its wire
        counter, by default ``cycle mod 256``)."""
        self.cycle = cycle
        self._echo = cycle % SYNC_MODULUS if echo is None else echo
        self._expected = (
            {**self._per_sync, **self._diagnostics} if diag_due(cycle) else self._per_sync
        )
        self._remaining = set(self._expected)

    def offer(self, frame_id: int, node: str, *, echo: int) -> bool:
        """An accepted answer frame arrived: True if it answers this cycle's SYNC."""
        if echo != self._echo:
            self.counters[node].late_answers += 1
            self.counters[node].late_while_stale += 1
            return False
        self._remaining.discard(frame_id)
        return True

    @property
    def complete(self) -> bool:
        """Every expected answer of the cycle has arrived."""
        return not self._remaining

    def finish(self) -> frozenset[str]:
        """Close the cycle: count what is missing; return the nodes that answered."""
        counters = self.counters
        remaining = self._remaining
        for frame_id in remaining:
            counters[self._expected[frame_id]].missing_answers += 1
        answered = []
        for node, primary in self._primary_by_node.items():
            node_counters = counters[node]
            if primary.isdisjoint(remaining):
                node_counters.answered_cycles += 1
                node_counters.stale_cycles = 0
                node_counters.late_while_stale = 0
                answered.append(node)
            else:
                node_counters.stale_cycles += 1
        self._remaining = set()
        return frozenset(answered)
