"""Process faults: the plant killed, the pilot killed, the pilot restarted.

``morca sim`` and ``morca pilot`` run as separate processes on python-can
``udp_multicast`` in a private network namespace (``vcan_sim.harness.processes``), fig11
without stereo (it has no rocks). A tap on the same CAN (a python-can bus in the
namespace, read on a thread of this process) records every frame with its receive time;
the measured figures are printed (``pytest -s``) and checked against the protocol's
contract (DESIGN §3, §4). All three run in lockstep, which a loaded machine cannot turn
into a spurious silence; after the pilot is killed the tap is the SYNC producer (any may
be), and each of its SYNCs is a physics cycle of the plant, so the drives' clocks (sim
time) go on and the figures are counted in SYNCs.

- plant killed: the pilot's node monitor finds every node silent after
  ``cycle.silent_cycles`` SYNCs without answers, tells the ground station on STATUSTEXT,
  and from then on commands zero wheel velocity, then disables the drives;
- pilot killed (SIGKILL): every wheel drive sends EMCY COMMAND_TIMEOUT with the 10th
  SYNC after its last WHEEL_CMD (200 ms of sim time), its wheel is at rest once its hold
  ramp has run, and the rover stays at rest by the plant's truth;
- pilot restarted: it comes up disarmed with the mission it had and the pose it had
  checkpointed (``state.dir``), refuses to arm until the operator confirms the pose, and
  then completes the mission at its true goal (issue #18: no silent re-basing).
"""

from __future__ import annotations

import logging
import math
import os
import signal
import time
from functools import partial
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from drivers.codec import Frame
from drivers.drive_power import WHEEL_REST_RAD_S
from drivers.protocol import SYNC_MODULUS, EmcyCode, NmtCommand
from gateway.config import load_config
from gateway.mavlink.commands import CMD_RESTART_HOLD
from gateway.mavlink.mission_codec import WireItem, encode
from gateway.runtime import PilotService
from gateway.state_dir import MISSION_FILE
from pilot.commands import MoveTo
from pilot.geometry import ROCKY7, WHEEL_NAMES
from tests.support.bus_tap import BusTap, Heard
from tests.support.process_run import (
    SPEED_M_S,
    WALL_LIMIT_S,
    Run,
    fly_until_moving,
    open_run,
    ramp_cycles,
)
from vcan_sim.harness.ground_station import AUTO_MODE
from vcan_sim.plant.ecus.wheel_drive import ACCEL_LIMIT_RAD_S2
from vcan_sim.plant.params import DEFAULT_PARAMS
from vcan_sim.scenarios.reader import load_scenario

pytestmark = [pytest.mark.sim, pytest.mark.netns]

PERIOD_S = 0.02
TIMEOUT_CYCLES = math.ceil(DEFAULT_PARAMS.wheel_drive.command_timeout_s / PERIOD_S - 1e-6)
"""The drives' 200 ms in physics cycles (10 at 50 Hz; the watchdog's 1 µs tolerance)."""
REST_CHECK_CYCLES = 25
"""How long (0.5 s) the rover is watched at rest by the plant's truth."""
REST_SPEED_M_S = 0.005
KILLED_CYCLES = 100
"""The tap produces at most this many SYNCs (2 s of sim time) after the kill."""
SILENT_CYCLES = 3
LOCKSTEP_ANSWER_TIMEOUT_S = 0.1
"""Lockstep without stereo: the plant answers in milliseconds; a dead one costs this a cycle."""


def velocities(frame: Frame) -> float:
    return float(frame.signals["velocity_target"])


def test_plant_killed_the_pilot_finds_it_silent_and_stops_commanding_motion() -> None:
    with open_run(
        clock="lockstep", silent_cycles=SILENT_CYCLES, answer_timeout_s=LOCKSTEP_ANSWER_TIMEOUT_S
    ) as run:
        check_plant_killed(run)


