"""The ground station: pymavlink's ``mavutil`` on loopback UDP, as an operator's script.

More: ``docs/harness.md`` (vcan_sim.harness.ground_station).
"""

from __future__ import annotations

import os
import select
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.mission_codec import WireItem, encode
from pilot.commands import PlannerCommand

GCS_SYSTEM = 255
GCS_COMPONENT = mavlink.MAV_COMP_ID_MISSIONPLANNER
VEHICLE = (1, 1)
AUTO_MODE = 10
"""ArduPilot Rover's custom mode number for AUTO (``docs/mavlink.md``, Identity and modes)."""
HEARTBEAT_PERIOD_S = 1.0
SELECT_S = 0.01
INBOX_LIMIT = 4096
"""Messages kept for ``wait``; the oldest go first."""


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
    """A STATUSTEXT as received, with the clock time it arrived at."""

    time_s: float
    severity: int
    text: str


class GroundStation:
    """A mavutil ``udpout`` link to the vehicle at ``host``:``port`` (module docstring).

    ``key`` None sends unsigned. Call inside ``mavlink2_common()``.
    """

    def __init__(
        self,
        port: int,
        *,
        host: str = "127.0.0.1",
        key: bytes | None = None,
        system: int = GCS_SYSTEM,
        component: int = GCS_COMPONENT,
        link_id: int = 1,
        advance: Callable[[], object] | None = None,
        clock: Callable[[], float] = time.monotonic,
        heartbeat_period_s: float | None = HEARTBEAT_PERIOD_S,
    ) -> None:
        self._advance = advance if advance is not None else self._wait_for_data
        self.clock = clock
        self._heartbeat_period_s = heartbeat_period_s
        self.conn: Any = mavutil.mavlink_connection(
            f"udpout:{host}:{port}",
            source_system=system,
            source_component=component,
            dialect="common",
        )
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True, link_id=link_id)
        self.mav: Any = self.conn.mav
        self.inbox: list[Any] = []
        self.latest: dict[str, Any] = {}
        self.texts: list[StatusText] = []
        self.reached: list[int] = []
        self.received = 0
        """Messages of the common dialect received (each must be signed)."""
        self.signed = 0
        self.unknown = 0
        """Messages this common-dialect station cannot decode (their signature unchecked)."""
        self._last_heartbeat_s = float("-inf")

    def close(self) -> None:
        self.conn.close()

    def _wait_for_data(self) -> None:
        select.select([self.conn.port.fileno()], [], [], SELECT_S)

    # -- the link ----------------------------------------------------------------------

    def send(self, msg: Any) -> None:
        self.mav.send(msg)

    def packed(self, msg: Any) -> bytes:
        """The bytes ``send(msg)`` would put on the wire (signed if signing is set up)."""
        data = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def send_raw(self, data: bytes) -> None:
        self.conn.write(data)

    def send_heartbeat(self) -> None:
        self._last_heartbeat_s = self.clock()
        self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def collect(self) -> None:
        """Take what has arrived (never waits); send our heartbeat when one is due."""
        while (msg := self.conn.recv_msg()) is not None:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                continue
            if kind.startswith("UNKNOWN_"):  # not in common (the standard modes' messages)
                self.unknown += 1
                self.inbox.append(msg)
                continue
            self.received += 1
            self.signed += bool(getattr(msg, "_signed", False))
            self.latest[kind] = msg
            if kind == "STATUSTEXT":
                self.texts.append(StatusText(self.clock(), int(msg.severity), str(msg.text)))
            elif kind == "MISSION_ITEM_REACHED":
                self.reached.append(int(msg.seq))
            self.inbox.append(msg)
        del self.inbox[:-INBOX_LIMIT]
        period_s = self._heartbeat_period_s
        if period_s is not None and self.clock() - self._last_heartbeat_s >= period_s:
            self.send_heartbeat()

    def step(self) -> None:
        """One round: ``advance``, then collect."""
        self._advance()
        self.collect()

    def wait(
        self, kind: str, where: Callable[[Any], bool] = lambda _m: True, *, timeout_s: float = 5.0
    ) -> Any:
        """The first message of type ``kind`` matching ``where`` (removed from the inbox),
        stepping for up to ``timeout_s`` of clock time."""
        deadline_s = self.clock() + timeout_s
        while True:
            for i, msg in enumerate(self.inbox):
                if msg.get_type() == kind and where(msg):
                    return self.inbox.pop(i)
            if self.clock() > deadline_s:
                raise GroundStationError(
                    f"no {kind} from the vehicle within {timeout_s:g} s{self._last_text()}"
                )
            self.step()

    def wait_until(self, condition: Callable[[], bool], *, timeout_s: float = 5.0) -> None:
        """Step until ``condition()`` holds, for up to ``timeout_s`` of clock time."""
        deadline_s = self.clock() + timeout_s
        while not condition():
            if self.clock() > deadline_s:
                raise GroundStationError(f"condition not met within {timeout_s:g} s")
            self.step()

    def run_for(self, duration_s: float, *, timeout_s: float = 60.0) -> None:
        """Step until ``duration_s`` of clock time has passed."""
        end_s = self.clock() + duration_s
        self.wait_until(lambda: self.clock() >= end_s - 1e-9, timeout_s=timeout_s)

    # -- the flight --------------------------------------------------------------------

    def hello(self, *, timeout_s: float = 5.0) -> Any:
        """Make ourselves known (a heartbeat) and wait for the vehicle's."""
        self.send_heartbeat()
        return self.wait("HEARTBEAT", lambda m: m.type != mavlink.MAV_TYPE_GCS, timeout_s=timeout_s)

    def command(
        self,
        command: int,
        *params: float,
        confirmation: int = 0,
        target: tuple[int, int] = VEHICLE,
        timeout_s: float = 5.0,
    ) -> Any:
        """COMMAND_LONG to ``target`` (system, component), then its COMMAND_ACK (whatever
        its result)."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.mav.command_long_send(*target, command, confirmation, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout_s=timeout_s)

    def command_accepted(self, command: int, *params: float, timeout_s: float = 5.0) -> None:
        """COMMAND_LONG; an ACK but ACCEPTED is an error."""
        ack = self.command(command, *params, timeout_s=timeout_s)
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            name = mavlink.enums["MAV_CMD"][command].name
            result = mavlink.enums["MAV_RESULT"][ack.result].name
            raise GroundStationError(f"{name} refused: {result}{self._last_text()}")

    def upload(
        self, items: Sequence[WireItem], *, as_int: bool = True, timeout_s: float = 10.0
    ) -> Any:
        """Upload a mission as a ground station does; returns the vehicle's MISSION_ACK."""
        self.mav.mission_count_send(*VEHICLE, len(items), mavlink.MAV_MISSION_TYPE_MISSION)
        deadline_s = self.clock() + timeout_s
        while self.clock() <= deadline_s:
            for i, msg in enumerate(self.inbox):
                kind = msg.get_type()
                if kind == "MISSION_ACK":
                    return self.inbox.pop(i)
                if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and msg.seq < len(items):
                    del self.inbox[i]
                    self.send(mission_item_message(items[msg.seq], msg.seq, as_int=as_int))
                    break
            else:
                self.step()
        raise GroundStationError(f"mission upload did not finish within {timeout_s:g} s")

    def download(self, *, as_int: bool = True, timeout_s: float = 10.0) -> list[Any]:
        """The vehicle's stored mission: MISSION_REQUEST_LIST, then MISSION_REQUEST_INT (or
        MISSION_REQUEST) for each item; the MISSION_ITEM_INT (MISSION_ITEM) messages."""
        self.mav.mission_request_list_send(*VEHICLE, mavlink.MAV_MISSION_TYPE_MISSION)
        count = self.wait("MISSION_COUNT", timeout_s=timeout_s).count
        kind = "MISSION_ITEM_INT" if as_int else "MISSION_ITEM"
        items = []
        for seq in range(count):
            if as_int:
                self.mav.mission_request_int_send(*VEHICLE, seq, mavlink.MAV_MISSION_TYPE_MISSION)
            else:
                self.mav.mission_request_send(*VEHICLE, seq, mavlink.MAV_MISSION_TYPE_MISSION)
            items.append(self.wait(kind, seq_is(seq), timeout_s=timeout_s))
        self.mav.mission_ack_send(
            *VEHICLE, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION
        )
        return items

    def fly(self, mission: Sequence[PlannerCommand], *, speed_m_s: float) -> None:
        """Upload, set the speed, AUTO, arm: the rover drives when this returns."""
        self.hello()
        ack = self.upload([encode(command) for command in mission])
        if ack.type != mavlink.MAV_MISSION_ACCEPTED:
            result = mavlink.enums["MAV_MISSION_RESULT"][ack.type].name
            raise GroundStationError(f"mission refused: {result}{self._last_text()}")
        self.command_accepted(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, speed_m_s, -1)
        self.command_accepted(
            mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_MODE
        )
        self.command_accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def disarm(self) -> None:
        self.command_accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)

    def _last_text(self) -> str:
        return f" ({self.texts[-1].text})" if self.texts else ""


