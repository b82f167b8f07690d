"""Lifecycle: motion commands are refused unless ACTIVE; transitions follow the table."""

from __future__ import annotations

import math
import uuid
from collections.abc import Iterator

import can
import pytest

from drivers.bus_config import BusConfig, open_bus
from drivers.codec import Codec, Frame
from drivers.lifecycle import TRANSITIONS, Lifecycle, LifecycleError, LifecycleState, NotActiveError
from drivers.nmt_master import NmtMaster
from drivers.protocol import NODE_IDS, NmtCommand
from drivers.rover_bus import RoverBus
from drivers.rover_config import RoverBusConfig
from drivers.steering_drive import SteeringDrive
from drivers.wheel_drive import WheelDrive
from pilot.types import Setpoints

CODEC = Codec.load()
CONFIG = RoverBusConfig()
S = LifecycleState


class Probe(Lifecycle):
    def __init__(self) -> None:
        super().__init__("probe")
        self.hooks: list[str] = []

    def _on_configure(self) -> None:
        self.hooks.append("configure")

    def _on_activate(self) -> None:
        self.hooks.append("activate")

    def _on_deactivate(self) -> None:
        self.hooks.append("deactivate")

    def _on_finalize(self) -> None:
        self.hooks.append("finalize")


def test_transitions_follow_the_table_and_call_hooks() -> None:
    probe = Probe()
    probe.configure()
    probe.activate()
    probe.deactivate()
    probe.activate()
    probe.finalize()
    assert probe.state is S.FINALIZED
    assert probe.hooks == ["configure", "activate", "deactivate", "activate", "finalize"]


@pytest.mark.parametrize("state", list(LifecycleState))
@pytest.mark.parametrize("transition", ["configure", "activate", "deactivate", "finalize"])
def test_transitions_outside_the_table_raise(state: LifecycleState, transition: str) -> None:
    probe = Probe()
    probe._state = state
    if (transition, state) in TRANSITIONS:
        getattr(probe, transition)()
        assert probe.state is TRANSITIONS[(transition, state)]
    else:
        with pytest.raises(LifecycleError, match=f"cannot {transition} from {state.value}"):
            getattr(probe, transition)()
        assert probe.state is state


def drive_in(state: LifecycleState) -> WheelDrive:
    drive = WheelDrive("WD_LF", CODEC, config=CONFIG)
    drive._state = state
    return drive


@pytest.mark.parametrize("state", [S.UNCONFIGURED, S.INACTIVE, S.FINALIZED])
def test_motion_commands_are_refused_unless_active(state: LifecycleState) -> None:
    wheel = drive_in(state)
    steer = SteeringDrive("SD_LF", CODEC, config=CONFIG)
    steer._state = state
    with pytest.raises(
        NotActiveError, match=f"WD_LF: velocity command refused: driver is {state.value}"
    ):
        wheel.velocity_command(0.5)
    with pytest.raises(NotActiveError, match="SD_LF: steering command refused"):
        steer.angle_command(0.1)


def test_idle_commands_need_a_configured_driver() -> None:
    assert isinstance(CODEC.decode(drive_in(S.INACTIVE).idle_command()), Frame)
    for state in (S.UNCONFIGURED, S.FINALIZED):
        with pytest.raises(LifecycleError, match="idle command refused"):
            drive_in(state).idle_command()


def test_active_commands_carry_a_rolling_counter_and_crc() -> None:
    wheel = drive_in(S.ACTIVE)
    frames = [CODEC.decode(wheel.velocity_command(0.25)) for _ in range(18)]
    assert all(isinstance(f, Frame) for f in frames)
    counters = [f.sequence for f in frames if isinstance(f, Frame)]
    assert counters == [*range(16), 0, 1]
    first = frames[0]
    assert isinstance(first, Frame)
    assert first.signals == {"mode": 1, "velocity_target": 0.25}


