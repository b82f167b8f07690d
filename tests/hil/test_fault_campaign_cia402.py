"""Fault campaign, drive cases on the CiA 402 profile: the real ``PilotService`` with
``drives.profile = "cia402"`` against the plant's emulated CiA 402 drives, each case
asserting the documented outcome (``docs/drives.md``, ``docs/faults.md``) and printing what
it measured. The rig and scenarios are the campaign's (``tests.support.fault_campaign``).

The sniffer on the bus decodes the CANopen frames with the ``canopen`` library from the
drives' EDS files (``CanopenWire``), independently of the pilot's drivers: the pilot's
receive PDOs (controlword + target velocity) as the drives get them, the EMCY frames.
The pilot-killed case needs the wall clock and separate processes:
``tests/e2e/test_process_faults_cia402.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import canopen
import pytest
from pymavlink.dialects.v20 import common as mavlink

from drivers.cia402.config import DEFAULT_NODE_IDS, packaged_eds
from drivers.cia402.drive import Cia402Drive
from drivers.cia402.rover_bus import Cia402RoverBus
from drivers.cia402.state_machine import State
from pilot.reaction_table import ReactionState
from pilot.types import Event
from tests.support.fault_campaign import (
    ARM,
    DEAD_END_S,
    DEAD_START_S,
    FRAME_FAULT_END_S,
    LOSSY_ANSWER_TIMEOUT_S,
    SHORT_ANSWER_TIMEOUT_S,
    Campaign,
    FaultEntry,
    campaign,
    every_frame,
    fly,
    moved_m,
    reached,
    scenario_with_faults,
)
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.plant.ecus.cia402_drive import Cia402WheelDrive

pytestmark = pytest.mark.sim

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
GOAL = (1.0, 0.0)
WHEELS = ("WD_LF", "WD_LM", "WD_LR", "WD_RF", "WD_RM", "WD_RR")
DRIVES = (*WHEELS, "SD_LF", "SD_RF")
NODES = (*DRIVES, "IMU")
CW_ENABLE_OPERATION = 0x0F


@dataclass(frozen=True)
class Command:
    """A wheel drive's receive PDO as the sniffer decoded it, in SYNC cycle ``cycle``."""

    cycle: int
    node: str
    controlword: int
    target_velocity: int


class CanopenWire:
    """The wheels' RPDOs and every drive's EMCY, decoded with ``canopen`` from the EDS."""

    def __init__(self, c: Campaign) -> None:
        self.c = c
        eds = str(packaged_eds("morca_wheel_drive.eds"))
        self._rpdo: dict[int, tuple[str, canopen.pdo.PdoMap]] = {}
        for name in WHEELS:
            node = canopen.RemoteNode(DEFAULT_NODE_IDS[name], eds)
            pdo = node.rpdo[1]
            pdo.cob_id = 0x200 + DEFAULT_NODE_IDS[name]
            pdo.clear()
            pdo.add_variable(0x6040)
            pdo.add_variable(0x60FF)
            self._rpdo[0x200 + DEFAULT_NODE_IDS[name]] = (name, pdo)
        self._emcy = {0x80 + i: name for name, i in DEFAULT_NODE_IDS.items() if name in DRIVES}
        self.commands: list[Command] = []
        self.emcy: list[tuple[int, str, int]] = []
        """(cycle, node, code) of every EMCY a drive sent."""
        self._cycle = -1

    def drain(self) -> None:
        while (msg := self.c.sniffer.recv(timeout=0.0)) is not None:
            frame_id = msg.arbitration_id
            if frame_id == 0x080:
                self._cycle += 1
            elif frame_id in self._rpdo:
                name, pdo = self._rpdo[frame_id]
                pdo.on_message(frame_id, bytearray(msg.data), msg.timestamp)
                control, target = pdo[0].raw, pdo[1].raw
                assert isinstance(control, int)
                assert isinstance(target, int)
                self.commands.append(Command(self._cycle, name, control, target))
            elif frame_id in self._emcy and len(msg.data) == 8:
                code = msg.data[0] | msg.data[1] << 8
                self.emcy.append((self._cycle, self._emcy[frame_id], code))

    def wheel_commands(self, cycles: range) -> list[Command]:
        self.drain()
        return [c for c in self.commands if c.cycle in cycles]


