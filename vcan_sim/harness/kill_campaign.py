"""The kill campaign of issue #18: ``morca pilot`` SIGKILLed at random moments, restarted,
and judged on what it restored and where its missions ended.

``morca sim`` and ``morca pilot`` run as processes (``vcan_sim.harness.processes``, lockstep,
fig11 without stereo); a signed pymavlink ground station flies a four-waypoint mission
in a loop, re-uploading it when it completes. Each round drives for a random stretch of
sim time, sometimes sends a state-changing request first (a PARAM_SET, MAV_CMD_DO_SET_HOME,
or a new mission upload, each of which rewrites one file of ``state.dir``) and kills the
pilot the moment that write begins (its temporary file appears), so that kills land in
the middle of the writes of every state file; the pose checkpoint (written at 50 Hz) is
aimed at the same way, or the kill comes at a moment of no write in particular. Then,
per round:

- every state file on disk is whole (its reader accepts it; a leftover temporary file
  shows the kill came mid-write: counted per file);
- the restarted pilot reports the pose it restored (``restart.pose_restored``), which
  must be exactly the checkpoint on disk, and refuses to arm;
- the operator re-localizes it at the plant's truth once the rover has stopped
  (MAV_CMD_USER_5 p1=2), switches to AUTO and arms; the mission continues from the item
  the checkpoint names.

At the end, every mission completion is judged by the plant's truth: the reference point
when ``mission.complete`` arrived must be near the last waypoint, and the truth path
must have passed as near every waypoint reported done: within its acceptance radius, or,
for an item the pilot finished because it passed the goal (``goal.passed``, the paper's
final condition), within the passed-goal radius; in both cases plus the dead-reckoning
error since the last re-localization. ``run`` returns the figures; the suite runs
a short form (``tests/e2e/test_kill_campaign.py``), ``scripts/kill-campaign`` the long one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import random
import signal
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from gateway.geo_store import GeoState
from gateway.mavlink.commands import CMD_RESTART_HOLD
from gateway.mavlink.mission_codec import encode
from gateway.mavlink.wpl import loads
from gateway.param_store import decode_values
from gateway.pose_checkpoint import PoseCheckpoint
from gateway.state_dir import GEO_FILE, MISSION_FILE, PARAMS_FILE, POSE_FILE
from pilot.commands import MoveTo
from pilot.geometry import ROCKY7
from pilot.params import PilotParams
from pilot.types import Event
from vcan_sim.harness.ground_station import (
    AUTO_MODE,
    GroundStation,
    mission_item_message,
)
from vcan_sim.harness.processes import ProcessRig, ProcessSettings
from vcan_sim.harness.recording import Recording, TruthRow
from vcan_sim.scenarios.reader import load_scenario, scenario_dir

MISSION = (MoveTo(1.6, 0.0), MoveTo(1.6, 1.0), MoveTo(0.4, 1.0), MoveTo(0.4, 0.0))
"""World frame (fig11 starts at the origin, heading 0), m; the pilot's 0.10 m radius."""
RADIUS_M = 0.10
PASSED_RADIUS_M = PilotParams().passed_goal_radius_m
"""The pilot's other way to finish a MOVE_TO: its goal fell abeam or behind within this
(``goal.passed``, the paper's final condition)."""
SPEED_M_S = 0.3
WALL_LIMIT_S = 120.0
ACTIONS = ("drive", "param", "home", "mission")
WEIGHTS = (6, 2, 2, 1)
"""A mission upload starts the mission over: rarer than the rest, so that missions
complete across kills (the case a restart must not re-base)."""
WRITES = {"drive": POSE_FILE, "param": PARAMS_FILE, "home": GEO_FILE, "mission": MISSION_FILE}
"""The state file each action makes the pilot write, the one whose write the kill aims at."""
SETTLE_S = 1.5
"""Sim time after a restart by which the drives have stopped the rover."""
WRITE_WAIT_S = 1.0
"""Longest the kill waits for that write to begin (then it comes anyway)."""
READERS: dict[str, Callable[[bytes], object]] = {
    POSE_FILE: PoseCheckpoint.decode,
    PARAMS_FILE: decode_values,
    GEO_FILE: GeoState.decode,
    MISSION_FILE: lambda data: loads(data.decode()),
}


class CampaignError(AssertionError):
    """The pilot broke a rule of the campaign (the message says which, and when)."""


