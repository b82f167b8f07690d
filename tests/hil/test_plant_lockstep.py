"""Time in the plant: lockstep steps exactly one period per SYNC and is repeatable; stereo
frames come at the scenario's period of sim time; the wall clock paces physics itself."""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Iterator

import can
import pytest

from drivers.codec import Frame
from tests.support.mini_pilot import MiniPilot, PlantBench, close_bench, named, open_bench
from tests.support.waiting import HANG_GUARD_S
from vcan_sim.plant.loop import Plant
from vcan_sim.scenarios.fault_entries import parse_fault_option
from vcan_sim.scenarios.model import Scenario
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim

Trajectory = tuple[int, float, float, float, float, float]


@pytest.fixture
def fig11_rig() -> Iterator[PlantBench]:
    rig = open_bench(load_scenario("fig11"))
    yield rig
    close_bench(rig)


def drive_pattern(rig: PlantBench) -> tuple[list[Trajectory], list[bytes]]:
    """A few seconds of driving and turning; the truth trajectory and every frame's bytes."""
    pilot = rig.pilot
    pilot.start_drives()
    pilot.run(1.0, wheel_rad_s=2.0)
    pilot.run(1.5, wheel_rad_s=[1.0, 1.5, 2.0, 1.0, 1.5, 2.0], steer_rad=0.4)
    pilot.run(1.0, wheel_rad_s=-1.0, steer_rad=-0.3)
    trajectory = [
        (t.cycle, t.sim_time_s, t.pose.x_m, t.pose.y_m, t.pose.z_m, t.pose.yaw_rad)
        for t in rig.recorder.truths
    ]
    frames = [
        bytes([f.frame_id & 0xFF, f.frame_id >> 8, f.sequence])
        + repr(sorted(f.signals.items())).encode()
        for f in pilot.received
        if isinstance(f, Frame)
    ]
    return trajectory, frames


def run_once(scenario: Scenario) -> tuple[list[Trajectory], list[bytes]]:
    rig = open_bench(
        scenario,
        faults=[parse_fault_option("drop_frames:target=WD_RM,start_s=1,end_s=2,probability=0.3")],
    )
    try:
        return drive_pattern(rig)
    finally:
        close_bench(rig)


def test_two_lockstep_runs_of_a_scenario_and_seed_are_identical_over_can() -> None:
    scenario = load_scenario("fig11")
    first_truth, first_frames = run_once(scenario)
    second_truth, second_frames = run_once(scenario)
    assert len(first_truth) == 175
    assert first_truth == second_truth
    assert first_frames == second_frames
    assert first_truth[-1][2] != first_truth[0][2]  # the rover did move
    other_seed = dataclasses.replace(scenario, seed=scenario.seed + 1)
    _, third_frames = run_once(other_seed)
    assert third_frames != first_frames  # IMU noise and the dropped frames follow the seed


def test_each_sync_advances_exactly_one_period_and_a_repeated_sync_none(
    fig11_rig: PlantBench,
) -> None:
    plant, pilot = fig11_rig.plant, fig11_rig.pilot
    assert plant.sim_time_s == 0.0
    for k in range(1, 301):  # beyond the 8-bit wrap of the counter
        pilot.sync()
        assert plant.sim_time_s == pytest.approx(k * 0.02, abs=1e-12)
    assert plant.cycle == 299
    repeated = plant.codec.encode("SYNC", {}, sequence=(pilot.sync_counter - 1) % 256)
    pilot.send_raw(repeated)
    answers = pilot.exchange()
    assert answers == []
    assert plant.sim_time_s == pytest.approx(6.0)
    assert plant.counters.syncs_rejected == 1


def test_a_skipped_sync_counter_still_extends_the_cycle(fig11_rig: PlantBench) -> None:
    plant, pilot = fig11_rig.plant, fig11_rig.pilot
    pilot.sync()
    pilot.sync_counter = 250
    pilot.sync()
    pilot.sync_counter = 3  # lost 251..255, 0..2 (the pilot's SYNCs never arrived)
    answers = pilot.sync()
    assert plant.cycle == 256 + 3
    assert named(answers, "WHEEL_STATUS_LF")[0].sequence == 3
    assert plant.counters.cycles == 3  # one physics period per SYNC that arrived


