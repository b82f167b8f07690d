"""Every kind of fault in a plan has an effect the pilot can see on the bus.

Faults are given as on the command line (``parse_fault_option``, the same parser as a
scenario's ``[[faults]]``); the plant runs fig11 in lockstep, driven by ``MiniPilot``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from drivers.codec import Frame, Rejection, RejectReason
from drivers.protocol import DriveState, EmcyCode
from tests.support.mini_pilot import PlantBench, close_bench, named, open_bench
from vcan_sim.scenarios.fault_entries import parse_fault_option
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim


def run_with(
    fault: str, seconds: float, **command: float
) -> tuple[PlantBench, list[Frame | Rejection]]:
    rig = open_bench(load_scenario("fig11"), faults=[parse_fault_option(fault)])
    rig.pilot.start_drives()
    start = len(rig.pilot.received)
    rig.pilot.run(seconds, **command)
    return rig, rig.pilot.received[start:]


def by_cycle(frames: list[Frame | Rejection], name: str) -> list[int]:
    return [f.sequence for f in named(frames, name)]


def test_drop_frames_removes_them_in_the_window_only() -> None:
    rig, frames = run_with("drop_frames:target=WHEEL_STATUS_LF,start_s=1,end_s=2", 3.0)
    close_bench(rig)
    lf = len(named(frames, "WHEEL_STATUS_LF"))
    lm = len(named(frames, "WHEEL_STATUS_LM"))
    assert lm == 150
    assert lf == 150 - 50
    assert rig.plant.counters.faults_applied["drop_frames"] == 50


def test_delay_frames_lets_answers_arrive_cycles_late() -> None:
    rig, frames = run_with("delay_frames:target=IMU_RATE,start_s=1,end_s=2,delay_s=0.1", 3.0)
    close_bench(rig)
    # Between 1 s and 2 s each IMU_RATE arrives 5 cycles after the SYNC it answers: the
    # echo in the frames received after SYNC k is k - 5.
    lags = []
    sync = -1
    for f in frames:
        if isinstance(f, Frame) and f.name == "WHEEL_STATUS_LF":
            sync = f.sequence
        if isinstance(f, Frame) and f.name == "IMU_RATE" and sync >= 0:
            lags.append((sync - f.sequence) % 256)
    assert 5 in lags
    assert lags.count(0) >= 100
    assert len(named(frames, "IMU_RATE")) == 150  # delayed, none lost


def test_duplicate_frames_repeat_the_sequence() -> None:
    rig, frames = run_with("duplicate_frames:target=WD_RF,start_s=0,end_s=1", 1.0)
    close_bench(rig)
    seqs = by_cycle(frames, "WHEEL_STATUS_RF")
    # Answers at sim time 0.02 … 0.98 s are in the window, the one at 1.00 s is not.
    assert len(seqs) == 49 * 2 + 1
    assert seqs[0:98:2] == seqs[1:98:2]  # every answer twice, same SYNC echo


def test_duplicated_commands_are_rejected_by_the_drive() -> None:
    rig, _ = run_with("duplicate_frames:target=WHEEL_CMD_LR,start_s=0,end_s=1", 1.0)
    close_bench(rig)
    assert rig.plant.nodes.by_name("WD_LR").rejected["repeated_counter"] == 49


def test_corrupt_frames_fail_the_crc_at_the_receiver() -> None:
    rig, frames = run_with("corrupt_frames:target=IMU_TILT,start_s=0,end_s=1", 1.5)
    close_bench(rig)
    bad = [f for f in frames if isinstance(f, Rejection) and f.reason is RejectReason.BAD_CRC]
    assert len(bad) == 49  # sim time 0.02 … 0.98 s
    assert {f.name for f in bad} == {"IMU_TILT"}
    assert len(named(frames, "IMU_TILT")) == 75 - 49


def test_corrupted_commands_starve_the_drive_into_a_timeout() -> None:
    rig, frames = run_with("corrupt_frames:target=WHEEL_CMD_LF,start_s=0.5", 1.5, wheel_rad_s=2.0)
    close_bench(rig)
    emcy = named(frames, "EMCY_WD_LF")
    assert [f.signals["error_code"] for f in emcy] == [EmcyCode.COMMAND_TIMEOUT]
    assert not named(frames, "EMCY_WD_LM")
    assert rig.plant.nodes.by_name("WD_LF").rejected["bad_crc"] >= 49


def test_a_dead_node_is_silent_and_comes_back() -> None:
    rig, frames = run_with("dead_node:target=WD_RM,start_s=1,end_s=2", 3.0, wheel_rad_s=1.0)
    close_bench(rig)
    seqs = by_cycle(frames, "WHEEL_STATUS_RM")
    assert len(seqs) == 100
    gap = [b - a for a, b in itertools.pairwise(seqs) if b - a > 1]
    assert gap == [51]
    beats = named(frames, "HEARTBEAT_WD_RM")
    assert len(beats) == 10  # 5 Hz for the 2 s it was alive
    # It timed out while deaf (its EMCY was lost with it) and clears on the next command.
    emcy = named(frames, "EMCY_WD_RM")
    assert [f.signals["error_code"] for f in emcy] == [EmcyCode.NO_ERROR]


def test_a_stuck_encoder_freezes_the_position() -> None:
    rig, frames = run_with("stuck_encoder:target=WD_LR,start_s=1,end_s=2", 3.0, wheel_rad_s=2.0)
    close_bench(rig)
    lr = [f.signals["position"] for f in named(frames, "WHEEL_STATUS_LR")]
    lm = [f.signals["position"] for f in named(frames, "WHEEL_STATUS_LM")]
    assert len(set(lr[50:100])) == 1  # frozen for the second it was stuck
    assert len(set(lm[50:100])) == 50
    assert lr[-1] > lr[99]  # counting again after
    velocities = [f.signals["velocity"] for f in named(frames, "WHEEL_STATUS_LR")[52:99]]
    assert all(v == 0.0 for v in velocities)


def test_a_gyro_bias_step_shifts_the_measured_rate() -> None:
    rig, frames = run_with("gyro_bias_step:target=IMU,start_s=2,axis=z,step_rad_s=0.05", 4.0)
    close_bench(rig)
    z = np.array([f.signals["rate_z"] for f in named(frames, "IMU_RATE")])
    x = np.array([f.signals["rate_x"] for f in named(frames, "IMU_RATE")])
    assert z[100:].mean() - z[:100].mean() == pytest.approx(0.05, abs=0.005)
    assert x[100:].mean() - x[:100].mean() == pytest.approx(0.0, abs=0.005)


def test_overheating_trips_the_over_temperature_fault() -> None:
    rig, frames = run_with("overheat:target=WD_LM,start_s=0,extra_heat_w=30", 6.0, wheel_rad_s=1.0)
    close_bench(rig)
    emcy = named(frames, "EMCY_WD_LM")
    assert [f.signals["error_code"] for f in emcy] == [EmcyCode.OVER_TEMPERATURE]
    assert named(frames, "WHEEL_STATUS_LM")[-1].signals["state"] == DriveState.FAULT
    assert named(frames, "WHEEL_STATUS_LF")[-1].signals["state"] == DriveState.ENABLED


def test_jammed_steering_stays_where_it_was() -> None:
    rig, frames = run_with("jammed_steering:target=SD_LF,start_s=0", 2.0, steer_rad=0.6)
    close_bench(rig)
    left = named(frames, "STEER_STATUS_LF")[-1].signals["angle"]
    right = named(frames, "STEER_STATUS_RF")[-1].signals["angle"]
    assert abs(left) < 0.02
    assert right == pytest.approx(0.6, abs=0.02)