@dataclass
class Report:
    """What a campaign did and found."""

    kills: int = 0
    restores: int = 0
    exact_restores: int = 0
    mid_write: dict[str, int] = field(default_factory=lambda: dict.fromkeys(READERS, 0))
    actions: dict[str, int] = field(default_factory=lambda: dict.fromkeys(ACTIONS, 0))
    missions_completed: int = 0
    completion_errors_m: list[float] = field(default_factory=list)
    """Per completion: the truth's reference point from the last waypoint, m."""
    completions_by_passing: int = 0
    items_done: int = 0
    items_passed: int = 0
    """Items the pilot finished by ``goal.passed`` (within ``PASSED_RADIUS_M``)."""
    worst_pass_m: float = 0.0
    """Over the items finished inside their radius: the truth's closest approach, m."""
    worst_passed_m: float = 0.0
    """Over the items finished by ``goal.passed``: the truth's closest approach, m."""
    wall_s: float = 0.0

    def summary(self) -> str:
        errors = self.completion_errors_m
        worst = f"{max(errors):.3f}" if errors else "-"
        return (
            f"{self.kills} kills, {self.restores} restores ({self.exact_restores} exactly the "
            f"checkpoint on disk); kills mid-write by file {self.mid_write}; actions "
            f"{self.actions}; {self.missions_completed} missions completed, worst end "
            f"{worst} m from the true goal ({self.completions_by_passing} by goal.passed); "
            f"{self.items_done} items done: {self.items_done - self.items_passed} inside their "
            f"radius, truth within {self.worst_pass_m:.3f} m, {self.items_passed} by "
            f"goal.passed, truth within {self.worst_passed_m:.3f} m; {self.wall_s:.0f} s"
        )


def upload_mission(gcs: GroundStation) -> None:
    """Upload ``MISSION``; a refusal breaks the campaign."""
    ack = gcs.upload([encode(command) for command in MISSION])
    if ack.type != mavlink.MAV_MISSION_ACCEPTED:
        raise CampaignError(f"the mission was refused: MISSION_ACK type {ack.type}")


def _reference(row: TruthRow) -> tuple[float, float]:
    return (
        row.x_m + ROCKY7.pivot_x_m * math.cos(row.yaw_rad),
        row.y_m + ROCKY7.pivot_x_m * math.sin(row.yaw_rad),
    )