def check_plant_killed(run: Run) -> None:
    fly_until_moving(run)
    tap = run.tap
    run.rig.kill_plant()
    killed_s = time.time()
    texts_before = len(run.gcs.texts)
    run.step_until(
        lambda: any("silent" in t.text for t in run.gcs.texts[texts_before:]),
        what="a STATUSTEXT saying the nodes are silent",
    )
    assert tap.wait_for(
        lambda: any(
            h.frame.name == "NMT" and h.frame.signals["command"] == NmtCommand.DISABLE_DRIVES
            for h in tap.named("NMT", after_s=killed_s)
        ),
        timeout_s=WALL_LIMIT_S,
    ), "the pilot never disabled the drives"
    frames = [h for h in list(tap.heard)]
    last_answered = max(i for i, h in enumerate(frames) if h.frame.name.startswith("WHEEL_STATUS_"))
    syncs_after = [i for i, h in enumerate(frames) if h.frame.name == "SYNC" and i > last_answered]
    # Cycle n after the plant's last answer: the SYNC that opened it, and its commands.
    cycles = [(i, next((j for j in syncs_after if j > i), len(frames))) for i in syncs_after]
    moving = [
        n
        for n, (start, end) in enumerate(cycles, start=1)
        if any(
            h.frame.name.startswith("WHEEL_CMD_") and abs(velocities(h.frame)) > 0
            for h in frames[start:end]
        )
    ]
    stopped_at = max(moving, default=0) + 1
    disabled = next(
        n
        for n, (start, end) in enumerate(cycles, start=1)
        if any(
            h.frame.name == "NMT" and h.frame.signals["command"] == NmtCommand.DISABLE_DRIVES
            for h in frames[start:end]
        )
    )
    print(
        f"\nplant killed: zero commands from cycle {stopped_at} after the last answer, "
        f"drives disabled at cycle {disabled}; STATUSTEXT: "
        f"{[t.text for t in run.gcs.texts[texts_before:]][:3]}"
    )
    # Silent after SILENT_CYCLES unanswered SYNCs; the cycle that finds it commands zero.
    assert stopped_at <= SILENT_CYCLES + 1
    assert moving == list(range(1, stopped_at))  # moving commands only before detection
    assert disabled > stopped_at
    assert any(e.kind in ("node.silent", "can.node_silent") for e in run.recording.events)


def test_pilot_killed_the_drives_time_out_and_stop() -> None:
    with open_run(clock="lockstep") as run:
        check_pilot_killed(run)