def test_configured_period_sets_the_physics_step() -> None:
    channel = "plant-period-test"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    plant = Plant.create(
        load_scenario("fig11"), bus=plant_bus, period_s=0.05, stereo_period_s=None, owns_bus=True
    )
    try:
        pilot = MiniPilot(pilot_bus, plant, plant.codec)
        for _ in range(20):
            pilot.sync()
        assert plant.sim_time_s == pytest.approx(1.0)
        assert plant.model.sim_time_s == pytest.approx(1.0)
        beats = named(pilot.received, "HEARTBEAT_IMU")
        assert len(beats) == 1 + 5  # boot-up, then 5 Hz of sim time
    finally:
        plant.close()
        pilot_bus.shutdown()
    with pytest.raises(ValueError, match="10–100 Hz"):
        Plant(
            model=plant.model,
            bus=plant_bus,
            codec=plant.codec,
            nodes=plant.nodes,
            faults=plant.faults,
            period_s=0.5,
        )


def test_stereo_frames_at_the_stereo_period_of_sim_time_with_the_extended_counter() -> None:
    rig = open_bench(load_scenario("fig11"), stereo_period_s=2.0)
    try:
        rig.pilot.run(6.0)
        frames = rig.recorder.frames
    finally:
        close_bench(rig)
    # The first cycle, then every 2 s of sim time on the grid 2, 4, 6 s.
    assert [f.stamp_s for f in frames] == pytest.approx([0.02, 2.0, 4.0, 6.0])
    assert [f.cycle for f in frames] == [0, 99, 199, 299]
    left = frames[0].left
    assert left.shape == (240, 320)
    assert left.std() > 5.0  # textured, not blank


def test_truth_every_cycle(fig11_rig: PlantBench) -> None:
    fig11_rig.pilot.run(0.5)
    truths = fig11_rig.recorder.truths
    assert [t.cycle for t in truths] == list(range(25))
    assert truths[-1].sim_time_s == pytest.approx(0.5)
    record = truths[-1].as_json()
    assert set(record) == {
        "cycle",
        "sim_time_s",
        "x_m",
        "y_m",
        "z_m",
        "roll_rad",
        "pitch_rad",
        "yaw_rad",
    }


def test_wall_clock_paces_physics_and_answers_sync_from_the_latest_step() -> None:
    channel = "plant-wall-test"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    plant = Plant.create(
        load_scenario("fig11"), bus=plant_bus, clock="wall", stereo_period_s=None, owns_bus=True
    )
    try:
        plant.start()
        deadline = time.monotonic() + HANG_GUARD_S
        while plant.sim_time_s < 0.3 and time.monotonic() < deadline:
            threading.Event().wait(0.01)
        assert plant.sim_time_s >= 0.3  # physics ran without a single SYNC
        pilot_bus.send(plant.codec.encode("SYNC", {}, sequence=7))
        answer = None
        while answer is None and time.monotonic() < deadline:
            msg = pilot_bus.recv(timeout=0.1)
            if msg is not None and plant.codec.info_by_id(msg.arbitration_id) is not None:
                decoded = plant.codec.decode(msg)
                if isinstance(decoded, Frame) and decoded.name == "WHEEL_STATUS_LF":
                    answer = decoded
        assert answer is not None
        assert answer.sequence == 7
    finally:
        plant.close()
        pilot_bus.shutdown()


def test_lockstep_on_a_thread_answers_a_pilot_in_another_thread() -> None:
    """The way ``morca demo`` runs it: the plant loop on its own thread, the pilot here."""
    channel = "plant-thread-test"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    plant = Plant.create(load_scenario("fig11"), bus=plant_bus, stereo_period_s=None, owns_bus=True)
    codec = plant.codec
    try:
        plant.start()
        for k in range(50):
            pilot_bus.send(codec.encode("SYNC", {}, sequence=k))
            deadline = time.monotonic() + HANG_GUARD_S
            answered = False
            while not answered and time.monotonic() < deadline:
                msg = pilot_bus.recv(timeout=0.5)
                if msg is not None:
                    decoded = codec.decode(msg)
                    answered = (
                        isinstance(decoded, Frame)
                        and decoded.name == "IMU_TILT"  # the last answer of a cycle
                        and decoded.sequence == k
                    )
            assert answered, f"no answer to SYNC {k}"
        assert plant.sim_time_s == pytest.approx(1.0)
    finally:
        plant.close()
        pilot_bus.shutdown()
