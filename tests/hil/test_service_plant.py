"""``morca pilot``'s runtime against the real plant, in one process on a python-can
``virtual`` bus in lockstep, driven by a pymavlink ground station over loopback UDP: the
paper's Fig. 11 mission flown end to end (DESIGN §1, §3, §6)."""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import can
import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.config import load_config
from gateway.runtime import PilotService
from tests.contract.test_mavlink_gcs import GroundStation, mavlink2_common, waypoints
from vcan_sim.plant import Plant
from vcan_sim.scenario import load_scenario

pytestmark = pytest.mark.sim
_channels = itertools.count()


class ServiceStation(GroundStation):
    """A ground station whose waiting runs service cycles (sim time moves with them); it
    sends its heartbeat once a simulated second, as ground stations do."""

    def __init__(self, service: PilotService) -> None:
        super().__init__(service.mavlink)
        self.service = service

    def pump(self) -> None:
        out = self.service.run_cycle()
        if out.telemetry.cycle % 50 == 0:
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        self.collect()


@dataclass
class Rig:
    plant: Plant
    service: PilotService
    gcs: ServiceStation
    stop: threading.Event
    thread: threading.Thread


@pytest.fixture
def fig11() -> Iterator[Rig]:
    channel = f"service-test-{next(_channels)}"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    service_bus = can.Bus(interface="virtual", channel=channel)
    config = load_config(
        None,
        overrides=[
            'mavlink.signing="off"',
            'mavlink.address="udpin:127.0.0.1:0"',
            'cycle.clock="lockstep"',
            "cycle.answer_timeout_s=5.0",
        ],
    )
    plant = Plant.create(load_scenario("fig11"), bus=plant_bus, stereo_period_s=None, owns_bus=True)
    stop = threading.Event()
    thread = threading.Thread(target=plant.run, args=(stop,), name="plant")
    thread.start()
    with mavlink2_common():
        service = PilotService(config, bus=service_bus, zenoh=False)
        service.start()
        gcs = ServiceStation(service)
        try:
            yield Rig(plant, service, gcs, stop, thread)
        finally:
            gcs.close()
            service.stop()
            stop.set()
            thread.join(10.0)
            plant.close()
            service_bus.shutdown()


def sim_time_s(rig: Rig) -> float:
    return rig.plant.sim_time_s


def test_fig11_mission_flown_from_a_ground_station(fig11: Rig) -> None:
    gcs, service = fig11.gcs, fig11.service
    heartbeat = gcs.hello()
    assert heartbeat.type == mavlink.MAV_TYPE_GROUND_ROVER
    ack = gcs.upload(waypoints((1.0, 1.0)))
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == mavlink.MAV_RESULT_ACCEPTED
    arm = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert arm.result == mavlink.MAV_RESULT_ACCEPTED, arm
    path: list[tuple[float, float, float]] = []
    service.on_cycle = lambda _tick, _out: path.append(
        (
            fig11.plant.truth().pose.x_m,
            fig11.plant.truth().pose.y_m,
            fig11.plant.truth().pose.yaw_rad,
        )
    )
    reached: Any = gcs.wait("MISSION_ITEM_REACHED", timeout_s=120.0)
    assert reached.seq == 0
    x, y, _ = path[-1]
    assert math.hypot(x - 1.0, y - 1.0) < 0.15, f"stopped at ({x:.3f}, {y:.3f})"
    # Fig. 11: a hard turn toward the goal first, then straight: the heading reaches the
    # goal bearing (45 deg) early, in the first third of the path.
    headings = [math.degrees(h) for _, _, h in path]
    first_aligned = next(i for i, h in enumerate(headings) if h > 35.0)
    assert first_aligned < len(path) / 3
    current = gcs.wait("MISSION_CURRENT", timeout_s=5.0)
    assert current.seq == 0
