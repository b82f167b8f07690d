"""What every emulated node does the same way: NMT, heartbeat, E2E checks, its outbox.

More: ``docs/plant.md`` (vcan_sim.plant.ecus.node).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping

import can

from drivers.codec import Codec, Frame, Rejection, SignalValue
from drivers.protocol import (
    ALL_NODES_ID,
    NODE_IDS,
    PILOT_NODE,
    EmcyCode,
    NmtCommand,
    NmtState,
    emcy_name,
    heartbeat_name,
)
from drivers.sequence import SequenceChecker
from vcan_sim.plant.ecus.nmt import HeartbeatTimer, NmtStateMachine

HEARTBEAT_PERIOD_S = 0.2
"""DESIGN §4: heartbeat at 5 Hz (the DBC's GenMsgCycleTime 200 ms)."""

NMT_MESSAGE = "NMT"

REFUSED_IN_STATE = "refused_in_state"
"""Rejection counter: a good command the node's NMT state does not accept."""
REFUSED_NMT = "refused_nmt"
"""Rejection counter: an NMT command the current state refuses."""

# EMCY error register bits (DBC comment of error_register).
REG_GENERIC = 0x01
REG_CURRENT = 0x02
REG_VOLTAGE = 0x04
REG_TEMPERATURE = 0x08
REG_COMMUNICATION = 0x10
REG_MANUFACTURER = 0x80


class EcuNode:
    """Base of the emulated nodes. Subclasses override the ``_`` hooks."""

    has_drive = False
    """Whether ENABLE_DRIVES / DISABLE_DRIVES mean anything to this node."""

    def __init__(self, name: str, codec: Codec) -> None:
        self.name = name
        self.node_id = NODE_IDS[name]
        self._codec = codec
        self.nmt = NmtStateMachine()
        self._heartbeat = HeartbeatTimer(period_s=HEARTBEAT_PERIOD_S)
        self._sequences = SequenceChecker()
        self._tx_counters: Counter[str] = Counter()
        self._outbox: list[can.Message] = []
        self._command_names: frozenset[str] = frozenset()
        self._emcy_name = emcy_name(name)
        self._heartbeat_name = heartbeat_name(name)
        self.rejected: Counter[str] = Counter()
        """Frames for this node that it did not act on, by reason (codec reasons too)."""
        self.accepted = 0
        """Good frames for this node that it acted on (NMT and commands)."""
        self.received = 0
        """Frames handed to this node; each is accepted, rejected (one reason) or ignored."""
        self.ignored = 0
        """Good frames not for this node: another node's, or NMT addressed elsewhere."""
        self.dead = False
        """Fault injection: the node's transceiver is dead (hears and sends nothing)."""
        self.active_emcy = EmcyCode.NO_ERROR
        """The fault code last raised and not yet cleared."""

    # ------------------------------------------------------------------ public protocol

    def power_on(self, now_s: float) -> None:
        """Boot: send the boot-up heartbeat (state BOOT) and enter PRE_OPERATIONAL."""
        self._boot(now_s)

    def receive(self, result: Frame | Rejection, *, now_s: float) -> None:
        """A frame the plant received (already decoded), at sim time ``now_s``."""
        if self.dead:
            return  # its transceiver hears nothing
        self.received += 1
        if isinstance(result, Rejection):
            if self._concerns_id(result.frame_id):
                self.rejected[result.reason.value] += 1
            else:
                self.ignored += 1
            return
        if result.name != NMT_MESSAGE and result.name not in self._command_names:
            self.ignored += 1
            return
        if not self._sequences.check(result.frame_id, result.sequence):
            self.rejected["repeated_counter"] += 1
            return
        if result.name == NMT_MESSAGE:
            self._on_nmt(result, now_s)
        elif not self.nmt.accepts_commands:
            self.rejected[REFUSED_IN_STATE] += 1
        else:
            self.accepted += 1
            self._on_command(result, now_s)

    def actuate(self, dt_s: float) -> None:
        """Set the actuators for the coming physics period of ``dt_s``."""

    def after_step(self, now_s: float, dt_s: float) -> None:
        """Sample the physics after a step of ``dt_s`` ending at ``now_s``; timers."""
        self._after_step(now_s, dt_s)
        if self._heartbeat.due(now_s):
            self._send_heartbeat(now_s)

    def answer_sync(self, sync_counter: int, now_s: float) -> None:
        """Queue the status frames answering SYNC ``sync_counter`` (8-bit or extended)."""
        if self.nmt.answers_sync:
            self._answer_sync(sync_counter, now_s)

    def take_outbox(self) -> list[can.Message]:
        """The frames queued since the last call, in order; empties the outbox.

        A dead node's frames are lost (its transceiver is off), not delayed.
        """
        out, self._outbox = self._outbox, []
        return [] if self.dead else out

    def outcomes(self) -> dict[str, int]:
        """Every frame received, by outcome: ``accepted``, ``not_for_node`` or the reason
        it was rejected (they add up to ``received``)."""
        return {"accepted": self.accepted, "not_for_node": self.ignored, **self.rejected}

    @property
    def reported_state(self) -> NmtState:
        """What the heartbeat says: FAULT while a fault is latched, else the NMT state."""
        return NmtState.FAULT if self._fault_latched() else self.nmt.state

    # ------------------------------------------------------------------ helpers for kinds

    def _send(self, name: str, values: Mapping[str, SignalValue], *, now_s: float) -> None:
        """Queue event frame ``name`` with the next value of its 4-bit counter."""
        sequence = self._tx_counters[name]
        self._tx_counters[name] = (sequence + 1) % 16
        self._outbox.append(self._codec.encode(name, values, sequence=sequence, timestamp_s=now_s))

    def _send_answer(
        self, name: str, values: Mapping[str, SignalValue], *, sync_counter: int, now_s: float
    ) -> None:
        """Queue status frame ``name`` echoing ``sync_counter``."""
        self._outbox.append(
            self._codec.encode(name, values, sequence=sync_counter, timestamp_s=now_s)
        )

    def _send_emcy(self, code: EmcyCode, *, register: int, info: float, now_s: float) -> None:
        """Raise (or, with NO_ERROR, clear) an emergency and tell the pilot once."""
        self.active_emcy = code
        self._send(
            self._emcy_name,
            {
                "error_code": int(code),
                "error_register": register,
                "info": max(-327.68, min(327.67, info)),
            },
            now_s=now_s,
        )

    def _send_heartbeat(self, now_s: float) -> None:
        self._send(
            self._heartbeat_name,
            {
                "nmt_state": int(self.reported_state),
                "drive_enabled": int(self.has_drive and self.nmt.drive_enabled),
            },
            now_s=now_s,
        )

    def _concerns_id(self, frame_id: int) -> bool:
        """True for ids this node listens to: NMT, SYNC and its own commands."""
        info = self._codec.info_by_id(frame_id)
        if info is None or info.sender != PILOT_NODE:
            return False
        return info.node is None or info.node == self.name

    def _boot(self, now_s: float) -> None:
        self._sequences.forget()
        self._reset_application()
        self._send_heartbeat(now_s)  # the boot-up message: state BOOT
        self.nmt.boot_complete()
        self._heartbeat.restart(now_s)

    def _on_nmt(self, frame: Frame, now_s: float) -> None:
        addressed = int(frame.signals["node_id"])
        if addressed not in (ALL_NODES_ID, self.node_id):
            self.ignored += 1
            return
        try:
            command = NmtCommand(int(frame.signals["command"]))
        except ValueError:
            self.rejected[REFUSED_NMT] += 1
            return
        if command is NmtCommand.RESET_NODE:
            self.accepted += 1
            self.nmt.handle(command)
            self._boot(now_s)
            return
        was_enabled = self.nmt.drive_enabled
        if command in (NmtCommand.ENABLE_DRIVES, NmtCommand.DISABLE_DRIVES):
            if not self.has_drive and addressed == ALL_NODES_ID:
                self.ignored += 1  # a broadcast to the drives; this node has none
                return
            if not (self.has_drive and self._drive_command_allowed(command)):
                self.rejected[REFUSED_NMT] += 1
                return
        if not self.nmt.handle(command):
            self.rejected[REFUSED_NMT] += 1
            return
        self.accepted += 1
        if self.nmt.drive_enabled != was_enabled or command is NmtCommand.ENABLE_DRIVES:
            self._on_drive_power(enabled=self.nmt.drive_enabled, now_s=now_s)

    # ------------------------------------------------------------------ hooks

    def _reset_application(self) -> None:
        """Power-up or RESET_NODE: clear the application state (faults, targets)."""

    def _fault_latched(self) -> bool:
        return False

    def _drive_command_allowed(self, command: NmtCommand) -> bool:
        """Whether an ENABLE/DISABLE is accepted now (e.g. no enable while too hot)."""
        return True

    def _on_drive_power(self, *, enabled: bool, now_s: float) -> None:
        """The power stage was switched (or re-enabled) by NMT."""

    def _on_command(self, frame: Frame, now_s: float) -> None:
        """A valid command for this node, in OPERATIONAL."""

    def _after_step(self, now_s: float, dt_s: float) -> None:
        """Sample the physics and run the node's own timers."""

    def _answer_sync(self, sync_counter: int, now_s: float) -> None:
        """Queue this node's status frames for one SYNC."""
