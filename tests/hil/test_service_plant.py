"""``morca pilot``'s runtime against the real plant, in one process on a python-can
``virtual`` bus in lockstep, driven by a pymavlink ground station over loopback UDP: the
paper's Fig. 11 mission flown end to end (DESIGN §1, §3, §6).

The rig (``service_rig``, ``ServiceStation``) is shared by the other
``tests/hil/test_service_*`` modules: the plant runs its lockstep loop on a thread, and
the ground station's waiting runs the service's cycles on the test's thread, so sim time
moves only while a test waits for something."""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Literal

import can
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.config import load_config
from gateway.cycle_clock import Tick
from gateway.runtime import PilotService
from pilot.outputs import CycleOutput
from tests.contract.test_mavlink_gcs import GCS_SYSTEM, GroundStation, waypoints
from vcan_sim.harness.ground_station import mavlink2_common
from vcan_sim.plant.loop import Plant, PlantOutput
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim
_channels = itertools.count()

BASE_OVERRIDES = (
    'mavlink.signing="off"',
    'mavlink.address="udpin:127.0.0.1:0"',
    'cycle.clock="lockstep"',
    "cycle.answer_timeout_s=5.0",
)
"""The rig's service: lockstep against the plant, MAVLink on a free loopback port."""


class ServiceStation(GroundStation):
    """A ground station whose waiting runs service cycles (sim time moves with them); it
    sends its heartbeat once a simulated second, as ground stations do."""

    def __init__(
        self, service: PilotService, *, key: bytes | None = None, system: int = GCS_SYSTEM
    ) -> None:
        super().__init__(service.mavlink, key=key, system=system)
        self.service = service

    def pump(self) -> None:
        out = self.service.run_cycle()
        if out.telemetry.cycle % 50 == 0:
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self.collect()


@dataclass(frozen=True)
class TruthPoint:
    """The plant's ground truth after one service cycle (world frame, SI)."""

    sim_time_s: float
    x_m: float
    y_m: float
    yaw_rad: float


@dataclass
class Rig:
    """The plant on a thread, the service cycled by ``gcs``, and the truth of each cycle."""

    plant: Plant
    service: PilotService
    gcs: ServiceStation
    stop: threading.Event
    thread: threading.Thread
    channel: str
    """The python-can ``virtual`` channel: another bus on it sees every frame."""
    path: list[TruthPoint] = field(default_factory=list)

    def record(self, _tick: Tick, _out: CycleOutput) -> None:
        truth = self.plant.truth()
        pose = truth.pose
        self.path.append(TruthPoint(truth.sim_time_s, pose.x_m, pose.y_m, pose.yaw_rad))

    def run_for(self, duration_s: float) -> None:
        """Run service cycles for ``duration_s`` of sim time."""
        end = self.plant.sim_time_s + duration_s
        self.gcs.wait_until(lambda: self.plant.sim_time_s >= end - 1e-9, timeout_s=60.0)

    def speed_m_s(self, window_s: float) -> float:
        """The rover's mean ground speed over the last ``window_s`` of sim time (truth)."""
        last = self.path[-1]
        first = next(p for p in self.path if p.sim_time_s >= last.sim_time_s - window_s)
        distance = sum(
            math.hypot(b.x_m - a.x_m, b.y_m - a.y_m)
            for a, b in itertools.pairwise(p for p in self.path if p.sim_time_s >= first.sim_time_s)
        )
        return distance / max(last.sim_time_s - first.sim_time_s, 1e-9)


@contextmanager
def service_rig(
    scenario: str = "fig11",
    *,
    overrides: Sequence[str] = (),
    stereo_period_s: float | None = None,
    plant_outputs: Sequence[PlantOutput] = (),
    zenoh: bool = False,
    key: bytes | None = None,
    drives: Literal["rocky7", "cia402"] = "rocky7",
) -> Iterator[Rig]:
    """The plant of ``scenario`` on a thread and ``PilotService`` on the same python-can
    ``virtual`` channel, in lockstep, with a pymavlink ground station (signing with
    ``key`` if given). ``overrides`` are ``--set`` lines applied after ``BASE_OVERRIDES``;
    ``drives`` is the drive protocol of plant and service (``docs/drives.md``)."""
    channel = f"service-test-{next(_channels)}"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    service_bus = can.Bus(interface="virtual", channel=channel)
    config = load_config(
        None, overrides=[*BASE_OVERRIDES, f'drives.profile="{drives}"', *overrides]
    )
    plant = Plant.create(
        load_scenario(scenario),
        bus=plant_bus,
        stereo_period_s=stereo_period_s,
        outputs=plant_outputs,
        owns_bus=True,
        drives=drives,
    )
    stop = threading.Event()
    thread = threading.Thread(target=plant.run, args=(stop,), name="plant")
    thread.start()
    try:
        with mavlink2_common():
            service = PilotService(config, bus=service_bus, zenoh=zenoh)
            try:
                service.start()
                gcs = ServiceStation(service, key=key)
                rig = Rig(plant, service, gcs, stop, thread, channel)
                service.on_cycle = rig.record
                try:
                    yield rig
                finally:
                    gcs.close()
            finally:
                service.stop()
    finally:
        stop.set()
        thread.join(10.0)
        plant.close()
        service_bus.shutdown()


@pytest.fixture
def fig11() -> Iterator[Rig]:
    with service_rig("fig11") as rig:
        yield rig


def test_fig11_mission_flown_from_a_ground_station(fig11: Rig) -> None:
    gcs = fig11.gcs
    heartbeat = gcs.hello()
    assert heartbeat.type == mavlink.MAV_TYPE_GROUND_ROVER
    ack = gcs.upload(waypoints((1.0, 1.0)))
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == mavlink.MAV_RESULT_ACCEPTED
    arm = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert arm.result == mavlink.MAV_RESULT_ACCEPTED, arm
    start = len(fig11.path)
    reached: Any = gcs.wait("MISSION_ITEM_REACHED", timeout_s=120.0)
    assert reached.seq == 0
    path = [(p.x_m, p.y_m, p.yaw_rad) for p in fig11.path[start:]]
    x, y, _ = path[-1]
    assert math.hypot(x - 1.0, y - 1.0) < 0.15, f"stopped at ({x:.3f}, {y:.3f})"
    # Fig. 11: a hard turn toward the goal first, then straight: the heading reaches the
    # goal bearing (45 deg) early, in the first third of the path.
    headings = [math.degrees(h) for _, _, h in path]
    first_aligned = next(i for i, h in enumerate(headings) if h > 35.0)
    assert first_aligned < len(path) / 3
    current = gcs.wait("MISSION_CURRENT", timeout_s=5.0)
    assert current.seq == 0
