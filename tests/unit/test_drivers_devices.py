"""Device drivers fed decoded frames: encoder wrap, diagnostics, IMU, node monitor."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from drivers.codec import Codec, Frame
from drivers.imu import Imu
from drivers.nmt_master import EMITS, NmtMaster
from drivers.protocol import NODE_IDS, DriveState, EmcyCode, NmtCommand, NmtState
from drivers.rover_config import RoverBusConfig
from drivers.wheel_drive import ENCODER_MODULUS, WheelDrive, unwrap_step

CODEC = Codec.load()
CONFIG = RoverBusConfig()


def decoded(name: str, values: dict[str, float | int], sequence: int = 0) -> Frame:
    frame = CODEC.decode(CODEC.encode(name, values, sequence=sequence))
    assert isinstance(frame, Frame)
    return frame


def status(ticks: int, *, velocity: float = 0.0, state: int = 1) -> Frame:
    values = {
        "position": ticks % ENCODER_MODULUS,
        "velocity": velocity,
        "state": state,
        "current_limited": 0,
        "overtemp_warning": 0,
    }
    return decoded("WHEEL_STATUS_LF", values)


@given(
    start=st.integers(min_value=0, max_value=ENCODER_MODULUS - 1),
    steps=st.lists(st.integers(min_value=-(2**31) + 1, max_value=2**31 - 1), max_size=20),
)
def test_unwrapping_recovers_any_motion_across_the_wrap(start: int, steps: list[int]) -> None:
    wheel = WheelDrive("WD_LF", CODEC, config=CONFIG)
    wheel.on_status(status(start))
    origin = wheel.position_ticks
    true_ticks = start
    for step in steps:
        true_ticks += step
        wheel.on_status(status(true_ticks))
    assert wheel.position_ticks - origin == true_ticks - start


def test_encoder_wrap_forward_and_back_gives_a_continuous_angle() -> None:
    wheel = WheelDrive("WD_LF", CODEC, config=CONFIG)
    counts = [ENCODER_MODULUS - 300, ENCODER_MODULUS - 100, 100, 300, 100, ENCODER_MODULUS - 100]
    angles = []
    for count in counts:
        wheel.on_status(status(count))
        angles.append(wheel.position_rad)
    rad_per_tick = 2 * math.pi / CONFIG.encoder_ticks_per_wheel_rev
    assert angles == pytest.approx([t * rad_per_tick for t in (-300, -100, 100, 300, 100, -100)])
    assert unwrap_step(ENCODER_MODULUS - 1, 0) == 1
    assert unwrap_step(0, ENCODER_MODULUS - 1) == -1


def test_one_wheel_revolution_is_two_pi() -> None:
    wheel = WheelDrive("WD_LF", CODEC, config=RoverBusConfig(encoder_ticks_per_wheel_rev=4096))
    wheel.on_status(status(1000))
    wheel.on_status(status(1000 + 4096))
    assert wheel.position_rad == pytest.approx(2 * math.pi * (1 + 1000 / 4096))


def test_status_and_diagnostics_fill_the_sample() -> None:
    wheel = WheelDrive("WD_LF", CODEC, config=CONFIG)
    assert wheel.sample(valid=False).current_a is None
    wheel.on_status(status(0, velocity=-1.25, state=int(DriveState.ENABLED)))
    diag = {
        "current": 2.5,
        "temperature": 71.25,
        "bus_voltage": 23.9,
        "fault_overcurrent": 0,
        "fault_overtemp": 1,
        "fault_encoder": 0,
        "fault_undervoltage": 0,
        "fault_cmd_timeout": 0,
    }
    wheel.on_diag(decoded("WHEEL_DIAG_LF", diag))
    sample = wheel.sample(valid=True)
    assert (sample.velocity_rad_s, sample.enabled, sample.fault) == (-1.25, True, True)
    assert (sample.current_a, sample.temperature_c) == (2.5, 71.25)
    assert wheel.diag_faults == ("overtemp",)
    wheel.on_status(status(0, state=int(DriveState.TIMEOUT)))
    assert wheel.sample(valid=True).enabled is False


def test_imu_holds_the_last_trustworthy_tilt() -> None:
    imu = Imu()
    assert imu.sample(valid=False) is None
    imu.on_rate(decoded("IMU_RATE", {"rate_x": 0.1, "rate_y": -0.2, "rate_z": 0.3}))
    tilt = {"roll": 0.2, "pitch": -0.1, "temperature": 25.0, "accel_valid": 1}
    imu.on_tilt(decoded("IMU_TILT", tilt))
    imu.on_tilt(decoded("IMU_TILT", {**tilt, "roll": 1.0, "accel_valid": 0}))
    sample = imu.sample(valid=True)
    assert sample is not None
    assert (sample.rate_x_rad_s, sample.rate_y_rad_s, sample.rate_z_rad_s) == (0.1, -0.2, 0.3)
    assert (sample.roll_rad, sample.pitch_rad) == (0.2, -0.1)
    assert imu.tilt_valid is False


def monitor() -> NmtMaster:
    master = NmtMaster(CODEC, node_ids=NODE_IDS, heartbeat_timeout_cycles=30, cycle_period_s=0.02)
    master.configure()
    return master


def heartbeat(node: str, state: int, sequence: int = 0) -> Frame:
    return decoded(f"HEARTBEAT_{node}", {"nmt_state": state, "drive_enabled": 1}, sequence)


def emcy(node: str, code: int, sequence: int = 0) -> Frame:
    values = {"error_code": code, "error_register": 0x01, "info": -3.25}
    return decoded(f"EMCY_{node}", values, sequence)


def test_heartbeats_track_state_and_silence_in_cycles() -> None:
    mon = monitor()
    assert not mon.heartbeat_silent("WD_LF", cycle=0)
    mon.on_heartbeat(heartbeat("WD_LF", NmtState.OPERATIONAL), cycle=5)
    assert mon.nodes["WD_LF"].nmt_state == NmtState.OPERATIONAL
    assert mon.nodes["WD_LF"].drive_enabled
    assert not mon.heartbeat_silent("WD_LF", cycle=34)
    assert mon.heartbeat_silent("WD_LF", cycle=35)
    assert mon.heartbeat_silent("WD_LM", cycle=30)  # never heard since cycle 0
    events = mon.drain_events()
    assert [(e.kind, e.message) for e in events] == [("can.node_state", "WD_LF is OPERATIONAL")]
    assert events[0].time_s == pytest.approx(0.1)  # cycle 5 at 50 Hz
    assert mon.drain_events() == []


def test_emergencies_set_and_clear_the_fault() -> None:
    mon = monitor()
    mon.on_emcy(emcy("SD_RF", EmcyCode.COMMAND_TIMEOUT), cycle=10)
    faults = [mon.nodes["SD_RF"].fault]
    mon.on_emcy(emcy("SD_RF", 0x1234, 1), cycle=11)
    faults.append(mon.nodes["SD_RF"].fault)  # an unknown code is kept, by number
    mon.on_emcy(emcy("SD_RF", EmcyCode.NO_ERROR, 2), cycle=12)
    faults.append(mon.nodes["SD_RF"].fault)
    assert faults == ["COMMAND_TIMEOUT (register 0x01)", "EMCY_0x1234 (register 0x01)", None]
    assert mon.nodes["SD_RF"].emcy_count == 3
    events = mon.drain_events()
    assert [e.kind for e in events] == ["can.emcy", "can.emcy", "can.emcy_cleared"]
    assert all(e.spec in EMITS for e in events)
    assert events[0].data == {"node": "SD_RF", "code": 0x8250, "info": -3.25}


def test_fault_and_unknown_nmt_states_are_faults() -> None:
    mon = monitor()
    mon.on_heartbeat(heartbeat("IMU", NmtState.FAULT), cycle=1)
    assert mon.nodes["IMU"].fault == "NMT state FAULT"
    mon.on_heartbeat(heartbeat("IMU", 3, 1), cycle=2)
    assert mon.nodes["IMU"].fault == "unknown NMT state 3"
    assert [e.kind for e in mon.drain_events()] == ["can.node_fault_state", "can.node_state"]


def fault_of(mon: NmtMaster, node: str = "WD_RM") -> str | None:
    """The node's fault, read afresh (a function, so that no assert narrows it)."""
    return mon.nodes[node].fault


