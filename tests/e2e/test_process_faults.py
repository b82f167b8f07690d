"""Process faults: the plant killed, the pilot killed, the pilot restarted.

``morca sim`` and ``morca pilot`` run as separate processes on python-can
``udp_multicast`` in a private network namespace (``vcan_sim.harness.processes``), fig11
without stereo (it has no rocks). A tap on the same CAN (a python-can bus in the
namespace, read on a thread of this process) records every frame with its receive time;
the measured figures are printed (``pytest -s``) and checked against the protocol's
contract (DESIGN §3, §4). The pilot-killed case runs on the **wall** clock: in lockstep
time only passes while the pilot sends SYNCs, so a drive's command timeout could never
expire after the pilot died. The other two run in lockstep, which a loaded machine
cannot turn into a spurious silence.

- plant killed: the pilot's node monitor finds every node silent after
  ``cycle.silent_cycles`` SYNCs without answers, tells the ground station on STATUSTEXT,
  and from then on commands zero wheel velocity, then disables the drives;
- pilot killed (SIGKILL): every wheel drive sends EMCY COMMAND_TIMEOUT 200 ms after the
  last WHEEL_CMD, and its wheel is at rest (the tap then polls with SYNCs, as any SYNC
  producer may);
- pilot restarted: it comes up disarmed with the mission it had and the pose it had
  checkpointed (``state.dir``), refuses to arm until the operator confirms the pose, and
  then completes the mission at its true goal (issue #18: no silent re-basing).
"""

from __future__ import annotations

import logging
import math
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from drivers.codec import Frame
from drivers.drive_power import WHEEL_REST_RAD_S
from drivers.protocol import EmcyCode, NmtCommand
from gateway.config import load_config
from gateway.mavlink.commands import CMD_RESTART_HOLD
from gateway.mavlink.mission_codec import WireItem, encode
from gateway.runtime import PilotService
from gateway.state_dir import MISSION_FILE
from pilot.commands import MoveTo
from pilot.geometry import ROCKY7, WHEEL_NAMES
from tests.support.bus_tap import Heard
from tests.support.process_run import (
    SPEED_M_S,
    WALL_LIMIT_S,
    WALL_SILENT_CYCLES,
    Run,
    fly_until_moving,
    fresh_truth,
    open_run,
)
from tests.support.waiting import HANG_GUARD_S
from vcan_sim.harness.ground_station import AUTO_MODE
from vcan_sim.harness.recording import TruthRow
from vcan_sim.scenarios.reader import load_scenario

pytestmark = [pytest.mark.sim, pytest.mark.netns]

COMMAND_TIMEOUT_S = 0.2
PERIOD_S = 0.02
SILENT_CYCLES = 3
LOCKSTEP_ANSWER_TIMEOUT_S = 0.1
"""Lockstep without stereo: the plant answers in milliseconds; a dead one costs this a cycle."""
WALL_ANSWER_TIMEOUT_S = 0.01
"""The most wall mode allows at 50 Hz (half the period)."""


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
    with open_run(
        clock="wall", silent_cycles=WALL_SILENT_CYCLES, answer_timeout_s=WALL_ANSWER_TIMEOUT_S
    ) as run:
        check_pilot_killed(run)


def check_pilot_killed(run: Run) -> None:
    fly_until_moving(run)
    tap = run.tap
    before_s, before = fresh_truth(run)
    run.rig.kill_pilot(signal.SIGKILL)
    # From now on the tap samples the wheels with SYNCs of its own every period (any
    # SYNC producer may; the counter goes on from the pilot's last).
    sync_counter = tap.named("SYNC")[-1].frame.sequence + 1
    at_rest_s: float | None = None
    pace = threading.Event()
    deadline = time.monotonic() + HANG_GUARD_S
    while at_rest_s is None and time.monotonic() < deadline:
        sent_s = time.time()
        tap.bus.send(tap.codec.encode("SYNC", {}, sequence=sync_counter))

        def answers(k: int = sync_counter % 256, sent_s: float = sent_s) -> list[Heard]:
            return [
                h
                for h in tap.named("WHEEL_STATUS_", after_s=sent_s - 0.001)
                if h.frame.sequence == k
            ]

        tap.wait_for(lambda: len(answers()) == len(WHEEL_NAMES), timeout_s=0.5)
        status = answers()
        if len(status) == len(WHEEL_NAMES) and all(
            abs(float(h.frame.signals["velocity"])) < WHEEL_REST_RAD_S for h in status
        ):
            at_rest_s = max(h.time_s for h in status)
        sync_counter += 1
        pace.wait(PERIOD_S)  # the sampling rate, not a synchronisation
    assert tap.wait_for(
        lambda: len({h.frame.node for h in tap.named("EMCY_WD_")}) == len(WHEEL_NAMES),
        timeout_s=5.0,
    ), "not every wheel drive reported a command timeout"
    last_command = {h.frame.node: h for h in tap.named("WHEEL_CMD_")}  # the last per drive
    assert all(abs(velocities(h.frame)) > 1.0 for h in last_command.values()), "not driving"
    emcy = {h.frame.node: h for h in tap.named("EMCY_WD_")}
    assert {h.frame.signals["error_code"] for h in emcy.values()} == {EmcyCode.COMMAND_TIMEOUT}
    delays_ms = sorted((h.time_s - last_command[node].time_s) * 1000.0 for node, h in emcy.items())
    after_s, after = fresh_truth(run)
    # The wall time the plant lost meanwhile (a loaded machine deschedules it; on the wall
    # clock it then drops physics cycles), which the drives' clocks did not see pass.
    lag_ms = max(0.0, (after_s - before_s) - (after.sim_time_s - before.sim_time_s)) * 1000.0
    assert at_rest_s is not None, "the wheels did not come to rest"
    rest_ms = (at_rest_s - max(h.time_s for h in last_command.values())) * 1000.0
    print(
        f"\npilot killed: EMCY COMMAND_TIMEOUT {delays_ms[0]:.0f}-{delays_ms[-1]:.0f} ms after "
        f"the last WHEEL_CMD; every wheel below {WHEEL_REST_RAD_S} rad/s at {rest_ms:.0f} ms; "
        f"the plant lost {lag_ms:.0f} ms of wall time meanwhile"
    )
    # 200 ms of the drive's own clock, which ticks in physics cycles: a command is
    # stamped with the last cycle's time and the timeout checked after each step, so up
    # to a cycle either way (plus bus delivery on a loaded machine, plus the wall time
    # the plant lost, measured on its truth: its sim time is what the drives count).
    assert all(
        COMMAND_TIMEOUT_S * 1000 - 2 * PERIOD_S * 1000
        <= d
        <= COMMAND_TIMEOUT_S * 1000 + 150 + lag_ms
        for d in delays_ms
    ), (delays_ms, lag_ms)
    assert rest_ms >= delays_ms[0]  # the wheels turned until the drives timed out
    truth = run.recording.truth  # and the rover itself comes to rest (the plant's truth)
    run.step_until(
        lambda: _speed_m_s(truth[-25], truth[-1]) < 0.005, what="the rover to come to rest"
    )


def _speed_m_s(a: TruthRow, b: TruthRow) -> float:
    return math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) / max(b.sim_time_s - a.sim_time_s, 1e-9)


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