class DriveEvents:
    """Every event the rover bus reports (``drives.*``), recorded as the runtime drains them."""

    def __init__(self, c: Campaign) -> None:
        self.events: list[Event] = []
        rover = c.rig.service.rover
        drain = rover.drain_events

        def recording() -> list[Event]:
            drained = drain()
            self.events.extend(drained)
            return drained

        rover.drain_events = recording  # type: ignore[method-assign]

    def first(self, kind: str, *, after_s: float = -1.0) -> Event | None:
        return next((e for e in self.events if e.kind == kind and e.time_s > after_s), None)


def state_of(drive: Cia402Drive) -> State:
    """The drive's 402 state now (a function, so a check before the re-arm narrows nothing)."""
    return drive.state402


def test_a_silent_wheel_drive_stops_the_rover_until_an_operator_re_arms(tmp_path: Path) -> None:
    """WD_LM dead (hears and sends nothing) from 3.0 s to 3.4 s while driving to (1.2, 0).

    Outcome (as with rocky7): ``node_silent`` within 3 cycles, ``safe_stop`` the same
    cycle, every RPDO from then on with target velocity 0, then the controlword takes the
    drives to READY TO SWITCH ON (power off) once the wheels rest. WD_LM itself lost the
    pilot's heartbeat while dead: it quick-stopped on its own (its EMCY 0x8130 lost with
    its transceiver; the EMCY 0x0000 that clears it is heard once it is back). It answers
    again, the rover stays in SAFE_STOP; disarm + arm resumes the mission to the goal.
    Printed: detection cycles, cycles to power off.
    """
    faults: list[FaultEntry] = [
        {"kind": "dead_node", "target": "WD_LM", "start_s": DEAD_START_S, "end_s": DEAD_END_S}
    ]
    scenario = scenario_with_faults("fig11", faults, tmp_path)
    overrides = [f"cycle.answer_timeout_s={SHORT_ANSWER_TIMEOUT_S}"]
    with campaign(scenario, overrides=overrides, drives="cia402") as c:
        wire = CanopenWire(c)
        gcs, pilot = c.rig.gcs, c.rig.service.pilot
        fly(c, waypoints((1.2, 0.0)))
        silent = c.wait_for_event("node.silent")
        assert c.first("recovery.safe_stop").cycle == silent.cycle
        recovered = c.wait_for_event("node.recovered")
        c.rig.gcs.run_for(2.0)
        assert pilot.state is ReactionState.SAFE_STOP
        end = c.log[-1].cycle
        before = wire.wheel_commands(range(silent.cycle - 10, silent.cycle))
        assert any(cmd.target_velocity > 1000 for cmd in before)  # driving (~1.5 rad/s)
        after = wire.wheel_commands(range(silent.cycle, end + 1))
        assert after
        assert all(cmd.target_velocity == 0 for cmd in after)
        off = next(cmd for cmd in after if cmd.controlword & CW_ENABLE_OPERATION != 0x0F)
        assert all(
            cmd.controlword & CW_ENABLE_OPERATION != 0x0F
            for cmd in wire.wheel_commands(range(off.cycle + 1, end + 1))
        )
        # WD_LM quick-stopped on its own heartbeat consumer while dead (that EMCY was lost
        # with its transceiver) and cleared it when it heard the pilot again.
        lm = c.rig.plant.nodes.by_name("WD_LM")
        assert isinstance(lm, Cia402WheelDrive)
        assert lm.connection_losses == 1
        assert ("WD_LM", 0x0000) in {(node, code) for _, node, code in wire.emcy}
        # Arming again in SAFE_STOP is refused; disarm + arm resumes the mission.
        assert gcs.command(ARM, 1).result != ACCEPTED
        assert gcs.command(ARM, 0).result == ACCEPTED
        assert gcs.command(ARM, 1).result == ACCEPTED
        error_m = reached(c, (1.2, 0.0))
        assert error_m < 0.15
        print(
            f"\ncia402 silent node: node_silent at cycle {silent.cycle}, recovered at "
            f"{recovered.cycle}, power off at cycle {off.cycle}; goal within "
            f"{error_m * 1000:.0f} mm after re-arm"
        )