def test_commands_are_clipped_to_the_limits_and_nan_refused() -> None:
    wheel = drive_in(S.ACTIVE)
    frame = CODEC.decode(wheel.velocity_command(-50.0))
    assert isinstance(frame, Frame)
    assert frame.signals["velocity_target"] == -CONFIG.max_wheel_velocity_rad_s
    assert wheel.saturated_commands == 1
    with pytest.raises(ValueError, match="not finite"):
        wheel.velocity_command(math.nan)
    steer = SteeringDrive("SD_RF", CODEC, config=CONFIG)
    steer.configure()
    steer.activate()
    frame = CODEC.decode(steer.angle_command(2.0))
    assert isinstance(frame, Frame)
    assert frame.signals["angle_target"] == pytest.approx(CONFIG.max_steer_angle_rad)


def test_nmt_enable_drives_needs_active_but_safe_commands_do_not() -> None:
    monitor = NmtMaster(CODEC, node_ids=NODE_IDS, heartbeat_timeout_cycles=30, cycle_period_s=0.02)
    monitor.configure()
    with pytest.raises(NotActiveError, match="NMT ENABLE_DRIVES refused"):
        monitor.nmt_command(NmtCommand.ENABLE_DRIVES)
    for command in (
        NmtCommand.START,
        NmtCommand.STOP,
        NmtCommand.DISABLE_DRIVES,
        NmtCommand.RESET_NODE,
    ):
        frame = CODEC.decode(monitor.nmt_command(command, node="SD_RF"))
        assert isinstance(frame, Frame)
        assert frame.signals == {"command": int(command), "node_id": 8}
    monitor.activate()
    frame = CODEC.decode(monitor.nmt_command(NmtCommand.ENABLE_DRIVES))
    assert isinstance(frame, Frame)
    assert frame.signals["node_id"] == 0


@pytest.fixture
def buses() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    channel = f"lifecycle-{uuid.uuid4().hex[:8]}"
    pilot, listener = (
        open_bus(BusConfig("virtual", channel)),
        open_bus(BusConfig("virtual", channel)),
    )
    try:
        yield pilot, listener
    finally:
        pilot.shutdown()
        listener.shutdown()


def received(bus: can.BusABC) -> list[can.Message]:
    frames = []
    while (msg := bus.recv(timeout=0.0)) is not None:
        frames.append(msg)
    return frames


def test_rover_bus_sends_nothing_when_motion_is_refused(
    buses: tuple[can.BusABC, can.BusABC],
) -> None:
    pilot, listener = buses
    rover = RoverBus(pilot, codec=CODEC)
    moving = Setpoints((1.0,) * 6, (0.1,) * 2, drive_enabled=True)
    with pytest.raises(LifecycleError):
        rover.send_setpoints(Setpoints.stop())  # not even configured
    rover.configure()
    with pytest.raises(NotActiveError):
        rover.send_setpoints(moving)
    assert received(listener) == []
    rover.send_setpoints(Setpoints.stop())
    idle = [CODEC.decode(m) for m in received(listener)]
    assert [f.name for f in idle if isinstance(f, Frame)] == [
        *(f"WHEEL_CMD_{n}" for n in ("LF", "LM", "LR", "RF", "RM", "RR")),
        "STEER_CMD_LF",
        "STEER_CMD_RF",
    ]
    assert all(isinstance(f, Frame) and f.signals["mode"] == 0 for f in idle)
    rover.activate()
    assert [CODEC.decode(m).name for m in received(listener)] == ["NMT"]
    rover.send_setpoints(moving)
    assert len(received(listener)) == 8
    rover.finalize()  # stops the wheels and disables the drives first
    last = [CODEC.decode(m) for m in received(listener)]
    assert [f.name for f in last if isinstance(f, Frame)][-1] == "NMT"
    assert all(f.signals["mode"] == 0 for f in last[:-1] if isinstance(f, Frame))
    assert rover.state is S.FINALIZED
    with pytest.raises(LifecycleError):
        rover.send_setpoints(Setpoints.stop())


def test_setpoints_of_the_wrong_shape_are_refused(buses: tuple[can.BusABC, can.BusABC]) -> None:
    rover = RoverBus(buses[0], codec=CODEC)
    rover.configure()
    with pytest.raises(ValueError, match="6 wheel velocities and 2 steering angles"):
        rover.send_setpoints(Setpoints((0.0,) * 4, (0.0,) * 2, drive_enabled=False))
