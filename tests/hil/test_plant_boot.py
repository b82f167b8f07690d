"""The plant's boot-up as the pilot's side sees it (``tests.support.mini_pilot``)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from drivers.codec import Frame
from drivers.protocol import NmtState
from tests.support.mini_pilot import PlantBench, close_bench, named, open_bench
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim


@pytest.fixture
def fig11_rig() -> Iterator[PlantBench]:
    bench = open_bench(load_scenario("fig11"))
    yield bench
    close_bench(bench)


def test_every_node_announces_itself_at_boot(fig11_rig: PlantBench) -> None:
    boot = fig11_rig.pilot.exchange()
    beats = [f for f in boot if isinstance(f, Frame) and f.name.startswith("HEARTBEAT_")]
    assert len(beats) == 9
    assert {f.signals["nmt_state"] for f in beats} == {NmtState.BOOT}


def test_pre_operational_answers_sync_and_operational_moves(fig11_rig: PlantBench) -> None:
    pilot, plant = fig11_rig.pilot, fig11_rig.plant
    answers = pilot.sync()
    assert len(named(answers, "WHEEL_STATUS_LF")) == 1
    assert named(answers, "WHEEL_STATUS_LF")[0].sequence == 0
    start_x = plant.truth().pose.x_m
    pilot.run(1.0, wheel_rad_s=2.0)
    assert plant.truth().pose.x_m == pytest.approx(start_x, abs=0.005)  # refused
    pilot.start_drives()
    pilot.run(2.0, wheel_rad_s=2.0)
    assert plant.truth().pose.x_m - start_x > 0.15
    assert plant.sim_time_s == pytest.approx(3.0 + plant.period_s)
