"""Disarming and stopping the service stop the wheels first (DESIGN §10), on the plant.

An idle (de-energised) drive lets its wheel coast, so releasing the drives of a moving
rover lets it roll on: these tests found the runtime doing that. The runtime now brakes
(zero velocity, drives energised) until every wheel is at rest, and only then sends the
idle commands and NMT DISABLE_DRIVES; stopping the service does the same before NMT STOP.
The rover's motion is judged on the plant's ground truth; the frames on a recorder bus
on the same python-can ``virtual`` channel, decoded with the DBC codec.
"""

from __future__ import annotations

import gc
import math
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import can
import pytest
from pymavlink.dialects.v20 import common as mavlink

from drivers.codec import Codec, Frame
from drivers.drive_power import WHEEL_REST_RAD_S
from drivers.lifecycle import LifecycleState
from drivers.protocol import NmtCommand, WheelMode
from gateway.config import load_config
from gateway.runtime import PilotService
from tests.support.service_rig import moved_m, service_rig, speed_m_s
from tests.support.waiting import wait_until
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.harness.in_process import InProcessRig

pytestmark = pytest.mark.sim

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


@contextmanager
def recorder(rig: InProcessRig) -> Iterator[can.BusABC]:
    bus = can.Bus(interface="virtual", channel=rig.channel)
    try:
        yield bus
    finally:
        bus.shutdown()


def frames(bus: can.BusABC) -> list[Frame]:
    codec, out = Codec.load(), []
    while (msg := bus.recv(timeout=0.0)) is not None:
        decoded = codec.decode(msg)
        assert isinstance(decoded, Frame), decoded  # the pilot sends only valid frames
        out.append(decoded)
    return out


def chunks(items: list[Frame], size: int) -> list[list[Frame]]:
    return [items[i : i + size] for i in range(0, len(items), size)]


def nmt(frame: Frame) -> NmtCommand | None:
    return NmtCommand(int(frame.signals["command"])) if frame.name == "NMT" else None


