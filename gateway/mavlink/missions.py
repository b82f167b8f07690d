"""The mission protocol: upload, download, clear; the stored mission.

Upload (MISSION_COUNT -> MISSION_REQUEST_INT -> MISSION_ITEM_INT ... -> MISSION_ACK):
one upload at a time; every item is decoded as it arrives and the first bad one ends the
upload with its MISSION_ACK code (UNSUPPORTED_FRAME, UNSUPPORTED, INVALID_PARAMn,
INVALID_SEQUENCE for an item out of order, NO_SPACE for a count above the limit). The
stored mission changes only when a complete upload is accepted by the model
(``VehicleModel.load_mission``): a failed upload leaves everything as it was. A missing
item is re-requested after ``timeout_s``, at most ``max_retries`` times, then the upload
ends with MAV_MISSION_OPERATION_CANCELLED. An item arriving as MISSION_ITEM (float) is
accepted and answered in kind (MISSION_REQUEST from then on).

Download (MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT -> MISSION_ITEM_INT,
MISSION_REQUEST -> MISSION_ITEM) is stateless: any peer may read the stored mission.
Fence and rally lists are empty: their download has count 0, an upload is UNSUPPORTED.
Authentication happens before these handlers are called (``gateway.mavlink.vehicle``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import events as mavlink_events
from gateway.mavlink.frames import Frames
from gateway.mavlink.mission_codec import MissionCommand, MissionItemError, WireItem, decode
from gateway.mavlink.model import VehicleModel
from gateway.mavlink.outbox import Outbox
from gateway.mavlink.transport import Peer

_MISSION = mavlink.MAV_MISSION_TYPE_MISSION


@dataclass
class _Upload:
    peer: Peer
    count: int
    use_int: bool = True
    items: list[WireItem] = field(default_factory=list)
    commands: list[MissionCommand] = field(default_factory=list)
    requested_s: float = 0.0
    retries: int = 0


class MissionService:
    """Handles the mission messages and holds the accepted mission."""

    def __init__(
        self,
        model: VehicleModel,
        outbox: Outbox,
        *,
        max_items: int,
        timeout_s: float,
        max_retries: int,
        max_distance_m: float,
    ) -> None:
        self._model = model
        self._out = outbox
        self._max_items = max_items
        self._timeout_s = timeout_s
        self._max_retries = max_retries
        self._max_distance_m = max_distance_m
        self._upload: _Upload | None = None
        self._last_ack: tuple[Peer, int, int] | None = None  # peer, count, result
        self.items: tuple[WireItem, ...] = ()

    @property
    def uploading(self) -> bool:
        return self._upload is not None

    def handle(self, msg: Any, peer: Peer, now_s: float) -> None:
        """One mission message from ``peer`` (already addressed to us)."""
        kind = msg.get_type()
        if kind == "MISSION_COUNT":
            self._on_count(msg, peer, now_s)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._on_item(msg, peer, now_s)
        elif kind == "MISSION_REQUEST_LIST":
            count = len(self.items) if msg.mission_type == _MISSION else 0
            self._out.reply(
                mavlink.MAVLink_mission_count_message(
                    peer.system, peer.component, count, msg.mission_type
                ),
                peer,
            )
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._on_request(msg, peer, kind == "MISSION_REQUEST_INT")
        elif kind == "MISSION_CLEAR_ALL":
            self._on_clear(msg, peer)
        elif kind == "MISSION_ACK":
            upload = self._upload
            if upload is not None and upload.peer == peer and msg.mission_type == _MISSION:
                self._upload = None
                self._out.note(mavlink_events.MISSION_UPLOAD_CANCELLED, "upload cancelled")

    def tick(self, now_s: float) -> None:
        """Re-request a missing item, or give up, when the upload has waited too long."""
        upload = self._upload
        if upload is None or now_s - upload.requested_s < self._timeout_s:
            return
        if upload.retries >= self._max_retries:
            self._upload = None
            self._ack(upload.peer, mavlink.MAV_MISSION_OPERATION_CANCELLED)
            self._out.note(
                mavlink_events.MISSION_UPLOAD_TIMEOUT,
                f"mission upload timed out waiting for item {len(upload.items)}",
            )
            return
        upload.retries += 1
        self._request(upload, now_s)

    def _ack(self, peer: Peer, result: int, mission_type: int = _MISSION) -> None:
        self._out.reply(
            mavlink.MAVLink_mission_ack_message(peer.system, peer.component, result, mission_type),
            peer,
        )

    def _request(self, upload: _Upload, now_s: float) -> None:
        seq = len(upload.items)
        factory = (
            mavlink.MAVLink_mission_request_int_message
            if upload.use_int
            else mavlink.MAVLink_mission_request_message
        )
        self._out.reply(
            factory(upload.peer.system, upload.peer.component, seq, _MISSION), upload.peer
        )
        upload.requested_s = now_s

    def _on_count(self, msg: Any, peer: Peer, now_s: float) -> None:
        if msg.mission_type != _MISSION:
            self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        if self._upload is not None and self._upload.peer != peer:
            self._ack(peer, mavlink.MAV_MISSION_DENIED)
            self._out.note(mavlink_events.MISSION_UPLOAD_BUSY, "another upload in progress")
            return
        self._upload = None
        self._last_ack = None
        if msg.count > self._max_items:
            self._ack(peer, mavlink.MAV_MISSION_NO_SPACE)
            self._out.note(
                mavlink_events.MISSION_REJECTED,
                f"mission of {msg.count} items: at most {self._max_items}",
            )
            return
        upload = _Upload(peer=peer, count=int(msg.count))
        if upload.count == 0:
            self._commit(upload)
            return
        self._upload = upload
        self._request(upload, now_s)

    def _on_item(self, msg: Any, peer: Peer, now_s: float) -> None:
        upload = self._upload
        if msg.mission_type != _MISSION:
            self._ack(peer, mavlink.MAV_MISSION_UNSUPPORTED, msg.mission_type)
            return
        if upload is None:
            last = self._last_ack
            if last is not None and last[0] == peer and msg.seq == last[1] - 1:
                self._ack(peer, last[2])  # our final ACK was lost: say it again
            else:
                self._ack(peer, mavlink.MAV_MISSION_ERROR)
            return
        if upload.peer != peer:
            self._ack(peer, mavlink.MAV_MISSION_DENIED)
            return
        expected = len(upload.items)
        if msg.seq == expected - 1:
            self._request(upload, now_s)  # a duplicate: our request crossed it
            return
        if msg.seq != expected:
            self._fail(
                upload,
                mavlink.MAV_MISSION_INVALID_SEQUENCE,
                f"got item {msg.seq}, expected {expected}",
            )
            return
        upload.use_int = msg.get_type() == "MISSION_ITEM_INT"
        try:
            item = WireItem.from_message(msg)
            command = self.decode(item, msg.seq)
        except MissionItemError as exc:
            self._fail(upload, exc.code, f"item {msg.seq}: {exc}")
            return
        upload.items.append(item)
        upload.commands.append(command)
        upload.retries = 0
        if len(upload.items) == upload.count:
            self._upload = None
            self._commit(upload)
        else:
            self._request(upload, now_s)

    def decode(self, item: WireItem, seq: int) -> MissionCommand:
        """Item ``seq`` in the rover's frames now (``MissionItemError`` if it cannot be)."""
        snap = self._model.snapshot()
        return decode(
            item,
            seq=seq,
            max_distance_m=self._max_distance_m,
            frames=Frames(snap.origin),
            home_xy=(snap.home.x_m, snap.home.y_m),
        )

    def reload(self) -> None:
        """Decode the stored items again (the origin or home moved) and load them, the
        current item kept; a mission that no longer decodes is cleared, with a
        STATUSTEXT saying why."""
        if not self.items:
            return
        current = self._model.snapshot().status.mission_index
        try:
            commands = [self.decode(item, seq) for seq, item in enumerate(self.items)]
        except MissionItemError as exc:
            self.items = ()
            self._model.load_mission(())
            self._out.note(mavlink_events.MISSION_REJECTED, f"mission cleared: {exc}")
            return
        outcome = self._model.load_mission(commands)
        if not outcome.accepted:
            self._out.note(mavlink_events.MISSION_REJECTED, f"mission kept: {outcome.reason}")
        elif current is not None and 0 <= current < len(self.items):
            self._model.set_current_index(current)

    def _fail(self, upload: _Upload, code: int, reason: str) -> None:
        self._upload = None
        self._ack(upload.peer, code)
        self._out.note(mavlink_events.MISSION_REJECTED, f"mission rejected: {reason}")

    def _commit(self, upload: _Upload) -> None:
        outcome = self._model.load_mission(tuple(upload.commands))
        if outcome.accepted:
            self.items = tuple(upload.items)
            result = mavlink.MAV_MISSION_ACCEPTED
            self._out.note(mavlink_events.MISSION_LOADED, f"mission of {upload.count} items loaded")
        else:
            result = mavlink.MAV_MISSION_ERROR
            self._out.note(mavlink_events.MISSION_REJECTED, f"mission refused: {outcome.reason}")
        self._last_ack = (upload.peer, upload.count, result)
        self._ack(upload.peer, result)

    def _on_request(self, msg: Any, peer: Peer, as_int: bool) -> None:
        if msg.mission_type != _MISSION or not 0 <= msg.seq < len(self.items):
            self._ack(peer, mavlink.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)
            return
        item = self.items[msg.seq]
        current = int(msg.seq == (self._model.snapshot().status.mission_index or 0))
        head = (peer.system, peer.component, msg.seq, item.frame, item.command, current)
        params = (item.param1, item.param2, item.param3, item.param4)
        if as_int:
            reply = mavlink.MAVLink_mission_item_int_message(
                *head, item.autocontinue, *params, item.x, item.y, item.z, _MISSION
            )
        else:
            x, y = item.float_xy()
            reply = mavlink.MAVLink_mission_item_message(
                *head, item.autocontinue, *params, x, y, item.z, _MISSION
            )
        self._out.reply(reply, peer)

    def _on_clear(self, msg: Any, peer: Peer) -> None:
        if msg.mission_type not in (_MISSION, mavlink.MAV_MISSION_TYPE_ALL):
            self._ack(peer, mavlink.MAV_MISSION_ACCEPTED, msg.mission_type)  # nothing stored
            return
        self._upload = None
        self._commit(_Upload(peer=peer, count=0))
