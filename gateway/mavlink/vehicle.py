"""``MavlinkVehicle``: the rover as a MAVLink 2 vehicle on one UDP socket.

The service loop drives it: ``poll(now_s)`` reads what has arrived (non-blocking),
answers it, re-sends timed-out mission requests, sends the streams that are due and the
pending STATUSTEXTs, and persists the signing state when due. There is no thread.
``now_s`` is the runtime's monotonic clock; signing timestamps use ``wall_clock_s``.

Receive path, per packet: parse (``gateway.mavlink.datagrams``: garbage, bad CRC and
truncated packets are counted and dropped) -> ignore our own echoes -> signature check
(``gateway.mavlink.signing``) -> ignore messages addressed to another system or
component (counted) -> a message that
could move the rover without a good signature (when signing is on) is refused: COMMAND_ACK
DENIED, MISSION_ACK DENIED, PARAM_VALUE unchanged, and a STATUSTEXT to the sender and to
the operators -> under the ``required`` policy any other unsigned message is dropped ->
the handlers (missions, params, commands). Nothing raised in a handler escapes ``poll``:
it is logged, counted, and the packet is dropped.

Identity: HEARTBEAT type MAV_TYPE_GROUND_ROVER, autopilot MAV_AUTOPILOT_GENERIC, custom
modes numbered as ArduPilot Rover's (HOLD 4, AUTO 10, GUIDED 15), which is what
pymavlink's and MAVProxy's mode tables use for a ground rover.
"""

from __future__ import annotations

import collections
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import events as mavlink_events
from gateway.mavlink import streams
from gateway.mavlink.commands import READ_ONLY_COMMANDS, CommandService
from gateway.mavlink.datagrams import parse_datagram
from gateway.mavlink.missions import MissionService
from gateway.mavlink.model import VehicleModel
from gateway.mavlink.params import ParamService, param_name
from gateway.mavlink.settings import LinkSettings
from gateway.mavlink.signing import Signing, SigningError, SigningPolicy, Verdict, load_key
from gateway.mavlink.statustext import Text, TextQueue
from gateway.mavlink.transport import Address, Peer, UdpAddress, UdpLink
from pilot.types import Event, EventSpec

log = logging.getLogger(__name__)

_GUARDED_TYPES = frozenset(
    {
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT",
        "SET_MODE",
        "SET_POSITION_TARGET_LOCAL_NED",
        "SET_POSITION_TARGET_GLOBAL_INT",
        "SET_GPS_GLOBAL_ORIGIN",
        "PARAM_SET",
    }
)
_MISSION_TYPES = frozenset(
    {
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_REQUEST_LIST",
        "MISSION_REQUEST",
        "MISSION_REQUEST_INT",
        "MISSION_CLEAR_ALL",
        "MISSION_ACK",
    }
)
_PARAM_TYPES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})
_COMMAND_TYPES = frozenset(
    {
        "COMMAND_LONG",
        "COMMAND_INT",
        "SET_MODE",
        "SET_POSITION_TARGET_LOCAL_NED",
        "SET_POSITION_TARGET_GLOBAL_INT",
        "SET_GPS_GLOBAL_ORIGIN",
        "MISSION_SET_CURRENT",
    }
)
_NOTE_REPEAT_S = 1.0
_URGENT_SAVE_GAP_S = 1.0


@dataclass
class LinkStats:
    """Counters of the endpoint, for telemetry and tests."""

    datagrams: int = 0
    received: int = 0
    sent: int = 0
    bad_packets: int = 0
    unknown_messages: int = 0
    not_for_us: int = 0
    unsigned: int = 0
    bad_signature: int = 0
    replayed: int = 0
    refused_unauthenticated: int = 0
    dropped_unauthenticated: int = 0
    handler_errors: int = 0
    encode_errors: int = 0
    statustext_dropped: int = 0
    notes_suppressed: int = 0


class _Sink:
    """The encoder's file: keeps the bytes of the message just encoded."""

    def __init__(self) -> None:
        self.data = b""

    def write(self, data: bytes | bytearray) -> None:
        self.data = bytes(data)