def seq_is(seq: int) -> Callable[[Any], bool]:
    """A ``wait`` condition: the message's ``seq`` is ``seq``."""
    return lambda msg: bool(msg.seq == seq)


def mission_item_message(item: WireItem, seq: int, *, as_int: bool = True) -> Any:
    """MISSION_ITEM_INT (or MISSION_ITEM, float x and y) ``seq`` of an upload."""
    head = (*VEHICLE, seq, item.frame, item.command, int(seq == 0), item.autocontinue)
    params = (item.param1, item.param2, item.param3, item.param4)
    if as_int:
        return mavlink.MAVLink_mission_item_int_message(
            *head, *params, item.x, item.y, item.z, mavlink.MAV_MISSION_TYPE_MISSION
        )
    x, y = item.float_xy()
    return mavlink.MAVLink_mission_item_message(
        *head, *params, x, y, item.z, mavlink.MAV_MISSION_TYPE_MISSION
    )


def waypoints(*xy: tuple[float, float]) -> list[WireItem]:
    """MOVE_TO items (world x, y) as a ground station writes LOCAL_NED waypoints (north =
    x, east = -y, metres * 1e4; params 0: no hold, the pilot's acceptance radius)."""
    return [
        WireItem(mavlink.MAV_FRAME_LOCAL_NED, 16, 0, 0, 0, 0, round(x * 1e4), round(-y * 1e4), 0)
        for x, y in xy
    ]


__all__ = [
    "AUTO_MODE",
    "GCS_COMPONENT",
    "GCS_SYSTEM",
    "GroundStation",
    "GroundStationError",
    "StatusText",
    "mavlink2_common",
    "mission_item_message",
    "seq_is",
    "waypoints",
]
