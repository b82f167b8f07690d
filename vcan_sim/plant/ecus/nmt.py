"""The network-management state machine every emulated node runs, as data.

More: ``docs/plant.md`` (vcan_sim.plant.ecus.nmt).
"""

from __future__ import annotations

from collections.abc import Mapping

from drivers.protocol import NmtCommand, NmtState

BOOT_COMPLETE = "boot_complete"
"""The internal event that ends BOOT at the node's first tick."""

Event = NmtCommand | str

TRANSITIONS: Mapping[NmtState, Mapping[Event, NmtState]] = {
    NmtState.BOOT: {BOOT_COMPLETE: NmtState.PRE_OPERATIONAL},
    NmtState.PRE_OPERATIONAL: {
        NmtCommand.START: NmtState.OPERATIONAL,
        NmtCommand.STOP: NmtState.STOPPED,
        NmtCommand.ENTER_PRE_OPERATIONAL: NmtState.PRE_OPERATIONAL,
        NmtCommand.RESET_NODE: NmtState.BOOT,
    },
    NmtState.OPERATIONAL: {
        NmtCommand.START: NmtState.OPERATIONAL,
        NmtCommand.STOP: NmtState.STOPPED,
        NmtCommand.ENTER_PRE_OPERATIONAL: NmtState.PRE_OPERATIONAL,
        NmtCommand.RESET_NODE: NmtState.BOOT,
    },
    NmtState.STOPPED: {
        NmtCommand.START: NmtState.OPERATIONAL,
        NmtCommand.STOP: NmtState.STOPPED,
        NmtCommand.ENTER_PRE_OPERATIONAL: NmtState.PRE_OPERATIONAL,
        NmtCommand.RESET_NODE: NmtState.BOOT,
    },
}

DRIVE_COMMANDS = frozenset({NmtCommand.ENABLE_DRIVES, NmtCommand.DISABLE_DRIVES})
"""Commands that switch the power stage instead of the state (accepted in OPERATIONAL)."""


def _validate(table: Mapping[NmtState, Mapping[Event, NmtState]]) -> None:
    reached = {NmtState.BOOT}
    frontier = [NmtState.BOOT]
    while frontier:
        for target in table.get(frontier.pop(), {}).values():
            if target not in table:
                raise ValueError(f"NMT transition to {target.name}, which has no row")
            if target not in reached:
                reached.add(target)
                frontier.append(target)
    unreachable = set(table) - reached
    if unreachable:
        raise ValueError(f"NMT states unreachable from BOOT: {sorted(s.name for s in unreachable)}")


_validate(TRANSITIONS)


def diagram() -> str:
    """The transition table as Graphviz dot text."""
    lines = ["digraph nmt {"]
    for source, row in TRANSITIONS.items():
        for event, target in row.items():
            label = event.name if isinstance(event, NmtCommand) else event
            lines.append(f'  {source.name} -> {target.name} [label="{label}"];')
    lines.append("}")
    return "\n".join(lines)


class NmtStateMachine:
    """One node's NMT state and drive power, driven by events from the table above."""

    def __init__(self) -> None:
        self.state = NmtState.BOOT
        self.drive_enabled = False

    def boot_complete(self) -> bool:
        """Leave BOOT (the node's first tick after power-up or reset); True if it did."""
        return self._apply(BOOT_COMPLETE)

    def handle(self, command: NmtCommand) -> bool:
        """Apply an NMT command; False when the current state refuses it."""
        if command in DRIVE_COMMANDS:
            if self.state is not NmtState.OPERATIONAL:
                return False
            self.drive_enabled = command is NmtCommand.ENABLE_DRIVES
            return True
        return self._apply(command)

    def _apply(self, event: Event) -> bool:
        target = TRANSITIONS[self.state].get(event)
        if target is None:
            return False
        self.state = target
        if target is not NmtState.OPERATIONAL:
            self.drive_enabled = False
        return True

    @property
    def answers_sync(self) -> bool:
        """Status frames are sent in PRE_OPERATIONAL and OPERATIONAL."""
        return self.state in (NmtState.PRE_OPERATIONAL, NmtState.OPERATIONAL)

    @property
    def accepts_commands(self) -> bool:
        """Motion commands are acted on only in OPERATIONAL."""
        return self.state is NmtState.OPERATIONAL


class HeartbeatTimer:
    """Fires every ``period_s`` of the node's clock (5 Hz: 0.2 s), on a fixed grid."""

    def __init__(self, *, period_s: float) -> None:
        if period_s <= 0:
            raise ValueError("period_s must be positive")
        self.period_s = period_s
        self._next_s: float | None = None

    def restart(self, now_s: float) -> None:
        """The next beat is due one period after ``now_s`` (after a boot-up heartbeat)."""
        self._next_s = now_s + self.period_s

    def due(self, now_s: float) -> bool:
        """True (once) when a beat is due at ``now_s``; late beats are not repeated."""
        if self._next_s is None:
            self._next_s = now_s
        if now_s + 1e-9 < self._next_s:
            return False
        while self._next_s <= now_s + 1e-9:
            self._next_s += self.period_s
        return True
