"""A real pymavlink ground station against the real endpoint, over UDP on 127.0.0.1.

The ground station is pymavlink's ``mavutil`` connection (MAVLink 2, common dialect), as
a pymavlink script would use it. The vehicle side is ``MavlinkVehicle`` over
``InMemoryVehicle`` (``vcan_sim/harness/memory_vehicle.py``): a ``VehicleModel`` without a
pilot behind it that honours the model contract; these tests exercise the MAVLink
surface, not the piloting. Every wait is for a condition, with a timeout; the endpoint
is polled by the test's own loop (no thread), on the wall clock or on a simulated one.

This module also holds the helpers the other ``test_mavlink_*`` contract tests import.
"""

from __future__ import annotations

import dataclasses
import select
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import AddressError, LinkSettings, MavlinkVehicle, SigningPolicy
from gateway.mavlink.mission_codec import WireItem
from pilot.commands import MoveTo
from vcan_sim.harness.ground_station import mavlink2_common
from vcan_sim.harness.memory_vehicle import InMemoryVehicle

GCS_SYSTEM = 255
GCS_COMPONENT = mavlink.MAV_COMP_ID_MISSIONPLANNER


class SimClock:
    """A clock for ``poll`` that moves only when the ground station waits."""

    def __init__(self, start_s: float = 1000.0, step_s: float = 0.01) -> None:
        self.now_s = start_s
        self.step_s = step_s

    def __call__(self) -> float:
        self.now_s += self.step_s
        return self.now_s