class MavlinkVehicle:
    """The MAVLink vehicle endpoint over a ``VehicleModel`` (see the module docstring)."""

    def __init__(
        self,
        model: VehicleModel,
        settings: LinkSettings,
        *,
        wall_clock_s: Callable[[], float] = time.time,
    ) -> None:
        self._model = model
        self._settings = settings
        self._policy = settings.signing
        self._signing: Signing | None = None
        if self._policy is not SigningPolicy.OFF:
            if settings.key_file is None or settings.state_file is None:
                raise SigningError(
                    f"signing is {self._policy.value!r}: a key file and a state file are needed"
                )
            self._signing = Signing(
                load_key(settings.key_file),
                state_path=settings.state_file,
                link_id=settings.link_id,
                wall_clock_s=wall_clock_s,
            )
        self._schedule = streams.StreamSchedule(
            settings.stream_rates_hz, min_interval_s=settings.min_interval_s
        )
        self._sink = _Sink()
        self._encoder = mavlink.MAVLink(self._sink, settings.system_id, settings.component_id)
        if self._signing is not None:
            self._signing.attach(self._encoder)
        self.stats = LinkStats()
        self._texts = TextQueue(
            capacity=settings.statustext_queue, per_poll=settings.statustext_per_poll
        )
        self._events: collections.deque[Event] = collections.deque(maxlen=256)
        self._note_times: dict[tuple[str, str], float] = {}
        self._now_s: float | None = None
        self._boot_s: float | None = None
        self._save_due_s: float | None = None
        self._geo_sent: tuple[object, object] | None = None
        self._last_save_s = float("-inf")
        self._closed = False
        self.missions = MissionService(
            model,
            self,
            max_items=settings.mission_max_items,
            timeout_s=settings.mission_timeout_s,
            max_retries=settings.mission_max_retries,
            max_distance_m=settings.max_distance_m,
        )
        self.params = ParamService(model, self)
        self._commands = CommandService(
            model,
            self,
            schedule=self._schedule,
            mission_count=lambda: len(self.missions.items),
            send_now=self._send_stream_now,
            max_distance_m=settings.max_distance_m,
        )
        self._link = UdpLink(
            UdpAddress.parse(settings.address), peer_timeout_s=settings.peer_timeout_s
        )

    # -- the interface to the runtime -------------------------------------------------

    @property
    def local_address(self) -> Address:
        """The bound UDP address (useful with port 0)."""
        return self._link.local_address

    @property
    def signing_timestamp(self) -> int | None:
        """The current signing timestamp (10 µs ticks since 2015), None when off."""
        return None if self._signing is None else self._signing.timestamp

    def fileno(self) -> int:
        """The socket, for a runtime that waits with select/poll between cycles."""
        return self._link.fileno()

    def poll(self, now_s: float) -> None:
        """Process everything that arrived and send what is due; never blocks."""
        if self._closed:
            raise RuntimeError("MavlinkVehicle.poll after close")
        self._now_s = now_s
        if self._boot_s is None:
            self._boot_s = now_s
            self._save_due_s = now_s + self._settings.state_save_interval_s
        if self._signing is not None:
            self._signing.advance()
        budget_end_s = time.perf_counter() + self._settings.receive_budget_s
        for _ in range(self._settings.max_datagrams_per_poll):
            datagram = self._link.receive()
            if datagram is None:
                break
            self._on_datagram(*datagram, now_s)
            if time.perf_counter() > budget_end_s:
                break
        self.missions.tick(now_s)
        self._link.expire(now_s)
        self._geo_changes()
        self._send_streams(now_s)
        self._flush_texts()
        self._save_if_due(now_s)

    def report_event(self, event: Event) -> None:
        """Send a pilot event to the operators as a STATUSTEXT (from the next poll)."""
        self._queue_text(Text(event.severity, f"{event.kind}: {event.message}", None))

    def report_item_reached(self, index: int) -> None:
        """Tell the ground stations that mission item ``index`` was reached."""
        self.broadcast(mavlink.MAVLink_mission_item_reached_message(index))

    def drain_events(self) -> list[Event]:
        """The endpoint's own events since the last call (``gateway.mavlink.events``)."""
        events = list(self._events)
        self._events.clear()
        return events

    def close(self) -> None:
        """Persist the signing state and close the socket (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._signing is not None:
                self._signing.advance()
                self._signing.save()
        finally:
            self._link.close()

    def __enter__(self) -> MavlinkVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- Outbox (used by the protocol handlers) ---------------------------------------

    def reply(self, msg: Any, peer: Peer) -> None:
        self._send(msg, [peer.address])

    def broadcast(self, msg: Any) -> None:
        self._send(msg, self._link.destinations())

    def note(self, spec: EventSpec, text: str, *, also_to: Peer | None = None) -> None:
        if spec not in mavlink_events.ALL:
            raise ValueError(f"not an event of the MAVLink endpoint: {spec.kind!r}")
        kind = spec.kind
        now_s = self._now_s or 0.0
        last = self._note_times.get((kind, text))
        if last is not None and now_s - last < _NOTE_REPEAT_S:
            self.stats.notes_suppressed += 1
            return
        self._note_times[(kind, text)] = now_s
        if len(self._note_times) > 256:
            self._note_times = {k: t for k, t in self._note_times.items() if now_s - t < 1.0}
        self._events.append(spec.make(now_s, text))
        self._queue_text(Text(spec.severity, text, also_to.address if also_to else None))

    # -- receive path -----------------------------------------------------------------

    def _on_datagram(self, data: bytes, sender: Address, now_s: float) -> None:
        self.stats.datagrams += 1
        parsed = parse_datagram(data)
        self.stats.bad_packets += parsed.bad
        for msg in parsed.messages:
            kind = msg.get_type()
            if kind.startswith("UNKNOWN_"):
                self.stats.unknown_messages += 1
            else:
                self.stats.received += 1
                try:
                    self._on_message(msg, kind, sender, now_s)
                except Exception:
                    self.stats.handler_errors += 1
                    log.exception("MAVLink %s from %s: handler failed", kind, sender)
                    self.note(mavlink_events.HANDLER_ERROR, f"{kind}: internal error")

    def _on_message(self, msg: Any, kind: str, sender: Address, now_s: float) -> None:
        settings = self._settings
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if src == (settings.system_id, settings.component_id):
            return
        verdict = Verdict.GOOD
        if self._signing is not None:
            verdict = self._signing.check(msg.get_msgbuf(), *src)
            self._count(verdict)
        if not self._addressed_to_us(msg):
            self.stats.not_for_us += 1
            return
        trusted = self._policy is SigningPolicy.OFF or verdict is Verdict.GOOD
        peer = Peer(src[0], src[1], sender)
        if trusted or self._policy is SigningPolicy.UNSIGNED_TELEMETRY:
            self._link.remember(sender, now_s)
        guarded = kind in _GUARDED_TYPES or (
            kind in ("COMMAND_LONG", "COMMAND_INT") and msg.command not in READ_ONLY_COMMANDS
        )
        if not trusted:
            if guarded:
                self._refuse(msg, kind, peer, verdict)
                return
            if self._policy is SigningPolicy.REQUIRED:
                self.stats.dropped_unauthenticated += 1
                return
        if kind in _MISSION_TYPES:
            self.missions.handle(msg, peer, now_s)
        elif kind in _PARAM_TYPES:
            self.params.handle(msg, peer)
        elif kind in _COMMAND_TYPES:
            self._commands.handle(msg, peer)
        if guarded and self._signing is not None:
            self._save_soon(now_s)

    def _count(self, verdict: Verdict) -> None:
        if verdict is Verdict.UNSIGNED:
            self.stats.unsigned += 1
        elif verdict is Verdict.BAD_SIGNATURE:
            self.stats.bad_signature += 1
        elif verdict is Verdict.REPLAYED:
            self.stats.replayed += 1

    def _addressed_to_us(self, msg: Any) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self._settings.system_id) and component in (
            0,
            self._settings.component_id,
        )

    def _refuse(self, msg: Any, kind: str, peer: Peer, verdict: Verdict) -> None:
        self.stats.refused_unauthenticated += 1
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._commands.ack(peer, int(msg.command), mavlink.MAV_RESULT_DENIED)
        elif kind in ("MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_CLEAR_ALL"):
            ack = mavlink.MAVLink_mission_ack_message(
                peer.system, peer.component, mavlink.MAV_MISSION_DENIED, msg.mission_type
            )
            self.reply(ack, peer)
        elif kind == "PARAM_SET":
            self.params.echo(param_name(msg.param_id), peer)
        what = f"{kind} {msg.command}" if kind in ("COMMAND_LONG", "COMMAND_INT") else kind
        self.note(
            mavlink_events.AUTH_REFUSED,
            f"{what} from {peer.system}/{peer.component} refused: {verdict.value}",
            also_to=peer,
        )

    # -- send path --------------------------------------------------------------------

    def _send(self, msg: Any, destinations: list[Address]) -> None:
        if not destinations:
            return
        try:
            self._encoder.send(msg)
        except Exception:
            self.stats.encode_errors += 1
            log.exception("MAVLink %s: cannot encode", msg.get_type())
            return
        for address in destinations:
            self._link.send(self._sink.data, address)
        self.stats.sent += 1

    def _link_status(self, now_s: float) -> streams.LinkStatus:
        boot_s = self._boot_s if self._boot_s is not None else now_s
        return streams.LinkStatus(
            time_boot_ms=int((now_s - boot_s) * 1000) % 2**32,
            mission_count=len(self.missions.items),
            comm_errors=self.stats.bad_packets + self.stats.bad_signature,
        )

    def _build(self, msg_id: int, tel: Any, now_s: float) -> Any:
        try:
            return streams.build(msg_id, tel, self._link_status(now_s))
        except (ValueError, OverflowError, TypeError):
            self.stats.encode_errors += 1
            log.exception("MAVLink stream %d: bad telemetry", msg_id)
            return None

    def _send_streams(self, now_s: float) -> None:
        due = self._schedule.due(now_s)
        destinations = self._link.destinations()
        if not due or not destinations:
            return
        snap = self._model.snapshot()
        for msg_id in due:
            msg = self._build(msg_id, snap, now_s)
            if msg is not None:
                self._send(msg, destinations)

    def _send_stream_now(self, msg_id: int, peer: Peer | None) -> bool:
        """Send streamed message ``msg_id`` now; False when it is not one, or the
        snapshot cannot give it."""
        if not self._schedule.is_stream(msg_id):
            return False
        now_s = self._now_s or 0.0
        msg = self._build(msg_id, self._model.snapshot(), now_s)
        if msg is None:
            return False
        self._send(msg, [peer.address] if peer else self._link.destinations())
        return True

    def _geo_changes(self) -> None:
        """HOME_POSITION and GPS_GLOBAL_ORIGIN to every ground station when either
        changed (the first poll included), and the mission decoded again in the new
        frame (its global and RTL items move with them)."""
        snap = self._model.snapshot()
        geo = (snap.origin, snap.home)
        if geo == self._geo_sent:
            return
        first = self._geo_sent is None
        self._geo_sent = geo
        if not first:
            self.missions.reload()
        self._send_stream_now(mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, None)
        self._send_stream_now(mavlink.MAVLINK_MSG_ID_HOME_POSITION, None)

    def _queue_text(self, text: Text) -> None:
        if not self._texts.push(text):
            self.stats.statustext_dropped += 1

    def _flush_texts(self) -> None:
        for item in self._texts.take():
            destinations = self._link.destinations()
            if item.also_to is not None and item.also_to not in destinations:
                destinations.append(item.also_to)
            for msg in self._texts.messages(item):
                self._send(msg, destinations)

    # -- signing state ----------------------------------------------------------------

    def _save_soon(self, now_s: float) -> None:
        soon = max(now_s, self._last_save_s + _URGENT_SAVE_GAP_S)
        self._save_due_s = soon if self._save_due_s is None else min(self._save_due_s, soon)

    def _save_if_due(self, now_s: float) -> None:
        if self._signing is None or self._save_due_s is None or now_s < self._save_due_s:
            return
        self._save_due_s = now_s + self._settings.state_save_interval_s
        self._last_save_s = now_s
        try:
            self._signing.save()
        except SigningError as exc:
            self.note(mavlink_events.SIGNING_STATE_ERROR, str(exc))
