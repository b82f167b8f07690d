"""The emulated electronics on the real pybullet plant, driven only over CAN with the DBC.

Every actuation goes through frames on a python-can ``virtual`` bus (``MiniPilot``); the
assertions read the answers on the bus and, where the claim is about the rover's motion,
the plant's ground truth.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import can
import numpy as np
import pytest

from drivers.codec import Frame, Rejection, RejectReason
from drivers.protocol import WHEEL_NODES, DriveState, EmcyCode
from tests.support.mini_pilot import PlantBench, close_bench, named, open_bench, scenario_text
from vcan_sim.plant.params import DEFAULT_PARAMS
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim

WALL_SCENARIO = """
name = "wall"
description = "a smooth wall 0.2 m ahead of the front wheels, on ground that grips"
seed = 3
[terrain]
friction = 1.6
[[rocks]]
name = "wall"
x_m = 0.6
y_m = 0.0
size_m = [0.2, 2.0, 0.6]
shape = "box"
"""


@pytest.fixture
def rig() -> Iterator[PlantBench]:
    rig = open_bench(load_scenario("fig11"))
    yield rig
    close_bench(rig)


def test_a_wheel_stalled_against_a_wall_overheats_and_sends_emcy() -> None:
    """All wheels drive the rover into a wall: on ground that grips (μ 1.6, so a wheel at
    its torque limit cannot spin) and against a smooth face (μ 0.05, so the rocker-bogie
    cannot climb it) the rover stops and wheels stall at the current limit."""
    smooth_rocks = dataclasses.replace(DEFAULT_PARAMS.contact, rock_lateral_friction=0.05)
    params = dataclasses.replace(DEFAULT_PARAMS, contact=smooth_rocks)
    rig = open_bench(scenario_text(WALL_SCENARIO), params=params)
    try:
        pilot = rig.pilot
        pilot.start_drives()
        limit_c = DEFAULT_PARAMS.wheel_drive.over_temperature_c
        frames: list[Frame] = []
        emcy: list[Frame] = []
        for _ in range(90):  # at most 90 s of sim time
            second = pilot.run(1.0, wheel_rad_s=2.0)
            frames += second
            emcy = [f for f in second if f.name.startswith("EMCY_WD_")]
            if emcy:
                break
        assert emcy, "no wheel overheated in 90 s against the wall"
        first = emcy[0]
        assert first.signals["error_code"] == EmcyCode.OVER_TEMPERATURE
        assert first.signals["info"] >= limit_c
        hot = first.name.removeprefix("EMCY_WD_")
        # The rover is held by the wall and that wheel was stalled before it tripped.
        assert rig.plant.truth().pose.x_m < 0.6
        recent = named(frames, f"WHEEL_STATUS_{hot}")[-500:-50]
        assert np.mean([abs(f.signals["velocity"]) for f in recent]) < 0.2
        temps = [f.signals["temperature"] for f in named(frames, f"WHEEL_DIAG_{hot}")]
        assert temps[0] < 40.0
        after = pilot.run(0.5, wheel_rad_s=2.0)
        temps += [f.signals["temperature"] for f in named(after, f"WHEEL_DIAG_{hot}")]
        assert max(temps) >= limit_c - 1.0  # diagnostics every 0.2 s: near the peak
        assert named(after, f"WHEEL_DIAG_{hot}")[-1].signals["fault_overtemp"] == 1
        assert named(after, f"WHEEL_STATUS_{hot}")[-1].signals["state"] == DriveState.FAULT
    finally:
        close_bench(rig)


def test_no_command_for_200_ms_stops_every_wheel_and_sends_emcy_timeout(rig: PlantBench) -> None:
    pilot, plant = rig.pilot, rig.plant
    pilot.start_drives()
    moving = pilot.run(2.0, wheel_rad_s=3.0)
    assert named(moving, "WHEEL_STATUS_LM")[-1].signals["velocity"] > 2.5
    last_command_s = plant.sim_time_s
    silent: list[Frame] = []
    timeouts: dict[str, float] = {}
    for _ in range(50):  # 1 s of SYNCs without commands
        for f in pilot.sync():
            if isinstance(f, Frame):
                silent.append(f)
                if (
                    f.name.startswith("EMCY_")
                    and f.signals["error_code"] == EmcyCode.COMMAND_TIMEOUT
                ):
                    timeouts[f.name] = plant.sim_time_s
    expected = {f"EMCY_{n}" for n in WHEEL_NODES} | {"EMCY_SD_LF", "EMCY_SD_RF"}
    assert set(timeouts) == expected
    assert all(t == pytest.approx(last_command_s + 0.2) for t in timeouts.values())
    for node in WHEEL_NODES:
        status = named(silent, f"WHEEL_STATUS_{node[3:]}")[-1].signals
        assert status["state"] == DriveState.TIMEOUT
        assert abs(status["velocity"]) < 0.05
    x_before = plant.truth().pose.x_m
    pilot.run(0.0)
    for _ in range(25):
        pilot.sync()
    assert plant.truth().pose.x_m == pytest.approx(x_before, abs=0.002)


def test_bad_crc_and_repeated_counter_commands_are_rejected_and_not_acted_on(
    rig: PlantBench,
) -> None:
    pilot, plant, codec = rig.pilot, rig.plant, rig.plant.codec
    pilot.start_drives()
    pilot.run(0.5, wheel_rad_s=0.0)  # a good command stream, at rest
    start = plant.truth().pose
    cycles = 50
    replays = {
        node: codec.encode(
            f"WHEEL_CMD_{node[3:]}", {"mode": 1, "velocity_target": 4.0}, sequence=15
        )
        for node in WHEEL_NODES
    }
    answers: list[Frame | Rejection] = []
    for k in range(cycles):
        answers += pilot.sync()
        for node in WHEEL_NODES:
            good = codec.encode(
                f"WHEEL_CMD_{node[3:]}", {"mode": 1, "velocity_target": 4.0}, sequence=k % 15
            )
            pilot.send_raw(codec.corrupted(good, bit_index=8 * 2 + k % 16))  # velocity bits
            pilot.send_raw(replays[node])  # the same counter every cycle
        pilot.exchange()
    rejected = plant.rejected_by_nodes()
    for node in WHEEL_NODES:
        assert rejected[node]["bad_crc"] == cycles
        assert rejected[node]["repeated_counter"] == cycles - 1  # the first replay passes
    end = plant.truth().pose
    # The first replay was accepted once, so the wheels may have started; the drives
    # then timed out (no further valid command) and stopped: the rover barely moved.
    assert abs(end.x_m - start.x_m) < 0.05
    timeouts = [
        f
        for f in answers
        if isinstance(f, Frame)
        and f.name.startswith("EMCY_WD_")
        and f.signals["error_code"] == EmcyCode.COMMAND_TIMEOUT
    ]
    assert len(timeouts) == 6


def test_bad_crc_alone_moves_nothing(rig: PlantBench) -> None:
    pilot, plant, codec = rig.pilot, rig.plant, rig.plant.codec
    pilot.start_drives()
    start_x = plant.truth().pose.x_m
    for k in range(100):
        pilot.sync()
        for node in WHEEL_NODES:
            good = codec.encode(
                f"WHEEL_CMD_{node[3:]}", {"mode": 1, "velocity_target": 4.0}, sequence=k % 16
            )
            pilot.send_raw(codec.corrupted(good, bit_index=0))  # the CRC byte itself
        pilot.exchange()
    assert plant.truth().pose.x_m == pytest.approx(start_x, abs=0.002)
    assert all(plant.nodes.by_name(n).rejected["bad_crc"] == 100 for n in WHEEL_NODES)
    assert all(plant.nodes.by_name(n).accepted == 2 for n in WHEEL_NODES)  # the two NMTs


def test_imu_statistics_at_rest_match_the_configured_noise_and_bias() -> None:
    """60 s at rest: mean rate = bias, spread = white noise, tilt noise as configured.

    The bias random walk is set 20× below its default here: at the default instability
    the bias itself wanders by ~18 % of its value in 60 s (that is what the walk means),
    which would make "the configured bias" a moving target; the walk has its own test in
    ``tests/unit/test_ecu_models.py``.
    """
    imu = dataclasses.replace(
        DEFAULT_PARAMS.imu,
        gyro_bias_random_walk_rad_s_sqrt_s=DEFAULT_PARAMS.imu.gyro_bias_random_walk_rad_s_sqrt_s
        / 20,
    )
    params = dataclasses.replace(DEFAULT_PARAMS, imu=imu)
    rig = open_bench(load_scenario("fig11"), params=params)
    try:
        frames = rig.pilot.run(60.0)
        truth = rig.plant.truth().pose
    finally:
        close_bench(rig)
    rates = np.array(
        [[f.signals[a] for a in ("rate_x", "rate_y", "rate_z")] for f in named(frames, "IMU_RATE")]
    )
    tilt = np.array([[f.signals["roll"], f.signals["pitch"]] for f in named(frames, "IMU_TILT")])
    assert len(rates) == len(tilt) == 3000
    sigma = imu.gyro_noise_density_rad_s_sqrt_hz / np.sqrt(rig.plant.period_s)
    assert rates.mean(axis=0) == pytest.approx([imu.gyro_bias_rad_s] * 3, rel=0.2)
    assert rates.std(axis=0) == pytest.approx([sigma] * 3, rel=0.2)
    assert tilt.std(axis=0) == pytest.approx([imu.tilt_noise_rad] * 2, rel=0.2)
    assert tilt.mean(axis=0) == pytest.approx([truth.roll_rad, truth.pitch_rad], abs=5e-4)


def test_steering_follows_its_target_at_the_rate_limit(rig: PlantBench) -> None:
    pilot = rig.pilot
    pilot.start_drives()
    frames = pilot.run(2.5, steer_rad=0.8)
    angles = np.array([f.signals["angle"] for f in named(frames, "STEER_STATUS_LF")])
    rate = DEFAULT_PARAMS.steer_drive.max_rate_rad_s
    assert np.max(np.diff(angles)) <= rate * rig.plant.period_s * 1.1 + 2e-4
    assert angles[-1] == pytest.approx(0.8, abs=0.02)
    assert angles[25] < 0.8 * 0.75  # half a second in it is still on its way
    right = named(frames, "STEER_STATUS_RF")[-1].signals
    assert right["angle"] == pytest.approx(0.8, abs=0.02)
    assert right["state"] == DriveState.ENABLED


def test_encoder_ticks_wrap_at_2_pow_32(rig: PlantBench) -> None:
    rig_wrap = open_bench(
        load_scenario("fig11"), encoder_offsets_ticks=[2**32 - 500] * 3 + [200] * 3
    )
    try:
        pilot = rig_wrap.pilot
        pilot.start_drives()
        frames = pilot.run(1.0, wheel_rad_s=1.5)
    finally:
        close_bench(rig_wrap)
    left = [f.signals["position"] for f in named(frames, "WHEEL_STATUS_LF")]
    assert left[0] > 2**32 - 600
    assert left[-1] < 10_000  # wrapped through 0
    ticks_per_rev = DEFAULT_PARAMS.wheel_drive.ticks_per_wheel_rev
    travelled = (left[-1] - left[0]) % 2**32
    assert travelled == pytest.approx(ticks_per_rev * 1.5 * 0.95 / (2 * np.pi), rel=0.15)


def test_rejections_never_escape_the_plant(rig: PlantBench) -> None:
    """Garbage on the bus (unknown ids, short frames) is counted, and the plant carries on."""
    pilot, plant = rig.pilot, rig.plant
    pilot.send_raw(can.Message(arbitration_id=0x555, data=b"\x01", is_extended_id=False))
    pilot.send_raw(can.Message(arbitration_id=0x101, data=b"\x00\x01", is_extended_id=False))
    pilot.send_raw(can.Message(arbitration_id=0x80, data=b"", is_extended_id=False))
    pilot.exchange()
    assert plant.counters.handler_errors == 0
    assert plant.stats.rejected_by_reason[RejectReason.UNKNOWN_ID] == 1
    assert plant.stats.rejected_by_reason[RejectReason.WRONG_LENGTH] == 2
    assert plant.nodes.by_name("WD_LF").rejected["wrong_length"] == 1
    assert named(pilot.sync(), "WHEEL_STATUS_LF")