@pytest.mark.parametrize(
    "faults",
    [
        every_frame("drop_frames", probability=0.05, also=("SYNC",)),
        every_frame("delay_frames", probability=0.05, delay_s=0.02),
        every_frame("delay_frames", probability=0.05, delay_s=0.04),
    ],
    ids=["drop-5pct", "delay-1-cycle", "delay-2-cycles"],
)
def test_lost_or_late_frames_leave_the_mission_running_and_are_counted(
    tmp_path: Path, faults: list[FaultEntry]
) -> None:
    """5 % of every frame dropped (PDOs, heartbeats, SDO-free), or delayed by one or two
    cycles, from 1 s to 4 s of a 1 m MOVE_TO, on the CiA 402 profile.

    Outcome: the rover reaches the goal; every node has missing answers counted; every
    brief stop (``node_silent`` after 3 missed answers) resumed; none after the window.
    A PDO carries no SYNC echo, so a late one counts as an answer of the cycle it lands in
    (its values one cycle old) where rocky7 counts it late. Printed: faulted, missing.
    """
    scenario = scenario_with_faults("fig11", faults, tmp_path)
    overrides = [f"cycle.answer_timeout_s={LOSSY_ANSWER_TIMEOUT_S}"]
    with campaign(scenario, overrides=overrides, drives="cia402") as c:
        fly(c, waypoints(GOAL))
        error_m = reached(c, GOAL, timeout_s=90.0)
        assert error_m < 0.15
        applied = dict(c.rig.plant.counters.faults_applied)
        counters = c.rig.service.rover.node_counters
        assert all(counters[n].missing_answers > 0 for n in NODES), {
            n: counters[n].missing_answers for n in NODES
        }
        stops = [r for r in c.log if "recovery.safe_stop" in r.kinds]
        resumed = [r for r in c.log if "recovery.safe_stop_over" in r.kinds]
        assert len(resumed) == len(stops)
        assert not [r for r in stops if r.sim_time_s > FRAME_FAULT_END_S + 0.1]
        missing = {n: counters[n].missing_answers for n in NODES}
        print(f"\ncia402 {applied}: missing {missing}; {len(stops)} brief stops; {error_m:.3f} m")


