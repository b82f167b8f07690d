"""A MAVLink vehicle without a pilot behind it, and the ground station talking to it.

``open_link`` puts ``MavlinkVehicle`` over ``InMemoryVehicle`` (a ``VehicleModel`` that
honours the model contract) on a free loopback port, and the harness's pymavlink ground
station on it. The ground station's waiting polls the vehicle (on ``clock``, the wall
clock or a ``SimClock``) and then waits at most 5 ms for its datagrams; its own timeouts
are on the wall clock. These tests exercise the MAVLink surface, not the piloting.
"""

from __future__ import annotations

import dataclasses
import select
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from gateway.mavlink import LinkSettings, MavlinkVehicle, SigningPolicy
from pilot.commands import MoveTo
from vcan_sim.harness.ground_station import GroundStation, mavlink2_common
from vcan_sim.harness.memory_vehicle import InMemoryVehicle

POLL_WAIT_S = 0.005


class SimClock:
    """A clock for the vehicle's ``poll`` that moves only when the ground station waits."""

    def __init__(self, start_s: float = 1000.0, step_s: float = 0.01) -> None:
        self.now_s = start_s
        self.step_s = step_s

    def __call__(self) -> float:
        self.now_s += self.step_s
        return self.now_s


def station(
    vehicle: MavlinkVehicle, *, clock: Callable[[], float] = time.monotonic, **options: Any
) -> GroundStation:
    """A ground station on ``vehicle`` whose waiting polls it (``clock`` is the vehicle's)."""
    host, port = vehicle.local_address
    gcs: GroundStation

    def advance() -> None:
        vehicle.poll(clock())
        select.select([vehicle.fileno(), gcs.conn.port.fileno()], [], [], POLL_WAIT_S)

    gcs = GroundStation(port, host=host, advance=advance, heartbeat_period_s=None, **options)
    return gcs


def collect_all_sent(
    gcs: GroundStation, vehicle: MavlinkVehicle, *, timeout_s: float = 5.0
) -> None:
    """Collect until everything ``vehicle`` has sent so far has arrived."""
    deadline = time.monotonic() + timeout_s
    while gcs.received + gcs.unknown < vehicle.stats.sent:
        if time.monotonic() > deadline:
            raise AssertionError(f"{vehicle.stats.sent - gcs.received - gcs.unknown} messages lost")
        select.select([gcs.conn.port.fileno()], [], [], 0.01)
        gcs.collect()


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
        gcs = station(vehicle, clock=clock, key=key)
        try:
            yield vehicle, gcs, model
        finally:
            gcs.close()
            vehicle.close()


def moves(*xy: tuple[float, float]) -> tuple[MoveTo, ...]:
    """The mission the model should hold after ``waypoints(*xy)``: items numbered."""
    return tuple(MoveTo(x, y, seq=i) for i, (x, y) in enumerate(xy))


def write_key(path: Path, key: bytes, mode: int = 0o600) -> Path:
    """``key`` as 64 hex characters in ``path`` of ``mode``."""
    path.write_text(key.hex() + "\n")
    path.chmod(mode)
    return path