@dataclass
class _Campaign:
    rig: ProcessRig
    gcs: GroundStation
    recording: Recording
    rng: random.Random
    report: Report
    log: Callable[[str], None]
    marks: list[tuple[int, int]] = field(default_factory=list)
    """(event index, truth index) at each command.done / mission.complete seen."""
    cursor: int = 0

    # -- waiting ---------------------------------------------------------------------

    def until(self, condition: Callable[[], bool], what: str) -> None:
        deadline = time.monotonic() + WALL_LIMIT_S
        while not condition():
            if time.monotonic() > deadline:
                last = [(e.kind, e.message) for e in self.recording.events[-4:]]
                raise CampaignError(f"round {self.report.kills}: no {what}; last events {last}")
            self.gcs.step()
            self.note_progress()

    def events_since(self, start: int, kind: str) -> list[Event]:
        return [e for e in self.recording.events[start:] if e.kind == kind]

    def drive_for(self, sim_s: float) -> None:
        end_s = self.rig.sim_time_s + sim_s
        self.until(lambda: self.rig.sim_time_s >= end_s, f"{sim_s:.2f} s of driving")

    def note_progress(self) -> None:
        """Remember where the truth was when each new done/complete event arrived."""
        events = self.recording.events
        while self.cursor < len(events):
            if events[self.cursor].kind in ("command.done", "mission.complete"):
                self.marks.append((self.cursor, len(self.recording.truth) - 1))
            self.cursor += 1

    # -- the operator ------------------------------------------------------------------

    def start_driving(self) -> None:
        """AUTO, the speed, arm; a completed mission is uploaded again first."""
        gcs = self.gcs
        gcs.command_accepted(
            mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4
        )
        gcs.latest.pop("MISSION_CURRENT", None)
        self.until(lambda: "MISSION_CURRENT" in gcs.latest, "MISSION_CURRENT")
        state = gcs.latest["MISSION_CURRENT"].mission_state
        if state in (mavlink.MISSION_STATE_COMPLETE, mavlink.MISSION_STATE_NO_MISSION):
            upload_mission(gcs)
        gcs.command_accepted(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, SPEED_M_S, -1)
        gcs.command_accepted(
            mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_MODE
        )
        gcs.command_accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def act(self, action: str) -> None:
        """Send the request that makes the pilot write the action's state file (the
        checkpoint needs none); for a mission, everything but the last item's answer."""
        gcs = self.gcs
        if action == "param":
            value = round(self.rng.uniform(0.2, 0.4), 3)
            gcs.mav.param_set_send(1, 1, b"CRUISE_SPEED", value, mavlink.MAV_PARAM_TYPE_REAL32)
        elif action == "home":
            gcs.command_accepted(
                mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4
            )
            gcs.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_HOME, 0, 1, 0, 0, 0, 0, 0, 0)
        elif action == "mission":
            gcs.command_accepted(
                mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4
            )
            self.upload_all_but_the_ack()

    def upload_all_but_the_ack(self) -> None:
        """MISSION_COUNT and every requested item, returning once the last one is sent
        (the pilot then accepts the mission and writes it)."""
        gcs = self.gcs
        # A mission that differs from the kept one (the radius of the last item by a
        # fraction of a millimetre), or nothing would be written.
        last = dataclasses.replace(MISSION[-1], tolerance_m=RADIUS_M + self.rng.uniform(0, 1e-4))
        items = [encode(command) for command in (*MISSION[:-1], last)]
        gcs.mav.mission_count_send(1, 1, len(items), mavlink.MAV_MISSION_TYPE_MISSION)

        def requested() -> bool:
            for i, msg in enumerate(gcs.inbox):
                if msg.get_type() == "MISSION_REQUEST_INT" and msg.seq < len(items):
                    del gcs.inbox[i]
                    gcs.mav.send(mission_item_message(items[msg.seq], msg.seq))
                    return bool(msg.seq == len(items) - 1)
            return False

        self.until(requested, "the mission's item requests")

    def kill_when_writing(self, name: str) -> None:
        """SIGKILL the pilot the moment its write of ``name`` begins (the temporary file
        appears), or after ``WRITE_WAIT_S`` if it does not."""
        tmp = self.rig.state_dir / f".{name}.tmp"
        pilot = self.rig.pilot
        assert pilot is not None
        deadline = time.monotonic() + WRITE_WAIT_S
        while not tmp.exists() and time.monotonic() < deadline:
            pass  # a busy wait: the write lasts a millisecond or less
        with contextlib.suppress(ProcessLookupError):
            os.kill(pilot.pid, signal.SIGKILL)
        self.rig.kill_pilot(signal.SIGKILL)

    # -- one round ---------------------------------------------------------------------

    def round(self) -> None:
        rig, report = self.rig, self.report
        action = self.rng.choices(ACTIONS, WEIGHTS)[0]
        self.drive_for(self.rng.uniform(0.05, 3.0))
        self.act(action)
        report.actions[action] += 1
        if action == "drive" and self.rng.random() < 0.5:
            rig.kill_pilot(signal.SIGKILL)  # a moment of no write in particular
        else:
            self.kill_when_writing(WRITES[action])
        report.kills += 1
        self.check_files()
        data = (rig.state_dir / POSE_FILE).read_bytes()
        expected = PoseCheckpoint.decode(data).pose
        start, truth_start = len(self.recording.events), len(self.recording.truth)
        rig.start_pilot()
        self.gcs.inbox.clear()
        self.until(lambda: bool(self.events_since(start, "restart.pose_restored")), "restore")
        restored = self.events_since(start, "restart.pose_restored")[0]
        report.restores += 1
        got = (restored.data["x_m"], restored.data["y_m"], restored.data["heading_rad"])
        if got != (expected.x_m, expected.y_m, expected.heading_rad):
            raise CampaignError(f"round {report.kills}: restored {got}, checkpoint {expected}")
        report.exact_restores += 1
        self.gcs.hello(timeout_s=30.0)
        held = self.gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if held.result != mavlink.MAV_RESULT_DENIED:  # held: arming must be refused
            raise CampaignError(f"round {report.kills}: armed before the pose was confirmed")
        truth = self.truth_at_rest(truth_start)
        bearing = math.degrees(-truth.yaw_rad) % 360.0
        self.gcs.command_accepted(CMD_RESTART_HOLD, 2, 0, 0, bearing, truth.x_m, -truth.y_m)
        self.start_driving()

    def truth_at_rest(self, since: int) -> TruthRow:
        """The plant's truth once the rover has stopped after the restart. In lockstep the
        plant froze with the rover moving when the pilot died; the restarted pilot's SYNCs
        run it on, and the drives stop the wheels (their command timeout, 0.2 s, then
        braking, under 0.7 s): ``SETTLE_S`` of sim time after the first truth sample of
        the restarted run, however long the machine takes to get there."""

        def settled() -> bool:
            rows = self.recording.truth[since:]
            return bool(rows) and rows[-1].sim_time_s - rows[0].sim_time_s >= SETTLE_S

        self.until(settled, "the rover to stop after the restart")
        return self.recording.truth[-1]

    def check_files(self) -> None:
        for name, read in READERS.items():
            path = self.rig.state_dir / name
            if (self.rig.state_dir / f".{name}.tmp").exists():
                self.report.mid_write[name] += 1
            if path.exists():
                try:
                    read(path.read_bytes())
                except ValueError as exc:
                    raise CampaignError(f"round {self.report.kills}: {name} torn: {exc}") from exc

    # -- the verdict -------------------------------------------------------------------

    def judge(self) -> None:
        """Every completion at rest near the last goal; every done item passed by truth."""
        events, truth, report = self.recording.events, self.recording.truth, self.report
        previous_truth = 0
        last_by_passing = False
        for event_index, truth_index in sorted(self.marks):
            event = events[event_index]
            if event.kind == "mission.complete":
                report.missions_completed += 1
                report.completions_by_passing += last_by_passing
                goal = MISSION[-1]
                error = math.dist(_reference(truth[truth_index]), (goal.x_m, goal.y_m))
                report.completion_errors_m.append(error)
                continue
            seq = event.data.get("seq")
            if not isinstance(seq, int) or not 0 <= seq < len(MISSION):
                continue
            goal = MISSION[seq]
            window = truth[previous_truth : truth_index + 1] or truth[truth_index:]
            closest = min(math.dist(_reference(r), (goal.x_m, goal.y_m)) for r in window)
            # goal.passed comes just before the done it causes (its cycle, or the one before).
            last_by_passing = any(
                e.kind == "goal.passed" and 0.0 <= event.time_s - e.time_s <= 0.1
                for e in events[max(0, event_index - 8) : event_index]
            )
            report.items_done += 1
            if last_by_passing:
                report.items_passed += 1
                report.worst_passed_m = max(report.worst_passed_m, closest)
            else:
                report.worst_pass_m = max(report.worst_pass_m, closest)
            previous_truth = truth_index