def test_a_node_that_leaves_the_commanded_state_unbidden_is_faulty_and_restarted() -> None:
    """A drive that reboots comes back PRE_OPERATIONAL: the pilot that sent START must see
    it (it refuses motion there), and the bus restarts it (drives stay off)."""
    mon = monitor()
    mon.on_heartbeat(heartbeat("WD_RM", NmtState.PRE_OPERATIONAL), cycle=0)
    mon.nmt_command(NmtCommand.START)
    mon.on_heartbeat(heartbeat("WD_RM", NmtState.PRE_OPERATIONAL, 1), cycle=1)
    assert fault_of(mon) is None  # START not acted on yet: no fault
    mon.on_heartbeat(heartbeat("WD_RM", NmtState.OPERATIONAL, 2), cycle=2)
    assert mon.drain_restarts() == []
    mon.drain_events()
    mon.on_heartbeat(heartbeat("WD_RM", NmtState.PRE_OPERATIONAL, 3), cycle=40)
    assert fault_of(mon) == "NMT state PRE_OPERATIONAL unbidden (commanded OPERATIONAL)"
    assert mon.drain_restarts() == ["WD_RM"]
    assert "can.node_left_state" in [e.kind for e in mon.drain_events()]
    mon.on_heartbeat(heartbeat("WD_RM", NmtState.PRE_OPERATIONAL, 4), cycle=41)
    assert mon.drain_restarts() == []  # asked once per episode
    mon.on_heartbeat(heartbeat("WD_RM", NmtState.OPERATIONAL, 5), cycle=42)
    assert fault_of(mon) is None
    mon.nmt_command(NmtCommand.STOP)  # commanded: no fault
    mon.on_heartbeat(heartbeat("WD_RM", NmtState.STOPPED, 6), cycle=43)
    assert fault_of(mon) is None
    assert mon.drain_restarts() == []