def check_pilot_killed(run: Run) -> None:
    fly_until_moving(run)
    tap = run.tap
    run.rig.kill_pilot(signal.SIGKILL)  # returns once it has ended: it sends nothing more
    run.heard_all_sent_before()
    killed = len(tap.heard)
    last_truth = run.recording.truth[-1]
    # From now on the tap is the SYNC producer (any may be; the counter goes on from the
    # pilot's last), one SYNC at a time: each is a physics cycle of the plant.
    wire = tap.named("SYNC")[-1].frame.sequence
    cycles: list[tuple[int, int, dict[str, float]]] = []
    """The tap's SYNCs: where each starts in ``tap.heard``, the plant's extended cycle of it
    and the wheel velocities answering it, by drive."""
    first_rest: dict[str, int] = {}
    """Per drive, the first cycle after its EMCY in which its wheel reads at rest."""
    end_cycle = math.inf
    cycle = last_truth.cycle + (wire - last_truth.cycle) % SYNC_MODULUS  # the pilot's last
    first_cycle = cycle
    while run.recording.truth[-1].cycle < end_cycle:  # the plant's truth may come later
        cycle += 1
        wire = cycle % SYNC_MODULUS
        assert cycle - first_cycle <= KILLED_CYCLES, (
            f"{KILLED_CYCLES} SYNCs after the kill: wheels at rest {first_rest}, "
            f"the plant's truth at cycle {run.recording.truth[-1].cycle}"
        )
        heard = len(tap.heard)
        run.sync(
            tap.codec.encode("SYNC", {}, sequence=wire),
            partial(_all_answered, tap, heard, wire),
            what=f"the wheel statuses of SYNC {wire}",
        )
        velocity = {
            str(h.frame.node): float(h.frame.signals["velocity"])
            for h in _answers(tap, heard, wire)
        }
        cycles.append((heard, cycle, velocity))
        timed_out = {str(h.frame.node) for h in tap.named("EMCY_WD_")}
        for node, v in velocity.items():
            if node in timed_out and abs(v) < WHEEL_REST_RAD_S:
                first_rest.setdefault(node, cycle)
        if len(first_rest) == len(WHEEL_NAMES) and end_cycle == math.inf:
            end_cycle = max(first_rest.values()) + REST_CHECK_CYCLES
    frames = list(tap.heard)
    syncs = [i for i, h in enumerate(frames) if h.frame.name == "SYNC"]
    last_command = {  # the last per drive
        str(h.frame.node): i
        for i, h in enumerate(frames[:killed])
        if h.frame.name.startswith("WHEEL_CMD_")
    }
    assert len(last_command) == len(WHEEL_NAMES)
    assert all(abs(velocities(frames[i].frame)) > 1.0 for i in last_command.values()), "not driving"
    emcy: dict[str, tuple[int, Heard]] = {}  # the first per drive
    for i, h in enumerate(frames):
        if h.frame.name.startswith("EMCY_WD_"):
            emcy.setdefault(str(h.frame.node), (i, h))
    assert sorted(emcy) == sorted(last_command), "not every wheel drive reported a timeout"
    assert {h.frame.signals["error_code"] for _, h in emcy.values()} == {EmcyCode.COMMAND_TIMEOUT}
    # SYNCs (physics cycles) from each drive's last command to its EMCY.
    timeout_after = {
        node: sum(1 for j in syncs if last_command[node] < j < i) for node, (i, _) in emcy.items()
    }
    # Per drive: the cycles from the SYNC that timed it out to its wheel at rest, and the
    # cycles its hold ramp takes from the speed its wheel had in that cycle.
    rest_after: dict[str, int] = {}
    ramp: dict[str, int] = {}
    for node, (i, _) in emcy.items():
        _, timed_out_cycle, velocity = max(c for c in cycles if c[0] < i)
        rest_after[node] = first_rest[node] - timed_out_cycle
        ramp[node] = ramp_cycles(velocity[node], ACCEL_LIMIT_RAD_S2, period_s=PERIOD_S)
    rest_cycle = max(first_rest.values())
    truth = {row.cycle: row for row in run.recording.truth if row.cycle > last_truth.cycle}
    at_rest = [truth[k] for k in sorted(truth) if rest_cycle <= k <= end_cycle]
    crept_m = math.hypot(at_rest[-1].x_m - at_rest[0].x_m, at_rest[-1].y_m - at_rest[0].y_m)
    print(
        f"\npilot killed: EMCY COMMAND_TIMEOUT {sorted(set(timeout_after.values()))} SYNCs after "
        f"each drive's last WHEEL_CMD (the timeout is {TIMEOUT_CYCLES}); each wheel below "
        f"{WHEEL_REST_RAD_S} rad/s {[rest_after[n] for n in sorted(emcy)]} cycles later (its "
        f"hold ramp: {[ramp[n] for n in sorted(emcy)]}); the rover crept "
        f"{crept_m * 1000:.1f} mm over the next {REST_CHECK_CYCLES} cycles"
    )
    # 200 ms of the drive's own clock, which is the plant's sim time: a command is stamped
    # with the sim time of the cycle it arrives in, each SYNC steps it by a period and the
    # timeout is checked after the step, so the EMCY comes with the 10th SYNC after it.
    assert set(timeout_after.values()) == {TIMEOUT_CYCLES}, timeout_after
    # Then the drive holds: its setpoint ramps to zero at ACCEL_LIMIT_RAD_S2 from the next
    # cycle on, and the wheel, servoed to it with torque to spare on flat ground, follows
    # (to within a cycle: the encoder's velocity is the mean over a period, in ticks).
    assert all(abs(rest_after[n] - ramp[n]) <= 1 for n in emcy), (rest_after, ramp)
    # And the rover itself is at rest (the plant's truth) while the drives hold.
    assert len(at_rest) >= REST_CHECK_CYCLES // 2, "the plant's truth did not come"
    assert crept_m < REST_SPEED_M_S * REST_CHECK_CYCLES * PERIOD_S


def _all_answered(tap: BusTap, since: int, wire: int) -> bool:
    return len(_answers(tap, since, wire)) == len(WHEEL_NAMES)


def _answers(tap: BusTap, since: int, wire: int) -> list[Heard]:
    """The wheel statuses answering the SYNC with counter ``wire`` heard from ``since`` on."""
    return [
        h
        for h in tap.heard[since:]
        if h.frame.name.startswith("WHEEL_STATUS_") and h.frame.sequence == wire
    ]


