"""The demo's ground station: a pymavlink script on loopback UDP, signed, as an operator's.

It speaks MAVLink 2 (common dialect) through ``mavutil`` with signing set up from the
same freshly generated key the vehicle reads from its key file, so every message it
sends carries a good signature and pymavlink checks the vehicle's signatures on what it
receives. It flies a mission the stock way (``docs/mavlink.md``): MISSION_COUNT /
MISSION_REQUEST_INT / MISSION_ITEM_INT / MISSION_ACK, DO_CHANGE_SPEED, DO_SET_MODE AUTO,
COMPONENT_ARM_DISARM, then watches for MISSION_ITEM_REACHED and STATUSTEXT.

The vehicle only acts when the service cycles and, in lockstep, sim time only moves when
it does; so every wait here runs cycles (``cycle``) and its timeout is in sim seconds
(``clock``). A ground station sends its own HEARTBEAT once a (sim) second.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.mission_codec import WireItem, encode
from pilot.commands import PlannerCommand

GCS_SYSTEM = 255
GCS_COMPONENT = mavlink.MAV_COMP_ID_MISSIONPLANNER
GCS_LINK_ID = 1
VEHICLE = (1, 1)
AUTO_MODE = 10
"""ArduPilot Rover's custom mode number for AUTO (``docs/mavlink.md``, Identity and modes)."""
HEARTBEAT_PERIOD_S = 1.0
_KEPT = frozenset(
    {
        "COMMAND_ACK",
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST",
        "MISSION_ACK",
        "MISSION_COUNT",
        "MISSION_ITEM_INT",
        "MISSION_ITEM_REACHED",
        "STATUSTEXT",
        "HEARTBEAT",
    }
)
"""Message types a wait may look for; streamed ones only update ``latest``."""


class GroundStationError(RuntimeError):
    """The vehicle refused a step of the flight, or did not answer in time."""


@contextmanager
def mavlink2_common() -> Iterator[None]:
    """mavutil speaking MAVLink 2 / common, restoring its process-wide choice after."""
    saved_env = os.environ.get("MAVLINK20")
    saved_dialect = mavutil.current_dialect
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect("common")
    try:
        yield
    finally:
        if saved_env is None:
            os.environ.pop("MAVLINK20", None)
        else:
            os.environ["MAVLINK20"] = saved_env
        mavutil.set_dialect(saved_dialect)


@dataclass(frozen=True, slots=True)
class StatusText:
    """A STATUSTEXT as received, with the sim time it arrived at."""

    sim_time_s: float
    severity: int
    text: str