@contextlib.contextmanager
def _campaign(seed: int, log: Callable[[str], None]) -> Iterator[_Campaign]:
    recording = Recording()
    with tempfile.TemporaryDirectory(prefix="morca-kill-") as tmp:
        settings = ProcessSettings(
            scenario=load_scenario("fig11"),
            scenario_file=scenario_dir() / "fig11.toml",
            stereo=False,
            answer_timeout_s=0.1,
            state_dir=Path(tmp),
            pilot_overrides=("state.checkpoint_rate_hz=50",),
        )
        with ProcessRig(settings, recording) as rig:
            yield _Campaign(rig, rig.gcs, recording, random.Random(seed), Report(), log)


def run(*, kills: int, seed: int = 18, log: Callable[[str], None] = lambda _line: None) -> Report:
    """Run a campaign of ``kills`` rounds (see the module docstring); ``CampaignError``
    at the first broken rule."""
    started = time.monotonic()
    with _campaign(seed, log) as campaign:
        gcs = campaign.gcs
        gcs.hello(timeout_s=WALL_LIMIT_S)
        upload_mission(gcs)
        campaign.start_driving()
        for _ in range(kills):
            campaign.round()
            log(f"round {campaign.report.kills}: {campaign.report.summary()}")
        done_before = len(campaign.events_since(0, "mission.complete"))
        campaign.until(
            lambda: len(campaign.events_since(0, "mission.complete")) > done_before,
            "mission completion after the last kill",
        )
        campaign.judge()
        campaign.report.wall_s = time.monotonic() - started
        return campaign.report


__all__ = ["MISSION", "PASSED_RADIUS_M", "RADIUS_M", "CampaignError", "Report", "run"]
