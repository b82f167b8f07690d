"""Node monitor: HEARTBEAT and EMCY of every node in, NMT commands out.

Per node it keeps the NMT state from the last heartbeat, whether the power stage is
enabled, the active emergency (an EMCY with a non-zero code; an EMCY NO_ERROR clears
it) and when it was last heard. A node not heard for ``heartbeat_timeout_cycles`` SYNC
cycles is heartbeat-silent (cycles, so the same in wall and lockstep time).

It emits ``pilot.types.Event`` records, declared in ``EMITS``; ``time_s`` of an event is
its SYNC cycle times the cycle period.
"""

from __future__ import annotations

from dataclasses import dataclass

import can

from drivers.codec import Codec, Frame
from drivers.lifecycle import Lifecycle
from drivers.protocol import ALL_NODES_ID, EmcyCode, NmtCommand, NmtState
from pilot.types import Event, NodeHealth, Severity

EMITS: dict[str, Severity] = {
    "can_emcy": Severity.ERROR,
    "can_emcy_cleared": Severity.NOTICE,
    "can_node_state": Severity.INFO,
    "can_node_fault_state": Severity.ERROR,
    "can_node_silent": Severity.WARNING,
    "can_node_answering": Severity.INFO,
}
"""Event kinds this monitor emits, with their severity."""

_SAFE_NMT = frozenset(
    {
        NmtCommand.START,
        NmtCommand.STOP,
        NmtCommand.DISABLE_DRIVES,
        NmtCommand.ENTER_PRE_OPERATIONAL,
        NmtCommand.RESET_NODE,
    }
)


def emcy_text(code: int) -> str:
    """The value-table name of an EMCY code, or its hex for a code the DBC lacks."""
    try:
        return EmcyCode(code).name
    except ValueError:
        return f"EMCY_0x{code:04X}"


@dataclass(slots=True)
class NodeStatus:
    """What the monitor knows about one node."""

    node_id: int
    nmt_state: int | None = None
    """Raw ``nmt_state`` of the last heartbeat (an ``NmtState`` value, or unknown)."""
    drive_enabled: bool = False
    heartbeats: int = 0
    last_heard_cycle: int | None = None
    emcy_count: int = 0
    active_emcy: int | None = None
    emcy_register: int = 0

    @property
    def fault(self) -> str | None:
        """Why the node is faulty (active EMCY, NMT FAULT or an unknown state), or None."""
        if self.active_emcy is not None:
            return f"{emcy_text(self.active_emcy)} (register 0x{self.emcy_register:02X})"
        if self.nmt_state == NmtState.FAULT:
            return "NMT state FAULT"
        if self.nmt_state is not None and self.nmt_state not in NmtState._value2member_map_:
            return f"unknown NMT state {self.nmt_state}"
        return None


class NodeMonitor(Lifecycle):
    """Heartbeats, emergencies and NMT for the nodes ``node_ids`` (name -> id)."""

    def __init__(
        self,
        codec: Codec,
        *,
        node_ids: dict[str, int],
        heartbeat_timeout_cycles: int,
        cycle_period_s: float,
    ) -> None:
        super().__init__("node_monitor")
        self._codec = codec
        self._timeout_cycles = heartbeat_timeout_cycles
        self._period_s = cycle_period_s
        self.nodes: dict[str, NodeStatus] = {n: NodeStatus(i) for n, i in node_ids.items()}
        self._nmt_counter = 0
        self._first_cycle: int | None = None
        self._events: list[Event] = []
        self._silent: dict[str, bool] = {}

    def _emit(self, kind: str, cycle: int, message: str, **data: float | int | str | bool) -> None:
        self._events.append(Event(kind, EMITS[kind], cycle * self._period_s, message, dict(data)))

    def drain_events(self) -> list[Event]:
        """Events since the last call, oldest first."""
        events, self._events = self._events, []
        return events

    def on_heartbeat(self, frame: Frame, *, cycle: int) -> None:
        status = self.nodes[str(frame.node)]
        state = int(frame.signals["nmt_state"])
        if state != status.nmt_state:
            known = NmtState(state).name if state in NmtState._value2member_map_ else str(state)
            kind = "can_node_fault_state" if state == NmtState.FAULT else "can_node_state"
            self._emit(kind, cycle, f"{frame.node} is {known}", node=str(frame.node))
        status.nmt_state = state
        status.drive_enabled = bool(frame.signals["drive_enabled"])
        status.heartbeats += 1
        status.last_heard_cycle = cycle

    def on_emcy(self, frame: Frame, *, cycle: int) -> None:
        status = self.nodes[str(frame.node)]
        code = int(frame.signals["error_code"])
        status.emcy_count += 1
        status.emcy_register = int(frame.signals["error_register"])
        status.last_heard_cycle = cycle
        if code == EmcyCode.NO_ERROR:
            if status.active_emcy is not None:
                self._emit("can_emcy_cleared", cycle, f"{frame.node}: emergency cleared")
            status.active_emcy = None
        else:
            status.active_emcy = code
            self._emit(
                "can_emcy",
                cycle,
                f"{frame.node}: {emcy_text(code)}",
                node=str(frame.node),
                code=code,
                info=float(frame.signals["info"]),
            )

    def note_health(self, node: str, health: NodeHealth, *, cycle: int) -> None:
        """Emit ``can_node_silent`` / ``can_node_answering`` when a node's silence changes."""
        silent = health is NodeHealth.SILENT
        if silent != self._silent.get(node, False):
            kind = "can_node_silent" if silent else "can_node_answering"
            text = "silent" if silent else "answering again"
            self._emit(kind, cycle, f"{node} is {text}", node=node)
        self._silent[node] = silent

    def heartbeat_silent(self, node: str, *, cycle: int) -> bool:
        """True when ``node`` has not been heard for the heartbeat timeout (in cycles)."""
        if self._first_cycle is None:
            self._first_cycle = cycle
        last = self.nodes[node].last_heard_cycle
        since = cycle - (last if last is not None else self._first_cycle)
        return since >= self._timeout_cycles

    def nmt_command(self, command: NmtCommand, *, node: str | None = None) -> can.Message:
        """An NMT frame for ``node`` (None: every node).

        ENABLE_DRIVES energises the drives: it needs ACTIVE (else ``NotActiveError``);
        the other commands are safe and need INACTIVE or ACTIVE.
        """
        if command in _SAFE_NMT:
            self.require_configured(f"NMT {command.name}")
        else:
            self.require_active(f"NMT {command.name}")
        node_id = ALL_NODES_ID if node is None else self.nodes[node].node_id
        msg = self._codec.encode(
            "NMT", {"command": int(command), "node_id": node_id}, sequence=self._nmt_counter
        )
        self._nmt_counter = (self._nmt_counter + 1) % 16
        return msg
