"""The emulated nodes on their own: frames in through the real DBC codec, frames out.

The physics is a small stand-in (``SimpleHardware``) that honours the contract the nodes
use from ``vcan_sim.plant.rover_model`` (set a wheel velocity with a torque limit, read back
angle, velocity and applied torque; set a steering position; body rates and gravity).
It is used here, and not pybullet, so that the node logic is tested in milliseconds and
a stalled wheel is an exact stall; the HIL tests run the same nodes on the real plant.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from drivers.codec import Frame
from drivers.protocol import DriveState, EmcyCode, NmtCommand, NmtState
from tests.support.ecu_bench import PERIOD_S, Bench, named
from tests.support.junk import junk_frames
from vcan_sim.plant.ecus.node import EcuNode
from vcan_sim.plant.params import DEFAULT_PARAMS

DRAG_NM = DEFAULT_PARAMS.wheel_drive.idle_drag_torque_nm


def test_every_node_sends_a_boot_up_heartbeat_then_beats_at_5_hz_in_pre_operational() -> None:
    bench = Bench()
    boot = named(bench.sent, "HEARTBEAT_WD_LF")
    assert [f.signals["nmt_state"] for f in boot] == [NmtState.BOOT]
    assert len({f.name for f in bench.sent}) == 9
    frames = [f for _ in range(50) for f in bench.cycle()]  # 1 s
    beats = named(frames, "HEARTBEAT_IMU")
    assert len(beats) == 5
    assert {f.signals["nmt_state"] for f in beats} == {NmtState.PRE_OPERATIONAL}
    assert [f.sequence for f in beats] == [1, 2, 3, 4, 5]  # the 4-bit counter runs on


def test_status_on_every_sync_and_diagnostics_on_every_tenth() -> None:
    bench = Bench()
    frames = [f for _ in range(30) for f in bench.cycle()]
    status = named(frames, "WHEEL_STATUS_RM")
    assert [f.sequence for f in status] == list(range(30))
    assert [f.sequence for f in named(frames, "WHEEL_DIAG_RM")] == [0, 10, 20]
    assert len(named(frames, "IMU_RATE")) == len(named(frames, "IMU_TILT")) == 30
    assert len(named(frames, "STEER_STATUS_RF")) == 30


def test_commands_are_refused_before_start_and_acted_on_when_enabled() -> None:
    bench = Bench()
    bench.drive_all(2.0)
    bench.cycle()
    wheel = bench.nodes.wheels[0]
    assert wheel.rejected["refused_in_state"] == 1
    assert bench.hw.max_torques[0] == DRAG_NM  # no motor torque: the gearbox's drag
    bench.nmt(NmtCommand.START)
    bench.drive_all(2.0)
    bench.cycle()
    assert wheel.drive_state is DriveState.DISABLED
    assert bench.hw.max_torques[0] == DRAG_NM  # operational but the power stage is off
    bench.nmt(NmtCommand.ENABLE_DRIVES)
    for _ in range(30):
        bench.drive_all(2.0)
        frames = bench.cycle()
    status = named(frames, "WHEEL_STATUS_LF")[0]
    assert status.signals["state"] == DriveState.ENABLED
    assert status.signals["velocity"] == pytest.approx(2.0, abs=0.05)
    beat_states = {f.signals["nmt_state"] for f in named(bench.sent, "HEARTBEAT_WD_LF")}
    assert NmtState.OPERATIONAL in beat_states


def test_a_bad_crc_or_a_repeated_counter_is_rejected_and_not_acted_on() -> None:
    bench = Bench()
    bench.start_and_enable()
    good = bench.command("WHEEL_CMD_LF", {"mode": 1, "velocity_target": 1.0})
    bench.cycle()
    bench.deliver(
        bench.codec.encode("WHEEL_CMD_LF", {"mode": 1, "velocity_target": -3.0}, sequence=1)
    )
    bench.deliver(bench.codec.corrupted(good, bit_index=20))
    replay = bench.codec.encode("WHEEL_CMD_LF", {"mode": 1, "velocity_target": -3.0}, sequence=1)
    bench.deliver(replay)  # same counter as the last accepted one
    wheel = bench.nodes.wheels[0]
    assert wheel.rejected["bad_crc"] == 1
    assert wheel.rejected["repeated_counter"] == 1
    assert bench.nodes.wheels[1].rejected["bad_crc"] == 0  # not addressed to it
    assert wheel.accepted == 4  # START, ENABLE, two commands


def test_no_command_for_200_ms_stops_the_wheel_and_sends_emcy_timeout_once() -> None:
    bench = Bench()
    bench.start_and_enable()
    for _ in range(20):
        bench.drive_all(3.0)
        last_command_s = bench.now_s
        bench.cycle()
    frames: list[Frame] = []
    while not named(frames, "EMCY_WD_LF"):
        frames = bench.cycle()
    assert bench.now_s - last_command_s == pytest.approx(0.2)
    emcy = named(frames, "EMCY_WD_LF")
    assert [f.signals["error_code"] for f in emcy] == [EmcyCode.COMMAND_TIMEOUT]
    for _ in range(20):
        frames = bench.cycle()
    assert named(frames, "WHEEL_STATUS_LF")[0].signals["state"] == DriveState.TIMEOUT
    assert all(abs(v) < 1e-9 for v in bench.hw.velocities)
    assert all(t > 0 for t in bench.hw.max_torques)  # braked and held, not coasting
    assert len(named(bench.sent, "EMCY_WD_RR")) == 1
    bench.drive_all(1.0)
    frames = bench.cycle()
    assert [f.signals["error_code"] for f in named(frames, "EMCY_WD_LF")] == [EmcyCode.NO_ERROR]
    assert named(frames, "WHEEL_STATUS_LF")[0].signals["state"] == DriveState.ENABLED


def test_a_stalled_wheel_overheats_faults_and_refuses_enable_until_cool() -> None:
    bench = Bench()
    bench.start_and_enable()
    bench.hw.blocked[2] = True
    limit_c = DEFAULT_PARAMS.wheel_drive.over_temperature_c
    emcy: list[Frame] = []
    for _ in range(int(60 / PERIOD_S)):
        bench.drive_all(2.0)
        emcy += named(bench.cycle(), "EMCY_WD_LR")
        if emcy:
            break
    assert [f.signals["error_code"] for f in emcy] == [EmcyCode.OVER_TEMPERATURE]
    assert emcy[0].signals["info"] >= limit_c
    wheel = bench.nodes.wheels[2]
    states = [wheel.drive_state]
    assert not named(bench.sent, "EMCY_WD_LM")  # the free wheels stay cool
    beats = named([f for _ in range(10) for f in bench.cycle()], "HEARTBEAT_WD_LR")
    assert bench.hw.max_torques[2] == DRAG_NM  # power stage off
    assert beats[-1].signals["nmt_state"] == NmtState.FAULT
    bench.nmt(NmtCommand.ENABLE_DRIVES, node_id=3)
    assert bench.nodes.wheels[2].rejected["refused_nmt"] == 1
    for _ in range(int(120 / PERIOD_S)):
        bench.cycle()
    bench.nmt(NmtCommand.ENABLE_DRIVES, node_id=3)
    states.append(wheel.drive_state)
    assert states == [DriveState.FAULT, DriveState.ENABLED]
    assert named(bench.collect(), "EMCY_WD_LR")[-1].signals["error_code"] == EmcyCode.NO_ERROR


def test_stop_silences_a_node_but_its_heartbeat() -> None:
    bench = Bench()
    bench.nmt(NmtCommand.STOP, node_id=9)
    frames = [f for _ in range(20) for f in bench.cycle()]
    assert not named(frames, "IMU_RATE")
    assert {f.signals["nmt_state"] for f in named(frames, "HEARTBEAT_IMU")} == {NmtState.STOPPED}
    assert named(frames, "WHEEL_STATUS_LF")


def test_reset_node_reboots_it() -> None:
    bench = Bench()
    bench.start_and_enable()
    bench.nmt(NmtCommand.RESET_NODE, node_id=1)
    frames = bench.collect()
    assert [f.signals["nmt_state"] for f in named(frames, "HEARTBEAT_WD_LF")] == [NmtState.BOOT]
    assert bench.nodes.wheels[0].nmt.state is NmtState.PRE_OPERATIONAL
    assert bench.nodes.wheels[1].nmt.state is NmtState.OPERATIONAL


def test_the_imu_refuses_drive_power_commands() -> None:
    bench = Bench()
    bench.nmt(NmtCommand.START)
    bench.nmt(NmtCommand.ENABLE_DRIVES, node_id=9)
    imu: EcuNode = bench.nodes.imu
    assert imu.rejected["refused_nmt"] == 1
    frames = [f for _ in range(10) for f in bench.cycle()]
    assert named(frames, "HEARTBEAT_IMU")[-1].signals["drive_enabled"] == 0


def test_the_imu_reports_tilt_from_gravity_and_rates_with_bias() -> None:
    params = dataclasses.replace(
        DEFAULT_PARAMS,
        imu=dataclasses.replace(DEFAULT_PARAMS.imu, gyro_bias_random_walk_rad_s_sqrt_s=0.0),
    )
    bench = Bench(params)
    roll, pitch = 0.1, -0.2
    g = 9.80665
    bench.hw.gravity = (
        g * math.sin(pitch),
        -g * math.cos(pitch) * math.sin(roll),
        -g * math.cos(pitch) * math.cos(roll),
    )
    bench.hw.rates = (0.0, 0.0, 0.5)
    frames = [f for _ in range(500) for f in bench.cycle()]
    tilt = named(frames, "IMU_TILT")
    assert np.mean([f.signals["roll"] for f in tilt]) == pytest.approx(roll, abs=1e-3)
    assert np.mean([f.signals["pitch"] for f in tilt]) == pytest.approx(pitch, abs=1e-3)
    rates = named(frames, "IMU_RATE")
    mean_z = np.mean([f.signals["rate_z"] for f in rates])
    assert mean_z == pytest.approx(0.5 + params.imu.gyro_bias_rad_s, abs=1e-3)


def test_steering_follows_at_its_rate_limit() -> None:
    bench = Bench()
    bench.start_and_enable()
    rate = DEFAULT_PARAMS.steer_drive.max_rate_rad_s
    angles = []
    for _ in range(40):
        bench.command("STEER_CMD_LF", {"mode": 1, "angle_target": 0.5})
        angles.append(named(bench.cycle(), "STEER_STATUS_LF")[0].signals["angle"])
    steps = np.diff(angles)
    assert max(steps) == pytest.approx(rate * PERIOD_S, abs=1e-3)
    assert angles[-1] == pytest.approx(0.5, abs=1e-3)


def test_every_frame_a_node_receives_has_exactly_one_outcome() -> None:
    """Issue 18: junk, replays and good frames; each is accepted, not for the node, or
    rejected for one named reason, and the outcomes add up to what the node received."""
    bench = Bench()
    bench.start_and_enable()
    sent = []
    for _ in range(20):
        bench.drive_all(1.0)
        sent += [
            bench.codec.encode("WHEEL_CMD_LF", {"mode": 1, "velocity_target": 1.0}, sequence=3)
        ]
        bench.cycle()
    for msg in junk_frames(bench.codec, 500, seed=7, replay_from=sent):
        bench.deliver(msg)
    for node in bench.nodes:
        assert isinstance(node, EcuNode)  # the rocky7 nodes
        outcomes = node.outcomes()
        assert sum(outcomes.values()) == node.received, (node.name, outcomes)
        assert node.received == 2 + 20 * 6 + 500, node.name  # NMT x2, commands, junk
    wheel = bench.nodes.wheels[0]
    assert {"accepted", "not_for_node", "bad_crc", "wrong_length"} <= set(wheel.outcomes())