class GroundStation:
    """A mavutil ``udpout`` connection to the vehicle, and a loop that polls both."""

    def __init__(
        self,
        vehicle: MavlinkVehicle,
        *,
        key: bytes | None = None,
        system: int = GCS_SYSTEM,
        component: int = GCS_COMPONENT,
        clock: Callable[[], float] = time.monotonic,
        link_id: int = 1,
    ) -> None:
        host, port = vehicle.local_address
        self.vehicle = vehicle
        self.clock = clock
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
        self.received = 0

    def close(self) -> None:
        self.conn.close()

    def send(self, msg: Any) -> None:
        self.mav.send(msg)

    def packed(self, msg: Any) -> bytes:
        """The bytes ``send(msg)`` would put on the wire (signed if signing is set up)."""
        data = bytes(msg.pack(self.mav))
        self.mav.seq = (self.mav.seq + 1) % 256
        return data

    def send_raw(self, data: bytes) -> None:
        self.conn.write(data)

    def collect(self) -> None:
        """Move what has arrived into ``inbox`` (without polling the vehicle)."""
        while (msg := self.conn.recv_msg()) is not None:
            if msg.get_type() != "BAD_DATA":
                self.inbox.append(msg)
                self.received += 1

    def pump(self) -> None:
        """One round: poll the vehicle, collect what arrived, wait briefly for more."""
        self.vehicle.poll(self.clock())
        self.collect()
        select.select([self.vehicle.fileno(), self.conn.port.fileno()], [], [], 0.005)

    def collect_all_sent(self, *, timeout_s: float = 5.0) -> None:
        """Collect until everything the vehicle has sent so far has arrived."""
        deadline = time.monotonic() + timeout_s
        while self.received < self.vehicle.stats.sent:
            if time.monotonic() > deadline:
                raise AssertionError(f"{self.vehicle.stats.sent - self.received} messages lost")
            select.select([self.conn.port.fileno()], [], [], 0.01)
            self.collect()

    def wait(
        self,
        kind: str,
        where: Callable[[Any], bool] = lambda _m: True,
        *,
        timeout_s: float = 5.0,
    ) -> Any:
        """The first collected message of type ``kind`` matching ``where`` (removed)."""
        deadline = time.monotonic() + timeout_s
        while True:
            for i, msg in enumerate(self.inbox):
                if msg.get_type() == kind and where(msg):
                    return self.inbox.pop(i)
            if time.monotonic() > deadline:
                seen = sorted({m.get_type() for m in self.inbox})
                raise AssertionError(f"no {kind} within {timeout_s} s; inbox holds {seen}")
            self.pump()

    def wait_until(self, condition: Callable[[], bool], *, timeout_s: float = 5.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError("condition not met in time")
            self.pump()

    def hello(self) -> Any:
        """Send a GCS heartbeat (so the vehicle knows us) and wait for the vehicle's."""
        self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        return self.wait("HEARTBEAT")

    def command(self, command: int, *params: float, target: tuple[int, int] = (1, 1)) -> Any:
        """Send a COMMAND_LONG and return its COMMAND_ACK."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.mav.command_long_send(*target, command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command)

    def upload(self, items: list[WireItem], *, as_int: bool = True, timeout_s: float = 10.0) -> Any:
        """Upload a mission as a ground station does; returns the vehicle's MISSION_ACK."""
        self.mav.mission_count_send(1, 1, len(items), mavlink.MAV_MISSION_TYPE_MISSION)
        deadline = time.monotonic() + timeout_s
        while True:
            for i, msg in enumerate(self.inbox):
                kind = msg.get_type()
                if kind == "MISSION_ACK":
                    return self.inbox.pop(i)
                if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                    del self.inbox[i]
                    self.send(item_message(items[msg.seq], msg.seq, as_int=as_int))
                    break
            else:
                if time.monotonic() > deadline:
                    raise AssertionError("mission upload did not finish")
                self.pump()

    def download(self, *, as_int: bool = True) -> list[Any]:
        self.mav.mission_request_list_send(1, 1, mavlink.MAV_MISSION_TYPE_MISSION)
        count = self.wait("MISSION_COUNT").count
        kind = "MISSION_ITEM_INT" if as_int else "MISSION_ITEM"
        items = []
        for seq in range(count):
            if as_int:
                self.mav.mission_request_int_send(1, 1, seq, mavlink.MAV_MISSION_TYPE_MISSION)
            else:
                self.mav.mission_request_send(1, 1, seq, mavlink.MAV_MISSION_TYPE_MISSION)
            items.append(self.wait(kind, seq_is(seq)))
        self.mav.mission_ack_send(
            1, 1, mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_TYPE_MISSION
        )
        return items


def seq_is(seq: int) -> Callable[[Any], bool]:
    """A ``wait`` condition: the message's ``seq`` is ``seq``."""
    return lambda msg: bool(msg.seq == seq)


def item_message(item: WireItem, seq: int, *, as_int: bool = True) -> Any:
    head = (1, 1, seq, item.frame, item.command, int(seq == 0), item.autocontinue)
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


def moves(*xy: tuple[float, float]) -> tuple[MoveTo, ...]:
    """The mission the model should hold after ``waypoints(*xy)``: items numbered."""
    return tuple(MoveTo(x, y, seq=i) for i, (x, y) in enumerate(xy))


@contextmanager
def open_link(
    model: InMemoryVehicle | None = None,
    *,
    key: bytes | None = None,
    clock: Callable[[], float] = time.monotonic,
    **settings: Any,
) -> Iterator[tuple[MavlinkVehicle, GroundStation, InMemoryVehicle]]:
    """A vehicle on a free loopback port and a ground station talking to it."""
    model = model if model is not None else InMemoryVehicle()
    base = LinkSettings(address="udpin:127.0.0.1:0", signing=SigningPolicy.OFF)
    wall_clock = settings.pop("wall_clock_s", time.time)
    with mavlink2_common():
        vehicle = MavlinkVehicle(
            model, dataclasses.replace(base, **settings), wall_clock_s=wall_clock
        )
        gcs = GroundStation(vehicle, key=key, clock=clock)
        try:
            yield vehicle, gcs, model
        finally:
            gcs.close()
            vehicle.close()


def write_key(path: Path, key: bytes, mode: int = 0o600) -> Path:
    path.write_text(key.hex() + "\n")
    path.chmod(mode)
    return path


# -- the basic link ---------------------------------------------------------------------


def test_ground_station_sees_a_rover_heartbeat_with_mode_names() -> None:
    with open_link() as (_vehicle, gcs, _model):
        beat = gcs.hello()
        assert beat.type == mavlink.MAV_TYPE_GROUND_ROVER
        assert beat.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
        assert beat.get_srcSystem() == 1
        assert beat.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert mavutil.mode_string_v10(beat) == "HOLD"
        assert gcs.conn.mode_mapping()["AUTO"] == 10


def test_set_auto_and_arm_through_mavutil_helpers() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        gcs.conn.set_mode("AUTO")
        ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert ack.target_system == GCS_SYSTEM
        assert model.mode is Mode.AUTO
        gcs.conn.arducopter_arm()
        ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert model.armed
        beat = gcs.wait("HEARTBEAT", lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        assert mavutil.mode_string_v10(beat) == "AUTO"


def test_a_port_already_in_use_is_a_clear_error() -> None:
    with open_link() as (vehicle, _gcs, _model):
        host, port = vehicle.local_address
        with pytest.raises(AddressError, match="udpin"):
            MavlinkVehicle(
                InMemoryVehicle(),
                LinkSettings(address=f"udpin:{host}:{port}", signing=SigningPolicy.OFF),
            )