def test_pilot_restarted_holds_until_confirmed_then_completes_at_the_true_goal() -> None:
    with open_run(clock="lockstep") as run:
        check_pilot_restarted(run)


def check_pilot_restarted(run: Run) -> None:
    scenario = load_scenario("fig11")
    goal = scenario.mission[-1]
    assert isinstance(goal, MoveTo)
    fly_until_moving(run, metres=0.3)
    rig, gcs = run.rig, run.gcs
    rig.kill_pilot(signal.SIGKILL)
    truth = run.recording.truth
    # Lockstep: without SYNCs the plant stands still in time, so the restarted pilot finds
    # the rover as the old one left it. Its estimate starts at its own origin, where the
    # rover is at its first SYNC (the first truth sample after the restart).
    before = len(truth)
    rig.start_pilot()
    gcs.inbox.clear()
    gcs.reached.clear()
    heartbeat = gcs.wait("HEARTBEAT", lambda m: m.type != mavlink.MAV_TYPE_GCS, timeout_s=60.0)
    assert not heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    kept = [WireItem.from_message(m) for m in gcs.download()]
    uploaded = [encode(command) for command in scenario.mission]
    assert [(i.frame, i.command, i.x, i.y) for i in kept] == [
        (i.frame, i.command, i.x, i.y) for i in uploaded
    ]
    for got, sent in zip(kept, uploaded, strict=True):  # params travel as float32
        assert got.params == pytest.approx(sent.params, rel=1e-6)
    # Its journal says so (its first cycle ran before this ground station was known to it).
    journal = (rig.log_dir / "pilot.log").read_text(encoding="utf-8")
    assert "mission.restored: mission of 1 items kept from before the restart" in journal
    assert "restart.pose_restored: pose (" in journal
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_MODE)
    gcs.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, SPEED_M_S, -1)
    held = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # the pose is not confirmed
    assert held.result == mavlink.MAV_RESULT_DENIED
    gcs.command_accepted(CMD_RESTART_HOLD, 1)  # the operator accepts the restored pose
    gcs.command_accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    run.step_until(lambda: 0 in gcs.reached, what="the mission to complete after the restart")
    final = truth[-1]
    rest = truth[before]
    # The goal is where it was before the restart: fig11 starts at the world origin.
    ref_x = final.x_m + ROCKY7.pivot_x_m * math.cos(final.yaw_rad)
    ref_y = final.y_m + ROCKY7.pivot_x_m * math.sin(final.yaw_rad)
    error_m = math.hypot(ref_x - goal.x_m, ref_y - goal.y_m)
    print(f"\npilot restarted at ({rest.x_m:.2f}, {rest.y_m:.2f}) m: goal error {error_m:.3f} m")
    # Within the waypoint's tolerance (0.10 m) plus what the checkpoint misses: at most one
    # checkpoint period (0.1 s) of driving before the kill.
    assert error_m < 0.15
    assert rig.pilot_starts == 2


def test_a_kept_mission_that_cannot_be_read_is_reported_and_left_as_it_is(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """The restart path with a damaged ``state.dir/mission.waypoints``: the service starts with
    no mission, says why on its first cycle, and leaves the file for an operator. (In
    process, on a python-can ``virtual`` bus with no nodes: only the start matters.)"""
    damaged = tmp_path / MISSION_FILE
    damaged.write_text("QGC WPL 110\n0\t1\t1\t16\n")
    config = load_config(
        None,
        overrides=[
            'can.interface="virtual"',
            f'can.channel="kept-mission-{os.getpid()}"',
            'cycle.clock="lockstep"',
            "cycle.answer_timeout_s=0.001",
            'mavlink.signing="off"',
            'mavlink.address="udpin:127.0.0.1:0"',
            f'state.dir="{tmp_path}"',
        ],
    )
    service = PilotService(config, zenoh=False)
    try:
        service.start()
        with caplog.at_level(logging.WARNING, logger="gateway.runtime"):
            service.run_cycle()
        journal = [r.getMessage() for r in caplog.records]
        assert any(m.startswith("mission.restore_failed: ") for m in journal), journal
        assert not service.pilot.mission
        assert service.mavlink.missions.items == ()
    finally:
        service.stop()
    assert damaged.read_text() == "QGC WPL 110\n0\t1\t1\t16\n"