def driving(rig: InProcessRig) -> None:
    gcs = rig.gcs
    gcs.hello()
    assert gcs.upload(waypoints((5.0, 0.0))).type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(ARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
    rig.gcs.run_for(2.0)
    assert speed_m_s(rig, 0.5) == pytest.approx(0.1, rel=0.15)


def test_disarm_brakes_to_rest_before_the_drives_are_released() -> None:
    with service_rig("fig11") as rig:
        driving(rig)
        with recorder(rig) as bus:
            assert rig.gcs.command(ARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
            rig.gcs.wait_until(lambda: rig.service.rover.state is LifecycleState.INACTIVE)
            released = len(rig.recording.truth) - 1
            assert speed_m_s(rig, 0.1) < 0.005  # at rest when the drives were released
            rig.gcs.run_for(2.0)
            assert moved_m(rig, released) < 0.002  # and it stays there
            sent = frames(bus)
        disable = next(i for i, f in enumerate(sent) if nmt(f) is NmtCommand.DISABLE_DRIVES)
        *commands, released_group = chunks(
            [f for f in sent[:disable] if f.name.startswith("WHEEL_CMD")], 6
        )
        assert {f.signals["mode"] for f in released_group} == {WheelMode.IDLE}
        braking = commands[-10:]  # at least 10 cycles (0.2 s) braking at zero velocity first
        assert {(f.signals["mode"], f.signals["velocity_target"]) for c in braking for f in c} == {
            (WheelMode.VELOCITY, 0.0)
        }


def test_stopping_the_service_brakes_then_leaves_zero_commands_and_nmt_stop_last() -> None:
    with service_rig("fig11") as rig:
        driving(rig)
        with recorder(rig) as bus:
            stop = threading.Event()
            stop.set()  # what SIGTERM does in `morca pilot`
            rig.gcs.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)  # read while braking
            rig.service.run(stop)
            assert rig.service.rover.state is LifecycleState.FINALIZED
            gcs = rig.gcs

            def acked() -> bool:
                gcs.collect()
                return any(m.get_type() == "COMMAND_ACK" for m in gcs.inbox)

            wait_until(acked)
            ack = next(m for m in gcs.inbox if m.get_type() == "COMMAND_ACK")
            assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # no re-arming now
            assert speed_m_s(rig, 0.1) < 0.005
            sent = frames(bus)
            assert nmt(sent[-1]) is NmtCommand.STOP
            assert nmt(sent[-2]) is NmtCommand.DISABLE_DRIVES
            idle = sent[-10:-2]
            assert [f.name for f in idle] == [
                *(f"WHEEL_CMD_{w}" for w in ("LF", "LM", "LR", "RF", "RM", "RR")),
                "STEER_CMD_LF",
                "STEER_CMD_RF",
            ]
            assert all(f.signals["mode"] == 0 for f in idle)  # IDLE, zero
            assert all(f.signals.get("velocity_target", 0.0) == 0.0 for f in idle)
            # After the service has gone the plant still runs physics on SYNC: the
            # rover, released at rest, does not roll away.
            codec, last_sync = Codec.load(), [f.sequence for f in sent if f.name == "SYNC"][-1]
            at_stop = rig.plant.truth().pose
            start_s = rig.plant.sim_time_s
            for k in range(1, 51):
                bus.send(codec.encode("SYNC", {}, sequence=last_sync + k))
            wait_until(lambda: rig.plant.sim_time_s >= start_s + 0.99)
            later = rig.plant.truth().pose
            assert math.hypot(later.x_m - at_stop.x_m, later.y_m - at_stop.y_m) < 0.002


def test_a_cycle_that_fails_mid_drive_still_brakes_before_the_drives_are_released(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Any exception in a cycle (a pilot bug, a link error) ends the service: the wheels
    must be brought to rest on the way out, not released to coast (found in review)."""
    with service_rig("fig11") as rig:
        driving(rig)
        service = rig.service

        def broken(*args: object, **kwargs: object) -> object:
            raise RuntimeError("injected pilot failure")

        monkeypatch.setattr(service.pilot, "step", broken)
        with recorder(rig) as bus:
            with pytest.raises(RuntimeError, match="injected pilot failure"):
                service.run(threading.Event())
            assert service.rover.state is LifecycleState.FINALIZED
            sent = frames(bus)
        disable = next(i for i, f in enumerate(sent) if nmt(f) is NmtCommand.DISABLE_DRIVES)
        wheel_commands = [f for f in sent[:disable] if f.name.startswith("WHEEL_CMD")]
        *braking, released = chunks(wheel_commands, 6)
        assert {f.signals["mode"] for f in released} == {WheelMode.IDLE}
        assert braking, "no braking cycle before the drives were released"
        assert {(f.signals["mode"], f.signals["velocity_target"]) for c in braking for f in c} == {
            (WheelMode.VELOCITY, 0.0)
        }
        assert nmt(sent[-1]) is NmtCommand.STOP
        # The drives' own measurements: every wheel at rest when they were released.
        last_status = [f for f in sent[:disable] if f.name.startswith("WHEEL_STATUS")][-6:]
        assert len(last_status) == 6
        assert all(abs(f.signals["velocity"]) < WHEEL_REST_RAD_S for f in last_status)


@pytest.mark.parametrize(("clock", "frozen"), [("wall", True), ("lockstep", False)])
def test_a_wall_clock_service_freezes_its_heap_while_it_runs(clock: str, frozen: bool) -> None:
    """A full garbage collection over the set-up heap costs several cycles at 50 Hz, so a
    wall-clock service freezes what it set up (``gc.freeze``) and unfreezes it at stop."""
    assert gc.get_freeze_count() == 0
    bus = can.Bus(interface="virtual", channel=f"freeze-{clock}")
    overrides = ['mavlink.signing="off"', 'mavlink.address="udpin:127.0.0.1:0"']
    config = load_config(None, overrides=[*overrides, f'cycle.clock="{clock}"'])
    service = PilotService(config, bus=bus, zenoh=False)
    try:
        service.start()
        assert (gc.get_freeze_count() > 0) is frozen
    finally:
        service.stop()
        bus.shutdown()
    assert gc.get_freeze_count() == 0
