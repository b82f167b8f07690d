"""The pure behaviour models inside the emulated ECUs (no bus, no physics engine)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.protocol import NmtCommand, NmtState, WheelMode
from vcan_sim.plant.ecus.drive_models import (
    ENCODER_MODULUS,
    CommandWatchdog,
    Encoder,
    ThermalModel,
    VelocityEstimator,
    VelocityLoop,
)
from vcan_sim.plant.ecus.imu_models import (
    GyroModel,
    GyroParams,
    TiltParams,
    TiltSensor,
    specific_force_at_rest,
    tilt_from_specific_force,
)
from vcan_sim.plant.ecus.nmt import HeartbeatTimer, NmtStateMachine, diagram

# --- velocity loop -------------------------------------------------------------------------


def test_velocity_loop_ramps_at_the_acceleration_limit_and_allows_full_torque() -> None:
    loop = VelocityLoop(max_torque_nm=2.0, accel_limit_rad_s2=10.0)
    out = loop.update(mode=WheelMode.VELOCITY, target_rad_s=1.0, powered=True, dt_s=0.02)
    assert out.target_rad_s == pytest.approx(0.2)
    assert out.max_torque_nm == 2.0
    for _ in range(10):
        out = loop.update(mode=WheelMode.VELOCITY, target_rad_s=1.0, powered=True, dt_s=0.02)
    assert out.target_rad_s == pytest.approx(1.0)


def test_velocity_loop_hold_brakes_to_zero_and_idle_drags() -> None:
    loop = VelocityLoop(max_torque_nm=2.0, accel_limit_rad_s2=100.0, idle_drag_nm=0.1)
    loop.update(mode=WheelMode.VELOCITY, target_rad_s=1.0, powered=True, dt_s=0.02)
    hold = loop.update(mode=WheelMode.HOLD, target_rad_s=1.0, powered=True, dt_s=0.02)
    assert hold.target_rad_s == pytest.approx(0.0)
    assert hold.max_torque_nm == 2.0
    idle = loop.update(mode=WheelMode.IDLE, target_rad_s=1.0, powered=True, dt_s=0.02)
    assert (idle.target_rad_s, idle.max_torque_nm) == (0.0, 0.1)  # the gearbox's drag only
    unpowered = loop.update(mode=WheelMode.VELOCITY, target_rad_s=1.0, powered=False, dt_s=0.02)
    assert (unpowered.target_rad_s, unpowered.max_torque_nm) == (0.0, 0.1)


def test_velocity_loop_reports_current_limit_only_near_the_limit() -> None:
    loop = VelocityLoop(max_torque_nm=2.0, accel_limit_rad_s2=10.0)
    assert loop.is_current_limited(-1.99)
    assert not loop.is_current_limited(1.5)


# --- encoder -------------------------------------------------------------------------------


def test_encoder_quantises_to_whole_ticks() -> None:
    enc = Encoder(ticks_per_rev=1000)
    assert enc.sample(2 * math.pi * 0.0015) == 1
    assert enc.sample(2 * math.pi * 0.0005) == 0
    assert enc.sample(-2 * math.pi * 0.0005) == ENCODER_MODULUS - 1


def test_encoder_wraps_at_2_pow_32_and_the_delta_survives_the_wrap() -> None:
    enc = Encoder(ticks_per_rev=1000, offset_ticks=ENCODER_MODULUS - 10)
    before = enc.sample(0.0)
    after = enc.sample(2 * math.pi * 0.025)  # 25 ticks forward
    assert before == ENCODER_MODULUS - 10
    assert after == 15
    assert Encoder.delta_ticks(after, before) == 25
    assert Encoder.delta_ticks(before, after) == -25


@given(st.integers(0, ENCODER_MODULUS - 1), st.integers(-(2**30), 2**30))
def test_encoder_delta_inverts_any_step_below_half_the_range(start: int, step: int) -> None:
    assert Encoder.delta_ticks((start + step) % ENCODER_MODULUS, start) == step


def test_stuck_encoder_repeats_its_last_count() -> None:
    enc = Encoder(ticks_per_rev=1000)
    frozen = enc.sample(1.0)
    enc.stuck = True
    assert enc.sample(5.0) == frozen
    enc.stuck = False
    assert enc.sample(5.0) != frozen


def test_velocity_estimate_from_ticks_per_period() -> None:
    enc = Encoder(ticks_per_rev=4096, offset_ticks=ENCODER_MODULUS - 5)
    est = VelocityEstimator(rad_per_tick=enc.rad_per_tick)
    assert est.update(enc.sample(0.0), 0.02) == 0.0
    measured = est.update(enc.sample(0.02 * 1.5), 0.02)
    assert measured == pytest.approx(1.5, abs=enc.rad_per_tick / 0.02)


# --- temperature -------------------------------------------------------------------------


def thermal() -> ThermalModel:
    return ThermalModel(
        ambient_c=20.0,
        thermal_resistance_k_w=8.0,
        time_constant_s=24.0,
        winding_resistance_ohm=3.0,
    )


def test_thermal_model_settles_at_the_steady_state_and_cools_back() -> None:
    th = thermal()
    for _ in range(int(300 / 0.02)):
        th.step(2.0, 0.02)
    assert th.temperature_c == pytest.approx(th.steady_state_c(2.0), abs=0.1)
    assert th.temperature_c == pytest.approx(20.0 + 4.0 * 3.0 * 8.0, abs=0.1)
    for _ in range(int(300 / 0.02)):
        th.step(0.0, 0.02)
    assert th.temperature_c == pytest.approx(20.0, abs=0.1)


def test_thermal_model_is_independent_of_the_step_size() -> None:
    fine = thermal()
    coarse = thermal()
    for _ in range(1000):
        fine.step(1.5, 0.01)
    coarse.step(1.5, 10.0)
    assert fine.temperature_c == pytest.approx(coarse.temperature_c, rel=1e-9)


def test_extra_heat_raises_the_temperature_without_current() -> None:
    th = thermal()
    th.extra_heat_w = 15.0
    th.step(0.0, 1000.0)
    assert th.temperature_c == pytest.approx(140.0, abs=0.01)


# --- command watchdog ----------------------------------------------------------------------


def test_watchdog_expires_exactly_after_ten_cycles_of_20_ms() -> None:
    wd = CommandWatchdog(timeout_s=0.2)
    assert not wd.expired(100.0)  # disarmed
    wd.arm(0.0)
    now_s = 0.0
    for _ in range(9):
        now_s += 0.02
        assert not wd.expired(now_s)
    now_s += 0.02
    assert wd.expired(now_s)
    wd.feed(now_s)
    assert not wd.expired(now_s + 0.19)
    wd.disarm()
    assert not wd.expired(now_s + 10.0)


# --- NMT and heartbeat ---------------------------------------------------------------------


def state(nmt: NmtStateMachine) -> NmtState:
    """The state, read through a call so that the type checker does not narrow it."""
    return nmt.state


def test_nmt_boots_into_pre_operational_and_enables_drives_only_when_operational() -> None:
    nmt = NmtStateMachine()
    assert (state(nmt), nmt.answers_sync) == (NmtState.BOOT, False)
    assert nmt.boot_complete()
    assert (state(nmt), nmt.answers_sync, nmt.accepts_commands) == (
        NmtState.PRE_OPERATIONAL,
        True,
        False,
    )
    assert not nmt.handle(NmtCommand.ENABLE_DRIVES)
    assert not nmt.drive_enabled
    assert nmt.handle(NmtCommand.START)
    assert nmt.handle(NmtCommand.ENABLE_DRIVES)
    assert (nmt.drive_enabled, nmt.accepts_commands) == (True, True)


def test_nmt_stop_disables_the_drive_and_silences_sync_answers() -> None:
    nmt = NmtStateMachine()
    nmt.boot_complete()
    nmt.handle(NmtCommand.START)
    nmt.handle(NmtCommand.ENABLE_DRIVES)
    assert nmt.handle(NmtCommand.STOP)
    assert state(nmt) is NmtState.STOPPED
    assert not nmt.drive_enabled
    assert not nmt.answers_sync
    assert not nmt.handle(NmtCommand.ENABLE_DRIVES)
    assert nmt.handle(NmtCommand.RESET_NODE)
    assert state(nmt) is NmtState.BOOT
    assert nmt.boot_complete()
    assert state(nmt) is NmtState.PRE_OPERATIONAL
    assert not nmt.boot_complete()  # only once per boot


def test_nmt_diagram_names_every_state_reachable_from_boot() -> None:
    dot = diagram()
    for state in ("BOOT", "PRE_OPERATIONAL", "OPERATIONAL", "STOPPED"):
        assert state in dot
    assert 'label="RESET_NODE"' in dot


def test_heartbeat_fires_at_5_hz_of_node_time() -> None:
    hb = HeartbeatTimer(period_s=0.2)
    beats = [k for k in range(101) if hb.due(k * 0.02)]
    assert beats == list(range(0, 101, 10))


def test_heartbeat_restart_after_boot_up_message() -> None:
    hb = HeartbeatTimer(period_s=0.2)
    hb.restart(0.05)
    assert not hb.due(0.2)
    assert hb.due(0.25)


# --- gyro and tilt -------------------------------------------------------------------------

ZERO = (0.0, 0.0, 0.0)
GYRO = GyroParams(
    noise_density_rad_s_sqrt_hz=4e-4,
    bias_rad_s=(0.002, -0.0015, 0.003),
    bias_walk_rad_s_sqrt_s=0.0,
    lsb_rad_s=1e-4,
    range_rad_s=3.0,
)


def test_gyro_noise_and_bias_statistics() -> None:
    gyro = GyroModel(GYRO, np.random.default_rng(7))
    samples = np.array([gyro.sample(ZERO, 0.02) for _ in range(20000)])
    assert samples.mean(axis=0) == pytest.approx(GYRO.bias_rad_s, abs=1e-4)
    assert samples.std(axis=0) == pytest.approx([GYRO.sample_std_rad_s(0.02)] * 3, rel=0.05)


def test_gyro_output_is_quantised_and_saturated() -> None:
    gyro = GyroModel(GYRO, np.random.default_rng(1))
    x, y, z = gyro.sample((0.5, 10.0, -10.0), 0.02)
    assert round(x / 1e-4) * 1e-4 == pytest.approx(x, abs=1e-12)
    assert y == pytest.approx(3.0)
    assert z == pytest.approx(-3.0)


def test_gyro_bias_walk_grows_like_the_square_root_of_time() -> None:
    params = GyroParams(
        noise_density_rad_s_sqrt_hz=0.0,
        bias_rad_s=(0.0, 0.0, 0.0),
        bias_walk_rad_s_sqrt_s=1e-3,
        lsb_rad_s=0.0,
        range_rad_s=3.0,
    )
    finals = []
    for seed in range(200):
        gyro = GyroModel(params, np.random.default_rng(seed))
        for _ in range(100):
            last = gyro.sample(ZERO, 0.01)
        finals.append(last[2])
    # After 1 s the bias has spread by K · sqrt(1 s) = 1e-3 rad/s.
    assert float(np.std(finals)) == pytest.approx(1e-3, rel=0.2)


def test_gyro_bias_step_adds_to_the_measurement() -> None:
    gyro = GyroModel(GYRO, np.random.default_rng(3))
    gyro.bias_step_rad_s = (0.0, 0.0, 0.05)
    mean_z = np.mean([gyro.sample(ZERO, 0.02)[2] for _ in range(2000)])
    assert mean_z == pytest.approx(0.053, abs=5e-4)


def test_same_seed_gives_the_same_gyro_samples() -> None:
    a = GyroModel(GYRO, np.random.default_rng(11))
    b = GyroModel(GYRO, np.random.default_rng(11))
    assert [a.sample(ZERO, 0.02) for _ in range(50)] == [b.sample(ZERO, 0.02) for _ in range(50)]


@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2))
def test_tilt_from_gravity_inverts_the_resting_specific_force(roll: float, pitch: float) -> None:
    r, p = tilt_from_specific_force(specific_force_at_rest(roll, pitch))
    assert r == pytest.approx(roll, abs=1e-9)
    assert p == pytest.approx(pitch, abs=1e-9)


def test_tilt_signs_follow_the_dbc() -> None:
    # Nose down: the accelerometer's +x axis leans toward the ground.
    _, pitch = tilt_from_specific_force((-1.0, 0.0, 9.75))
    assert pitch > 0
    roll, _ = tilt_from_specific_force((0.0, 1.0, 9.75))
    assert roll > 0


def test_tilt_sensor_noise_and_validity() -> None:
    sensor = TiltSensor(
        TiltParams(accel_noise_m_s2=0.02, accel_lsb_m_s2=0.001, valid_tolerance_m_s2=1.0),
        np.random.default_rng(5),
    )
    force = specific_force_at_rest(0.1, -0.2)
    readings = [sensor.sample(force) for _ in range(5000)]
    rolls = np.array([r.roll_rad for r in readings])
    assert rolls.mean() == pytest.approx(0.1, abs=1e-3)
    assert rolls.std() == pytest.approx(0.02 / 9.80665, rel=0.15)
    assert all(r.accel_valid for r in readings)
    assert not sensor.sample(tuple(1.5 * f for f in force)).accel_valid