class GroundStation:
    """A signed mavutil ``udpout`` link to the vehicle at 127.0.0.1:``port``.

    ``cycle`` runs one service cycle (the vehicle polls its socket there); ``clock``
    returns the sim time in seconds. Call inside ``mavlink2_common()``.
    """

    def __init__(
        self,
        port: int,
        *,
        key: bytes,
        cycle: Callable[[], object],
        clock: Callable[[], float],
    ) -> None:
        self._cycle = cycle
        self._clock = clock
        self.conn: Any = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}",
            source_system=GCS_SYSTEM,
            source_component=GCS_COMPONENT,
            dialect="common",
        )
        self.conn.setup_signing(key, sign_outgoing=True, link_id=GCS_LINK_ID)
        self.mav: Any = self.conn.mav
        self.inbox: list[Any] = []
        self.latest: dict[str, Any] = {}
        self.texts: list[StatusText] = []
        self.received = 0
        self.signed = 0
        self.reached: list[int] = []
        self._last_heartbeat_s = float("-inf")

    def close(self) -> None:
        self.conn.close()

    # -- the link ----------------------------------------------------------------------

    def collect(self) -> None:
        """Take what has arrived (never waits); send our heartbeat when one is due."""
        while (msg := self.conn.recv_msg()) is not None:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                continue
            self.received += 1
            self.signed += bool(getattr(msg, "_signed", False))
            self.latest[kind] = msg
            if kind == "STATUSTEXT":
                self.texts.append(StatusText(self._clock(), int(msg.severity), str(msg.text)))
            elif kind == "MISSION_ITEM_REACHED":
                self.reached.append(int(msg.seq))
            if kind in _KEPT:
                self.inbox.append(msg)
        del self.inbox[:-256]
        now_s = self._clock()
        if now_s - self._last_heartbeat_s >= HEARTBEAT_PERIOD_S:
            self._last_heartbeat_s = now_s
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def step(self) -> None:
        """One service cycle, then collect."""
        self._cycle()
        self.collect()

    def wait(
        self, kind: str, where: Callable[[Any], bool] = lambda _m: True, *, timeout_s: float
    ) -> Any:
        """The first message of type ``kind`` matching ``where`` (removed from the inbox),
        running cycles for up to ``timeout_s`` of sim time."""
        deadline_s = self._clock() + timeout_s
        while True:
            for i, msg in enumerate(self.inbox):
                if msg.get_type() == kind and where(msg):
                    return self.inbox.pop(i)
            if self._clock() > deadline_s:
                raise GroundStationError(f"no {kind} from the vehicle within {timeout_s:g} s")
            self.step()

    # -- the flight --------------------------------------------------------------------

    def hello(self, *, timeout_s: float = 5.0) -> Any:
        """Make ourselves known (a heartbeat) and wait for the vehicle's."""
        self.collect()
        return self.wait("HEARTBEAT", timeout_s=timeout_s)

    def command(self, command: int, *params: float, timeout_s: float = 5.0) -> None:
        """COMMAND_LONG, then its COMMAND_ACK; anything but ACCEPTED is an error."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.mav.command_long_send(*VEHICLE, command, 0, *p)
        ack = self.wait("COMMAND_ACK", lambda m: m.command == command, timeout_s=timeout_s)
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            name = mavlink.enums["MAV_CMD"][command].name
            result = mavlink.enums["MAV_RESULT"][ack.result].name
            raise GroundStationError(f"{name} refused: {result}{self._last_text()}")

    def upload(self, mission: tuple[PlannerCommand, ...], *, timeout_s: float = 10.0) -> None:
        """Upload the mission (MISSION_ITEM_INT, LOCAL_NED); an ACK but ACCEPTED is an error."""
        items = [encode(command) for command in mission]
        self.mav.mission_count_send(*VEHICLE, len(items), mavlink.MAV_MISSION_TYPE_MISSION)
        deadline_s = self._clock() + timeout_s
        while self._clock() <= deadline_s:
            for i, msg in enumerate(self.inbox):
                kind = msg.get_type()
                if kind == "MISSION_ACK":
                    del self.inbox[i]
                    if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                        result = mavlink.enums["MAV_MISSION_RESULT"][msg.type].name
                        raise GroundStationError(f"mission refused: {result}{self._last_text()}")
                    return
                if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and msg.seq < len(items):
                    del self.inbox[i]
                    self.mav.send(_item_message(items[msg.seq], msg.seq))
                    break
            else:
                self.step()
        raise GroundStationError(f"mission upload did not finish within {timeout_s:g} s")

    def download(self, *, timeout_s: float = 10.0) -> list[WireItem]:
        """The vehicle's stored mission (MISSION_REQUEST_LIST, then MISSION_REQUEST_INT for
        each item), as MISSION_ITEM_INT fields."""
        self.mav.mission_request_list_send(*VEHICLE, mavlink.MAV_MISSION_TYPE_MISSION)
        count = self.wait("MISSION_COUNT", timeout_s=timeout_s).count
        items: list[WireItem] = []
        for seq in range(count):
            self.mav.mission_request_int_send(*VEHICLE, seq, mavlink.MAV_MISSION_TYPE_MISSION)
            msg = self.wait("MISSION_ITEM_INT", _seq_is(seq), timeout_s=timeout_s)
            items.append(WireItem.from_message(msg))
        self.mav.mission_ack_send(
            *VEHICLE, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION
        )
        return items

    def fly(self, mission: tuple[PlannerCommand, ...], *, speed_m_s: float) -> None:
        """Upload, set the speed, AUTO, arm: the rover drives when this returns."""
        self.hello()
        self.upload(mission)
        self.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, speed_m_s, -1)
        self.command(
            mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_MODE
        )
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def disarm(self) -> None:
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)

    def _last_text(self) -> str:
        return f" ({self.texts[-1].text})" if self.texts else ""


def _seq_is(seq: int) -> Callable[[Any], bool]:
    return lambda msg: bool(msg.seq == seq)


def _item_message(item: WireItem, seq: int) -> Any:
    return mavlink.MAVLink_mission_item_int_message(
        *VEHICLE,
        seq,
        item.frame,
        item.command,
        int(seq == 0),
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x,
        item.y,
        item.z,
        mavlink.MAV_MISSION_TYPE_MISSION,
    )


__all__ = ["GroundStation", "GroundStationError", "StatusText", "mavlink2_common"]
