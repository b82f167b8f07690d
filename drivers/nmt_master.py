"""The pilot's NMT master (CANopen network management): NMT commands out, HEARTBEAT and
EMCY of every node in.

Per node it keeps the NMT state from the last heartbeat, whether the power stage is
enabled, the active emergency (an EMCY with a non-zero code; an EMCY NO_ERROR clears
it) and when it was last heard. A node not heard for ``heartbeat_timeout_cycles`` SYNC
cycles is heartbeat-silent (cycles, so the same in wall and lockstep time).

The NMT state is reconciled with what the pilot commanded: a node that had reached the
commanded state and then reports another one unbidden (a drive that rebooted comes back
PRE_OPERATIONAL with its power stage off) is faulty until it is back in the commanded
state, and ``drain_restarts`` names it so that the bus sends it NMT START again (it
comes back with its drives disabled: only an operator's re-arm energises them).

It emits the events of ``drivers.events`` (``EMITS``); ``time_s`` of an event is its SYNC
cycle times the cycle period.
"""

from __future__ import annotations

from dataclasses import dataclass

import can

from drivers import events as driver_events
from drivers.codec import Codec, Frame
from drivers.lifecycle import Lifecycle
from drivers.protocol import ALL_NODES_ID, EmcyCode, NmtCommand, NmtState
from pilot.types import Event, EventSpec, EventValue, NodeHealth

EMITS = driver_events.ALL
"""The events the NMT master emits."""

_COMMANDED_STATE = {
    NmtCommand.START: NmtState.OPERATIONAL,
    NmtCommand.STOP: NmtState.STOPPED,
    NmtCommand.ENTER_PRE_OPERATIONAL: NmtState.PRE_OPERATIONAL,
}
"""The NMT state a command puts a node in (RESET_NODE: none known until it boots)."""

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
    """What the NMT master knows about one node."""

    node_id: int
    nmt_state: int | None = None
    """Raw ``nmt_state`` of the last heartbeat (an ``NmtState`` value, or unknown)."""
    drive_enabled: bool = False
    heartbeats: int = 0
    last_heard_cycle: int | None = None
    emcy_count: int = 0
    active_emcy: int | None = None
    emcy_register: int = 0
    commanded_state: NmtState | None = None
    """The state the last NMT command addressed to the node puts it in (None: none yet)."""
    left_state: str | None = None
    """Why the node is out of its commanded state unbidden, until it is back in it."""

    @property
    def fault(self) -> str | None:
        """Why the node is faulty (active EMCY, NMT FAULT, an unknown state, or out of its
        commanded state unbidden), or None."""
        if self.active_emcy is not None:
            return f"{emcy_text(self.active_emcy)} (register 0x{self.emcy_register:02X})"
        if self.nmt_state == NmtState.FAULT:
            return "NMT state FAULT"
        if self.nmt_state is not None and self.nmt_state not in NmtState._value2member_map_:
            return f"unknown NMT state {self.nmt_state}"
        return self.left_state


class NmtMaster(Lifecycle):
    """NMT commands, heartbeats and emergencies of the nodes ``node_ids`` (name -> id)."""

    def __init__(
        self,
        codec: Codec,
        *,
        node_ids: dict[str, int],
        heartbeat_timeout_cycles: int,
        cycle_period_s: float,
    ) -> None:
        super().__init__("nmt_master")
        self._codec = codec
        self._timeout_cycles = heartbeat_timeout_cycles
        self._period_s = cycle_period_s
        self.nodes: dict[str, NodeStatus] = {n: NodeStatus(i) for n, i in node_ids.items()}
        self._nmt_counter = 0
        self._first_cycle: int | None = None
        self._events: list[Event] = []
        self._silent: dict[str, bool] = {}
        self._restarts: list[str] = []

    def _emit(self, spec: EventSpec, cycle: int, message: str, **data: EventValue) -> None:
        self._events.append(spec.make(cycle * self._period_s, message, **data))

    def drain_events(self) -> list[Event]:
        """Events since the last call, oldest first."""
        events, self._events = self._events, []
        return events

    def drain_restarts(self) -> list[str]:
        """Nodes that left their commanded OPERATIONAL state unbidden since the last call,
        to be sent NMT START again."""
        restarts, self._restarts = self._restarts, []
        return restarts

    def on_heartbeat(self, frame: Frame, *, cycle: int) -> None:
        node = str(frame.node)
        status = self.nodes[node]
        state = int(frame.signals["nmt_state"])
        known = NmtState(state).name if state in NmtState._value2member_map_ else str(state)
        if state != status.nmt_state:
            spec = (
                driver_events.NODE_FAULT_STATE
                if state == NmtState.FAULT
                else driver_events.NODE_STATE
            )
            self._emit(spec, cycle, f"{node} is {known}", node=node)
        wanted = status.commanded_state
        if wanted is not None and state == wanted:
            status.left_state = None
        elif wanted is not None and status.nmt_state == wanted and status.left_state is None:
            status.left_state = f"NMT state {known} unbidden (commanded {wanted.name})"
            self._emit(
                driver_events.NODE_LEFT_STATE,
                cycle,
                f"{node} left {wanted.name} for {known} unbidden (rebooted?)",
                node=node,
            )
            if wanted is NmtState.OPERATIONAL:
                self._restarts.append(node)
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
                self._emit(driver_events.EMCY_CLEARED, cycle, f"{frame.node}: emergency cleared")
            status.active_emcy = None
        else:
            status.active_emcy = code
            self._emit(
                driver_events.EMCY,
                cycle,
                f"{frame.node}: {emcy_text(code)}",
                node=str(frame.node),
                code=code,
                info=float(frame.signals["info"]),
            )

    def note_health(self, node: str, health: NodeHealth, *, cycle: int, late: bool = False) -> None:
        """Emit ``can.node_silent`` / ``can.node_answering`` when a node's silence changes;
        ``late``: its answers arrive, after the deadline (said so in the message)."""
        silent = health is NodeHealth.SILENT
        if silent != self._silent.get(node, False):
            spec = driver_events.NODE_SILENT if silent else driver_events.NODE_ANSWERING
            text = "answering again"
            if silent:
                text = "late (its answers arrive after the deadline)" if late else "silent"
            self._emit(spec, cycle, f"{node} is {text}", node=node, late=late and silent)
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
        if command in _COMMANDED_STATE or command is NmtCommand.RESET_NODE:
            for status in self.nodes.values() if node is None else (self.nodes[node],):
                status.commanded_state = _COMMANDED_STATE.get(command)
        msg = self._codec.encode(
            "NMT", {"command": int(command), "node_id": node_id}, sequence=self._nmt_counter
        )
        self._nmt_counter = (self._nmt_counter + 1) % 16
        return msg
