"""The plant's zenoh side on real sessions over loopback: ground truth as JSON on
``rover/<id>/sim/truth``, stereo frames in the stereo wire format on ``rover/<id>/stereo``,
each tagged with the SYNC counter and sim time of the cycle they were taken at."""

from __future__ import annotations

import json
import queue
import time
from collections.abc import Iterator

import can
import pytest

from gateway import stereo_wire
from gateway.config import ZenohSection
from gateway.zenoh_link import ZenohLink
from tests.support.mini_pilot import MiniPilot
from vcan_sim.harness.rig import free_tcp_port
from vcan_sim.plant.loop import Plant
from vcan_sim.plant.outputs import ZenohOutput
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim


@pytest.fixture
def links() -> Iterator[tuple[ZenohLink, ZenohLink]]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    plant_side = ZenohLink.open(ZenohSection(listen=(endpoint,)), "rocky7")
    ground = ZenohLink.open(ZenohSection(listen=(), connect=(endpoint,)), "rocky7")
    yield plant_side, ground
    ground.close()
    plant_side.close()


def test_truth_and_stereo_reach_a_subscriber(links: tuple[ZenohLink, ZenohLink]) -> None:
    plant_side, ground = links
    truths: queue.Queue[bytes] = queue.Queue()
    frames: queue.Queue[bytes] = queue.Queue()
    ground.subscribe("sim/truth", truths.put)
    ground.subscribe("stereo", frames.put)
    channel = "plant-zenoh-test"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    plant = Plant.create(
        load_scenario("fig11"),
        bus=plant_bus,
        stereo_period_s=0.5,
        outputs=[ZenohOutput(plant_side, encode_stereo=stereo_wire.encode)],
        owns_bus=True,
    )
    try:
        pilot = MiniPilot(pilot_bus, plant, plant.codec)
        deadline = time.monotonic() + 20.0
        received: list[bytes] = []
        while len(received) < 2 and time.monotonic() < deadline:  # discovery takes a moment
            pilot.sync()
            while not frames.empty():
                received.append(frames.get())
        assert len(received) >= 2, "no stereo frame arrived"
        truth = json.loads(truths.get(timeout=5.0))
    finally:
        plant.close()
        pilot_bus.shutdown()
    frame = stereo_wire.decode(received[-1])
    assert frame.left.shape == (240, 320)
    assert frame.stamp_s == pytest.approx(round(frame.stamp_s / 0.5) * 0.5, abs=0.021)
    assert frame.cycle == round(frame.stamp_s / plant.period_s) - 1
    assert set(truth) >= {"cycle", "sim_time_s", "x_m", "y_m", "z_m", "yaw_rad"}
    assert truth["sim_time_s"] == pytest.approx((truth["cycle"] + 1) * plant.period_s)