def test_a_drive_fault_sends_emcy_stops_the_rover_and_is_reset_on_re_arm(
    tmp_path: Path,
) -> None:
    """400 W of extra heat into WD_LM's winding from 1.0 s to 1.4 s of a 1 m MOVE_TO.

    Outcome: the drive trips its over-temperature (100 °C): FAULT, EMCY 0x4310 decoded as
    ``drives.emcy`` ("excess temperature drive"); the pilot stops the rover safely
    (``node_fault``, SAFE_STOP). Once the winding has cooled under 85 °C the drive clears
    its emergency (EMCY 0x0000) but stays in FAULT; the operator's disarm + arm sends the
    fault reset (``drives.fault_reset``), the drive comes back OPERATION ENABLED and the
    rover reaches the goal. Printed: trip time, time to the reset, goal error.
    """
    faults: list[FaultEntry] = [
        {
            "kind": "overheat",
            "target": "WD_LM",
            "start_s": 1.0,
            "end_s": 1.4,
            "extra_heat_w": 400.0,
        }
    ]
    with campaign(scenario_with_faults("fig11", faults, tmp_path), drives="cia402") as c:
        wire = CanopenWire(c)
        drive_events = DriveEvents(c)
        gcs, pilot = c.rig.gcs, c.rig.service.pilot
        fly(c, waypoints(GOAL))
        fault = c.wait_for_event("node.fault")
        emcy = drive_events.first("drives.emcy")
        assert emcy is not None
        assert "excess temperature" in emcy.message
        assert "recovery.safe_stop" in fault.kinds
        assert 0 <= fault.sim_time_s - emcy.time_s <= 0.02 + 1e-9
        gcs.wait_until(lambda: drive_events.first("drives.emcy_cleared") is not None, timeout_s=120)
        cleared = drive_events.first("drives.emcy_cleared")
        assert cleared is not None
        rover = c.rig.service.rover
        assert isinstance(rover, Cia402RoverBus)
        drive = rover.drive("WD_LM")
        assert state_of(drive) is State.FAULT  # latched until reset
        gcs.wait_until(lambda: pilot.monitors.nodes.unhealthy == (), timeout_s=60.0)
        assert pilot.state is ReactionState.SAFE_STOP
        assert drive_events.first("drives.fault_reset") is None  # never while armed
        assert gcs.command(ARM, 0).result == ACCEPTED
        assert gcs.command(ARM, 1).result == ACCEPTED
        gcs.wait_until(lambda: drive_events.first("drives.fault_reset") is not None)
        reset = drive_events.first("drives.fault_reset")
        assert reset is not None
        error_m = reached(c, GOAL, timeout_s=120.0)
        assert error_m < 0.15
        assert state_of(drive) is State.OPERATION_ENABLED
        wire.drain()
        codes = [code for _, node, code in wire.emcy if node == "WD_LM"]
        assert codes[:2] == [0x4310, 0x0000]
        stopped_m = moved_m(c, fault.sim_time_s + 1.0, cleared.time_s)
        assert stopped_m < 0.01
        print(
            f"\ncia402 drive fault: EMCY 0x4310 at {emcy.time_s:.2f} s, safe stop at "
            f"{fault.sim_time_s:.2f} s, cleared at {cleared.time_s:.2f} s, reset at "
            f"{reset.time_s:.2f} s on re-arm; goal within {error_m * 1000:.0f} mm"
        )


def test_corrupted_commands_are_taken_without_e2e_and_the_pilot_stops_safely(
    tmp_path: Path,
) -> None:
    """Every RPDO to WD_LF corrupted (one bit flipped) from 1 s, the same fault that rocky7's
    CRC-8 rejects (``test_fault_campaign_bus``).

    Outcome: CiA 402 has no E2E protection: the drive acts on what it receives. What keeps
    the rover safe is the drive's own limits and the pilot's check of every transition
    against the statusword: a corrupted controlword takes the drive out of OPERATION
    ENABLED, the pilot sees it in the next statusword (``drives.fault``, ``node_fault``)
    and stops the rover safely. Printed: corrupted frames, cycles to the safe stop, the
    most the rover moved meanwhile.
    """
    faults: list[FaultEntry] = [{"kind": "corrupt_frames", "target": "RPDO1_WD_LF", "start_s": 1.0}]
    with campaign(scenario_with_faults("fig11", faults, tmp_path), drives="cia402") as c:
        fly(c, waypoints(GOAL))
        stop = c.wait_for_event("recovery.safe_stop")
        c.rig.gcs.run_for(2.0)
        corrupted = c.rig.plant.counters.faults_applied.get("corrupt_frames", 0)
        assert corrupted > 0
        assert any(k in ("drives.fault", "node.fault") for r in c.log for k in r.kinds)
        assert c.rig.service.pilot.state is ReactionState.SAFE_STOP
        cycles = stop.cycle - round(1.0 / 0.02)
        moved = moved_m(c, 1.0, stop.sim_time_s)
        print(
            f"\ncia402 corrupted RPDOs: {corrupted} corrupted; safe stop {cycles} cycles "
            f"after the first, having moved {moved * 1000:.0f} mm since"
        )
