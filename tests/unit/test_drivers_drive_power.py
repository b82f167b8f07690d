"""Drive power on a real ``RoverBus`` (python-can ``virtual``): energise while the setpoints
ask, brake with the drives on until the wheels rest, only then release them."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import can
import pytest

from drivers.bus_config import BusConfig, open_bus
from drivers.codec import Codec, Frame
from drivers.drive_power import BRAKE_HOLD_S, BRAKE_TIMEOUT_S, WHEEL_REST_RAD_S, DrivePower
from drivers.lifecycle import LifecycleState
from drivers.protocol import NmtCommand
from drivers.rover_bus import RoverBus
from pilot.types import Samples, Setpoints, SteerSample, WheelSample

CODEC = Codec.load()
DT_S = 0.02
DRIVE = Setpoints((2.0,) * 6, (0.3, 0.25), drive_enabled=True)
RELEASE = Setpoints.stop(6, 2)


def samples(velocity_rad_s: float, *, valid: bool = True) -> Samples:
    return Samples(
        cycle=0,
        wheels=tuple(WheelSample(0.0, velocity_rad_s, valid=valid) for _ in range(6)),
        steers=(SteerSample(0.3), SteerSample(0.25)),
        imu=None,
    )


@pytest.fixture
def rig() -> Iterator[tuple[RoverBus, can.BusABC]]:
    channel = f"drive-power-{uuid.uuid4().hex[:8]}"
    pilot, listener = (
        open_bus(BusConfig("virtual", channel)),
        open_bus(BusConfig("virtual", channel)),
    )
    rover = RoverBus(pilot, codec=CODEC)
    rover.configure()
    try:
        yield rover, listener
    finally:
        pilot.shutdown()
        listener.shutdown()


def nmt_sent(listener: can.BusABC) -> list[NmtCommand]:
    commands = []
    while (msg := listener.recv(timeout=0.0)) is not None:
        frame = CODEC.decode(msg)
        if isinstance(frame, Frame) and frame.name == "NMT":
            commands.append(NmtCommand(int(frame.signals["command"])))
    return commands


def state(rover: RoverBus) -> LifecycleState:
    return rover.state


def brake_until_released(power: DrivePower, wheels: Samples, *, start_s: float) -> float:
    """Cycle with setpoints that ask for no power until the drives are released; the
    braking time in s (every cycle until then must brake: zero velocity, drives on)."""
    for k in range(1, 1000):
        now_s = start_s + k * DT_S
        sent = power.setpoints(RELEASE, wheels, now_s)
        if sent is None:
            return now_s - start_s
        assert sent == Setpoints((0.0,) * 6, DRIVE.steer_angle_rad, drive_enabled=True)
    raise AssertionError("the drives were never released")


def test_setpoints_that_ask_for_power_energise_the_drives(
    rig: tuple[RoverBus, can.BusABC],
) -> None:
    rover, listener = rig
    power = DrivePower(rover)
    assert power.setpoints(RELEASE, samples(0.0), 0.0) == RELEASE  # inactive: nothing to do
    assert state(rover) is LifecycleState.INACTIVE
    assert power.setpoints(DRIVE, samples(0.0), DT_S) == DRIVE
    assert state(rover) is LifecycleState.ACTIVE
    assert nmt_sent(listener) == [NmtCommand.ENABLE_DRIVES]


def test_the_drives_brake_until_every_wheel_rests_for_the_hold_time(
    rig: tuple[RoverBus, can.BusABC],
) -> None:
    rover, listener = rig
    power = DrivePower(rover)
    power.setpoints(DRIVE, samples(2.0), 0.0)
    nmt_sent(listener)
    braked_s = brake_until_released(power, samples(WHEEL_REST_RAD_S / 2), start_s=0.0)
    # at rest from the first braking cycle (DT_S), released once held (+ one cycle of rounding)
    assert BRAKE_HOLD_S - 1e-9 <= braked_s - DT_S <= BRAKE_HOLD_S + DT_S
    assert state(rover) is LifecycleState.INACTIVE
    assert nmt_sent(listener) == [NmtCommand.DISABLE_DRIVES]


@pytest.mark.parametrize(
    "wheels", [samples(WHEEL_REST_RAD_S), samples(0.0, valid=False)], ids=["turning", "silent"]
)
def test_wheels_that_turn_or_do_not_answer_are_released_at_the_brake_timeout(
    rig: tuple[RoverBus, can.BusABC], wheels: Samples
) -> None:
    rover, _ = rig
    power = DrivePower(rover)
    power.setpoints(DRIVE, samples(2.0), 0.0)
    braked_s = brake_until_released(power, wheels, start_s=0.0)
    assert BRAKE_TIMEOUT_S - 1e-9 <= braked_s - DT_S <= BRAKE_TIMEOUT_S + DT_S
    assert state(rover) is LifecycleState.INACTIVE


def test_asking_for_power_again_while_braking_starts_the_braking_afresh(
    rig: tuple[RoverBus, can.BusABC],
) -> None:
    rover, _ = rig
    power = DrivePower(rover)
    power.setpoints(DRIVE, samples(2.0), 0.0)
    for k in range(1, 50):
        power.setpoints(RELEASE, samples(1.0), k * DT_S)
    assert power.setpoints(DRIVE, samples(1.0), 1.0) == DRIVE
    braked_s = brake_until_released(power, samples(1.0), start_s=1.0)
    assert BRAKE_TIMEOUT_S - 1e-9 <= braked_s - DT_S <= BRAKE_TIMEOUT_S + DT_S


def test_setpoints_that_release_now_release_turning_drives_without_braking(
    rig: tuple[RoverBus, can.BusABC],
) -> None:
    """Drives that do not obey (``drive.disobeyed``) cannot be braked by command."""
    rover, listener = rig
    power = DrivePower(rover)
    assert power.setpoints(DRIVE, samples(2.0), 0.0) == DRIVE
    nmt_sent(listener)
    sent = power.setpoints(
        Setpoints((0.0,) * 6, (0.0, 0.0), drive_enabled=False, release_now=True),
        samples(-8.0),
        DT_S,
    )
    assert sent is None
    assert state(rover) is LifecycleState.INACTIVE
    assert NmtCommand.DISABLE_DRIVES in nmt_sent(listener)


def test_wheels_turning_while_the_drives_are_idle_are_braked_then_released(
    rig: tuple[RoverBus, can.BusABC],
) -> None:
    """A pilot restarted while the rover rolled on finds its drives idle and the wheels
    turning: it energises them and brakes (zero velocity, steering held where it is)
    until they rest, then releases them; wheels at rest leave idle drives idle."""
    rover, _listener = rig
    power = DrivePower(rover)
    assert power.setpoints(RELEASE, samples(0.0), 0.0) == RELEASE
    assert state(rover) is not LifecycleState.ACTIVE
    turning = samples(4.0)
    sent = power.setpoints(RELEASE, turning, DT_S)
    assert sent == Setpoints((0.0,) * 6, DRIVE.steer_angle_rad, drive_enabled=True)
    assert state(rover) is LifecycleState.ACTIVE
    braked_s = brake_until_released(power, samples(0.0), start_s=DT_S)
    assert BRAKE_HOLD_S <= braked_s <= BRAKE_HOLD_S + 3 * DT_S  # held at rest, then released
    assert state(rover) is not LifecycleState.ACTIVE
