"""Fault campaign, bus faults: the real ``PilotService`` against the real plant
with a fault plan injected at the plant's edge of the bus (``vcan_sim.plant.faults``), each case
asserting the documented outcome (``docs/faults.md``) and printing what it measured.

The rig is ``tests.support.fault_campaign`` (``service_rig`` in lockstep on a python-can
``virtual`` channel, with a *sniffer* on that channel decoding every frame both sides put
on the wire), so "zero commands, drives disabled" is judged on the bus, not on the
pilot's intent. Faults
are written into a copy of a shipped scenario as ``[[faults]]`` entries, the documented
way to give them (``docs/plant.md``). Stereo is off (no rocks on fig11); sim time moves
only while the ground station waits.

In lockstep a missing answer makes the service wait ``cycle.answer_timeout_s`` of wall
time; the cases with silent or dropped frames lower it from the rig's 5 s to
``SHORT_ANSWER_TIMEOUT_S`` so they stay short. A late plant thread then shows as a late
answer (counted), never as a wrong value.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from drivers.codec import Frame, Rejection
from drivers.protocol import NmtCommand, WheelMode
from pilot.reaction_table import ReactionState
from tests.support.fault_campaign import (
    ARM,
    DEAD_END_S,
    DEAD_START_S,
    FRAME_FAULT_END_S,
    FRAME_FAULT_START_S,
    LOSSY_ANSWER_TIMEOUT_S,
    NODES,
    SHORT_ANSWER_TIMEOUT_S,
    WHEEL_CMDS,
    FaultEntry,
    campaign,
    every_frame,
    fly,
    moved_m,
    nmt_frames,
    scenario_with_faults,
    wheel_commands,
)
from tests.support.waiting import wait_until
from vcan_sim.harness.ground_station import waypoints

pytestmark = pytest.mark.sim


def _handled(rejected: Mapping[str, int], on_wire: int) -> bool:
    """Whether a drive has rejected every corrupted command the wire carried."""
    return rejected["bad_crc"] >= on_wire


# --- a wheel drive goes silent ------------------------------------------------------------

GOAL = (1.0, 0.0)
CREEP_LIMIT_M_S = 0.005
"""A stopped rover: under 5 % of cruise speed (drives off, wheels coasting)."""


def test_a_silent_wheel_drive_stops_the_rover_until_an_operator_re_arms(tmp_path: Path) -> None:
    """WD_LM dead (hears and sends nothing) from 3.0 s to 3.4 s while driving to (1.2, 0).

    Outcome: ``node_silent`` within 3 cycles of its last answer (measured: 3); the same
    cycle every WHEEL_CMD on the wire is zero, then NMT DISABLE_DRIVES once the wheels
    rest and IDLE commands; STATUSTEXT and a zenoh ``events`` message. The node answers
    again (``node_recovered``) but the rover stays put in SAFE_STOP; arming there is
    refused; disarm + arm resumes the mission to the goal. Printed: detection cycles,
    cycles to drives off, stopping distance.
    """
    faults: list[FaultEntry] = [
        {"kind": "dead_node", "target": "WD_LM", "start_s": DEAD_START_S, "end_s": DEAD_END_S}
    ]
    scenario = scenario_with_faults("fig11", faults, tmp_path)
    overrides = [f"cycle.answer_timeout_s={SHORT_ANSWER_TIMEOUT_S}"]
    with campaign(scenario, overrides=overrides, with_zenoh=True) as c:
        gcs, pilot = c.rig.gcs, c.rig.service.pilot
        fly(c, waypoints((1.2, 0.0)))
        silent = c.wait_for_event("node.silent")
        assert c.first("recovery.safe_stop").cycle == silent.cycle
        recovered = c.wait_for_event("node.recovered")
        c.rig.gcs.run_for(2.0)  # the node is back: the rover must stay stopped
        assert pilot.state is ReactionState.SAFE_STOP
        stopped_until_s = c.rig.plant.sim_time_s

        # Detection: cycles from the node's last answer to the event.
        last_answer = max(s.cycle for s in c.frames("WHEEL_STATUS_LM") if s.cycle < silent.cycle)
        detection_cycles = silent.cycle - last_answer
        assert 1 <= detection_cycles <= 3
        # From the detecting cycle on: zero velocity, then drives disabled, then IDLE.
        end = c.log[-1].cycle
        commands = wheel_commands(c, range(silent.cycle, end + 1))
        assert commands
        assert all(f.signals["velocity_target"] == 0.0 for f in commands)
        disabled = [s for s in nmt_frames(c, NmtCommand.DISABLE_DRIVES) if s.cycle >= silent.cycle]
        assert disabled, "the drives were never disabled"
        off_cycle = disabled[0].cycle
        after_off = wheel_commands(c, range(off_cycle + 1, end + 1))
        assert after_off
        assert all(f.signals["mode"] == WheelMode.IDLE for f in after_off)
        assert not [s for s in nmt_frames(c, NmtCommand.ENABLE_DRIVES) if s.cycle > silent.cycle]
        # The rover stopped and stayed stopped after the node came back (with the drives
        # off only the gearbox's drag holds the wheels): a creep bounded here, reported.
        stop_distance_m = moved_m(c, silent.sim_time_s, recovered.sim_time_s)
        creep_m_s = moved_m(c, recovered.sim_time_s, stopped_until_s) / (
            stopped_until_s - recovered.sim_time_s
        )
        assert creep_m_s < CREEP_LIMIT_M_S
        # Reported to the operators on both links.
        texts = c.statustexts()
        assert any("WD_LM silent" in t for t in texts), texts
        assert any(t.startswith("recovery.safe_stop") for t in texts), texts
        wait_until(lambda: {"node.silent", "recovery.safe_stop"} <= set(c.zenoh_kinds()))

        # Arming again in SAFE_STOP is refused; disarm + arm resumes the mission.
        assert gcs.command(ARM, 1).result != mavlink.MAV_RESULT_ACCEPTED
        assert pilot.state is ReactionState.SAFE_STOP
        assert gcs.command(ARM, 0).result == mavlink.MAV_RESULT_ACCEPTED
        assert gcs.command(ARM, 1).result == mavlink.MAV_RESULT_ACCEPTED
        assert gcs.wait("MISSION_ITEM_REACHED", timeout_s=60.0).seq == 0
        last = c.rig.recording.truth[-1]
        assert math.hypot(last.x_m - 1.2, last.y_m) < 0.15
        print(
            f"\nsilent node: detected {detection_cycles} cycles after its last answer; "
            f"drives off {off_cycle - silent.cycle} cycles later; stopped in "
            f"{stop_distance_m * 1000:.1f} mm, then {creep_m_s * 1000:.2f} mm/s creep; "
            f"resumed after re-arm to ({last.x_m:.3f}, {last.y_m:.3f})"
        )


def test_a_node_silent_for_a_few_cycles_stops_the_rover_then_resumes(tmp_path: Path) -> None:
    """WD_RF dead for 4 cycles (3.0 s to 3.08 s): lost frames, not a lost node.

    Outcome: ``node_silent`` after 3 missed answers stops the rover (zero commands); the
    node answers again within ``silent_resume_s`` (0.1 s), well before its drive's 200 ms
    command timeout, so ``safe_stop_over`` (a STATUSTEXT) resumes the mission by itself,
    drives never disabled, and the rover reaches the goal. Printed: stop length.
    """
    faults: list[FaultEntry] = [
        {"kind": "dead_node", "target": "WD_RF", "start_s": DEAD_START_S, "end_s": 3.08}
    ]
    scenario = scenario_with_faults("fig11", faults, tmp_path)
    overrides = [f"cycle.answer_timeout_s={SHORT_ANSWER_TIMEOUT_S}"]
    with campaign(scenario, overrides=overrides) as c:
        fly(c, waypoints(GOAL))
        assert c.rig.gcs.wait("MISSION_ITEM_REACHED", timeout_s=60.0).seq == 0
        silent, over = c.first("node.silent"), c.first("recovery.safe_stop_over")
        assert "recovery.safe_stop" in silent.kinds
        assert 0 < over.cycle - silent.cycle <= 5
        stopped = wheel_commands(c, range(silent.cycle, over.cycle))
        assert stopped
        assert all(f.signals["velocity_target"] == 0.0 for f in stopped)
        assert not [s for s in nmt_frames(c, NmtCommand.DISABLE_DRIVES) if s.cycle > 0]
        assert any(t.startswith("recovery.safe_stop_over") for t in c.statustexts())
        last = c.rig.recording.truth[-1]
        assert math.hypot(last.x_m - GOAL[0], last.y_m - GOAL[1]) < 0.15
        print(
            f"\nbrief silence: stopped {over.cycle - silent.cycle} cycles, resumed by itself; "
            f"goal reached at ({last.x_m:.3f}, {last.y_m:.3f})"
        )


# --- lost and late frames -----------------------------------------------------------------

STATUS = {
    **{f"WD_{w}": (f"WHEEL_STATUS_{w}",) for w in ("LF", "LM", "LR", "RF", "RM", "RR")},
    "SD_LF": ("STEER_STATUS_LF",),
    "SD_RF": ("STEER_STATUS_RF",),
    "IMU": ("IMU_RATE", "IMU_TILT"),
}
"""The per-SYNC answers of each node (what ``drivers.cycle`` expects every cycle)."""


@pytest.mark.parametrize(
    ("faults", "late"),
    [
        # Lost SYNCs too: the plant then does not step nor answer that cycle.
        (
            every_frame("drop_frames", probability=0.05, also=("SYNC",)),
            False,
        ),
        (every_frame("delay_frames", probability=0.05, delay_s=0.02), True),
        (every_frame("delay_frames", probability=0.05, delay_s=0.04), True),
    ],
    ids=["drop-5pct", "delay-1-cycle", "delay-2-cycles"],
)
def test_lost_or_late_frames_leave_the_mission_running_and_are_counted(
    tmp_path: Path, faults: list[FaultEntry], late: bool
) -> None:
    """5 % of every frame dropped (answers, heartbeats, commands, SYNC), or 5 % delayed
    by one or two cycles, from 1 s to 4 s of a 1 m MOVE_TO.

    Outcome: the rover reaches the goal. A node that misses 3 answers in a row would still
    stop it (``node_silent``), and answering again within ``silent_resume_s`` resume it
    (``safe_stop_over``): every stop here must have resumed (this seeded run has none;
    the test before makes one). The pilot's counters show the faults: every node has
    missing answers at least as many as the sniffer saw absent, a late answer for each
    delayed one, no stop after the window. Printed: frames faulted, missing/late answers, stops.
    """
    scenario = scenario_with_faults("fig11", faults, tmp_path)
    overrides = [f"cycle.answer_timeout_s={LOSSY_ANSWER_TIMEOUT_S}"]
    with campaign(scenario, overrides=overrides) as c:
        fly(c, waypoints(GOAL))
        assert c.rig.gcs.wait("MISSION_ITEM_REACHED", timeout_s=90.0).seq == 0
        last = c.rig.recording.truth[-1]
        assert math.hypot(last.x_m - GOAL[0], last.y_m - GOAL[1]) < 0.15
        applied = dict(c.rig.plant.counters.faults_applied)
        counters = c.rig.service.rover.node_counters
        # What the wire carried: answers absent (or with another SYNC's echo) per cycle.
        c.drain_wire()
        end = c.log[-1].cycle
        for node in NODES:
            absent = 0
            for name in STATUS[node]:
                answered = {
                    s.cycle
                    for s in c.frames(name)
                    if isinstance(s.frame, Frame) and s.frame.sequence == s.cycle % 256
                }
                absent += sum(1 for k in range(end + 1) if k not in answered)
            assert absent > 0, node
            assert counters[node].missing_answers >= absent, node
            if late:
                assert counters[node].late_answers >= absent, node
        stops = [r for r in c.log if "recovery.safe_stop" in r.kinds]
        resumed = [r for r in c.log if "recovery.safe_stop_over" in r.kinds]
        assert len(resumed) == len(stops)
        lengths = [b.cycle - a.cycle for a, b in zip(stops, resumed, strict=True)]
        assert all(n * 0.02 <= c.rig.service.pilot.params.silent_resume_s + 1e-9 for n in lengths)
        after = [r for r in stops if r.sim_time_s > FRAME_FAULT_END_S + 0.1]
        assert not after, "a stop after the faults ended"
        missing = {n: counters[n].missing_answers for n in NODES}
        late_answers = {n: counters[n].late_answers for n in NODES}
        print(
            f"\n{applied}: missing {missing}, late {late_answers}; {len(stops)} brief stops "
            f"of {lengths} cycles; goal reached at ({last.x_m:.3f}, {last.y_m:.3f})"
        )


# --- corrupted and repeated frames --------------------------------------------------------

STEER_CMDS = ("STEER_CMD_LF", "STEER_CMD_RF")


def test_corrupted_commands_are_rejected_by_the_drives_and_nothing_moves(
    tmp_path: Path,
) -> None:
    """Every WHEEL_CMD and STEER_CMD corrupted (one bit flipped) from the start.

    Outcome: each drive rejects every command for its CRC (plant counters: ``bad_crc`` =
    the commands on the wire for it, ``accepted`` = NMT only), the rover does not move
    (truth < 1 mm); the enabled drives then time out (EMCY COMMAND_TIMEOUT) and the pilot
    stops safely (``node_fault``, ``safe_stop``). Printed: rejections, cycles to the stop.
    """
    faults: list[FaultEntry] = [
        {"kind": "corrupt_frames", "target": name, "start_s": 0.0}
        for name in (*WHEEL_CMDS, *STEER_CMDS)
    ]
    scenario = scenario_with_faults("fig11", faults, tmp_path)
    with campaign(scenario) as c:
        nodes = c.rig.plant.nodes
        accepted_before = {n: nodes.by_name(n).accepted for n in NODES if n != "IMU"}
        fly(c, waypoints(GOAL))
        armed = c.log[-1]
        stop = c.wait_for_event("recovery.safe_stop")
        assert "node.fault" in stop.kinds
        c.rig.gcs.run_for(0.5)
        assert c.rig.service.pilot.state is ReactionState.SAFE_STOP
        path = c.rig.recording.truth
        start = path[0]
        assert all(math.hypot(p.x_m - start.x_m, p.y_m - start.y_m) < 0.001 for p in path)
        for node, command in zip(NODES, (*WHEEL_CMDS, *STEER_CMDS), strict=False):
            ecu = nodes.by_name(node)
            on_wire = len(c.frames(command))
            assert on_wire > 0
            # The plant's thread may still hold the last cycle's commands (nothing cycles
            # now, so the count on the wire is final): wait until it has handled them.
            wait_until(functools.partial(_handled, ecu.rejected, on_wire))
            assert ecu.rejected["bad_crc"] == on_wire, node
            # Only NMT (ENABLE_DRIVES, then DISABLE_DRIVES) was acted on, no command.
            assert ecu.accepted - accepted_before[node] == len(c.frames("NMT")), node
        timeouts = [
            s
            for s in c.frames("EMCY_WD_LF")
            if isinstance(s.frame, Frame) and s.frame.signals["error_code"] == 0x8250
        ]
        assert timeouts
        rejected = c.rig.plant.nodes.by_name("WD_LF").rejected["bad_crc"]
        print(
            f"\ncorrupted commands: WD_LF rejected {rejected}, acted on none; safe stop "
            f"{stop.cycle - armed.cycle} cycles after arming; rover moved 0 mm"
        )


def test_repeated_command_counters_are_rejected_by_the_drive(tmp_path: Path) -> None:
    """Every WHEEL_CMD_LR sent twice (the copy repeats its rolling counter) all mission.

    Outcome: WD_LR rejects each copy as a repeated counter and acts on each command once
    (as many accepted frames as WD_LM); the mission reaches the goal. Printed: copies.
    """
    faults: list[FaultEntry] = [
        {"kind": "duplicate_frames", "target": "WHEEL_CMD_LR", "start_s": 0.0}
    ]
    scenario = scenario_with_faults("fig11", faults, tmp_path)
    with campaign(scenario) as c:
        fly(c, waypoints(GOAL))
        assert c.rig.gcs.wait("MISSION_ITEM_REACHED", timeout_s=60.0).seq == 0
        lr, lm = c.rig.plant.nodes.by_name("WD_LR"), c.rig.plant.nodes.by_name("WD_LM")
        copies = c.rig.plant.counters.faults_applied["duplicate_frames"]
        # Read while the plant thread runs: the last command may still be on its way.
        assert len(c.frames("WHEEL_CMD_LR")) - copies in (0, 1)
        assert abs(lr.rejected["repeated_counter"] - copies) <= 1
        assert abs(lr.accepted - lm.accepted) <= 1
        assert lr.rejected["repeated_counter"] > 100
        last = c.rig.recording.truth[-1]
        assert math.hypot(last.x_m - GOAL[0], last.y_m - GOAL[1]) < 0.15
        print(f"\nrepeated counters: {copies} copies rejected, {lr.accepted} acted on")


CORRUPTED_STATUS = ("WHEEL_STATUS_LF", "STEER_STATUS_RF", "IMU_RATE")


def test_corrupted_status_frames_are_rejected_by_the_pilot(tmp_path: Path) -> None:
    """10 % of WHEEL_STATUS_LF, STEER_STATUS_RF and IMU_RATE corrupted from 1 s to 4 s.

    Outcome: the pilot's receive path rejects each one (its ``bad_crc`` count equals the
    corrupted frames the sniffer saw fail the CRC, and all are of those ids), none is
    used (each is a missing answer of its node), and the rover reaches the goal.
    Printed: corrupted, rejected.
    """
    window = {"start_s": FRAME_FAULT_START_S, "end_s": FRAME_FAULT_END_S, "probability": 0.1}
    faults: list[FaultEntry] = [
        {"kind": "corrupt_frames", "target": name, **window} for name in CORRUPTED_STATUS
    ]
    scenario = scenario_with_faults("fig11", faults, tmp_path)
    overrides = [f"cycle.answer_timeout_s={LOSSY_ANSWER_TIMEOUT_S}"]
    with campaign(scenario, overrides=overrides) as c:
        fly(c, waypoints(GOAL))
        assert c.rig.gcs.wait("MISSION_ITEM_REACHED", timeout_s=60.0).seq == 0
        corrupted = c.rig.plant.counters.faults_applied["corrupt_frames"]
        bad_on_wire = [s.frame for s in c.drain_wire() if isinstance(s.frame, Rejection)]
        assert len(bad_on_wire) == corrupted > 0
        assert {r.name for r in bad_on_wire} == set(CORRUPTED_STATUS)
        stats = c.rig.service.rover.statistics()
        assert stats.rejected == sum(stats.rejected_by_reason.values()) == corrupted
        counters = c.rig.service.rover.node_counters
        for node, name in (("WD_LF", CORRUPTED_STATUS[0]), ("SD_RF", CORRUPTED_STATUS[1])):
            ruined = sum(1 for r in bad_on_wire if r.name == name)
            assert counters[node].missing_answers >= ruined
        last = c.rig.recording.truth[-1]
        assert math.hypot(last.x_m - GOAL[0], last.y_m - GOAL[1]) < 0.15
        print(f"\ncorrupted status: {corrupted} corrupted, {stats.rejected_by_reason} rejected")
