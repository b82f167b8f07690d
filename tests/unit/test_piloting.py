"""``PilotingLayer.step`` in a closed kinematic loop (``tests.support.pilot_loop``):
missions, avoidance, monitors and recoveries."""

from __future__ import annotations

import dataclasses
import math

import pytest

from pilot.commands import (
    ArcTurn,
    Cardinal,
    Follow,
    MoveTo,
    MoveToCommand,
    ObstacleBackup,
    SlopeBackDown,
    WaitCool,
)
from pilot.elevation import ElevationMapper
from pilot.outputs import CycleOutput, Mode
from pilot.reaction_table import AVOIDING, COOLING, DISARMED, DRIVING, IDLE, RECOVERING, SAFE_STOP
from pilot.types import (
    NodeHealth,
    Pose2D,
    Setpoints,
)
from tests.support import synthetic_stereo
from tests.support.pilot_loop import (
    KinematicRover,
    Loop,
    Rock,
    make_pilot,
    mission_complete,
    reference_xy,
    started,
)

# --- nominal missions --------------------------------------------------------------------


def test_a_move_to_mission_is_driven_to_its_goals() -> None:
    loop = started([MoveTo(1.0, 1.0), MoveTo(2.0, 0.0)], cruise_speed_m_s=0.2)
    first = loop.step()
    assert loop.pilot.state == DRIVING
    assert first.telemetry.mission_index == 0
    assert [e.kind for e in first.events][:4] == [
        "operator.input",  # mission loaded
        "operator.input",  # mode AUTO
        "fsm.state_changed",  # DISARMED -> IDLE on arm
        "operator.input",  # armed
    ]
    loop.run_until(mission_complete, max_s=120)
    done = loop.events("command.done")
    assert [e.data["seq"] for e in done] == [0, 1]
    assert all(e.data["how"] == "done" for e in done)
    rx, ry = reference_xy(loop.rover.pose)
    assert math.hypot(rx - 2.0, ry - 0.0) <= 0.12  # tolerance 0.10 + one cycle of travel
    out = loop.step()
    assert loop.pilot.state == IDLE
    assert out.setpoints.drive_enabled
    est = out.telemetry.pose
    truth = loop.rover.pose
    assert math.hypot(est.x_m - truth.x_m, est.y_m - truth.y_m) < 0.02


def test_the_trajectory_turns_hard_toward_the_goal_first() -> None:
    """Fig. 11: from (0, 0) heading 0 to (1, 1): strong turn first, then straight."""
    loop = started([MoveTo(1.0, 1.0)], cruise_speed_m_s=0.1)
    loop.run_until(mission_complete, max_s=60)
    curvatures = [abs(o.telemetry.motion.curvature_1_m) for o in loop.outputs]
    n = len(curvatures)
    assert max(curvatures[: n // 4]) > 1.5
    assert max(curvatures[n // 2 :]) < 0.3


def test_disarmed_or_held_outputs() -> None:
    pilot = make_pilot()
    loop = Loop(pilot)
    out = loop.step()
    assert pilot.state == DISARMED
    assert out.setpoints == Setpoints.stop()
    assert pilot.arm().accepted
    out = loop.step()
    assert pilot.state == IDLE
    assert out.setpoints.drive_enabled
    assert set(out.setpoints.wheel_velocity_rad_s) == {0.0}


# --- obstacle avoidance ------------------------------------------------------------------


def test_an_obstacle_ahead_triggers_the_two_turn_manoeuvre_and_the_goal_is_reached() -> None:
    loop = started([MoveTo(5.0, 0.0)], cruise_speed_m_s=0.2)
    loop.rocks = [Rock(2.6, 0.0, 0.15)]
    out = loop.run_until(lambda o: loop.pilot.state == AVOIDING, max_s=30)
    (planned,) = [e for e in out.events if e.kind == "avoidance.planned"]
    assert planned.data["rule"] == 2
    assert planned.data["cell"] == "CR"  # the rock is in front: the first free cell
    queue = list(loop.pilot.mission_queue)
    assert [type(c) for c in queue] == [ArcTurn, ArcTurn, MoveToCommand]
    assert queue[0].curvature_1_m < 0 < queue[1].curvature_1_m  # type: ignore[attr-defined]
    assert out.telemetry.command == "MOVE_TO (5.00, 0.00) m"
    assert out.telemetry.activity is not None
    assert out.telemetry.activity.startswith("TURN right")
    loop.run_until(mission_complete, max_s=120)
    assert loop.min_clearance_m > 0.05, "the rover touched the rock"
    assert min(o.telemetry.pose.y_m for o in loop.outputs) < -0.3  # went round on the right
    assert len(loop.events("avoidance.planned")) >= 1


def test_an_obstacle_seen_again_repeats_the_procedure() -> None:
    loop = started([MoveTo(5.0, 0.0)], cruise_speed_m_s=0.2)
    loop.rocks = [Rock(2.6, 0.0, 0.15), Rock(2.6, -0.75, 0.15)]
    loop.run_until(mission_complete, max_s=150)
    assert len(loop.events("avoidance.planned")) >= 2
    assert loop.min_clearance_m > 0.0


def test_a_very_close_obstacle_backs_up_first() -> None:
    loop = started([MoveTo(5.0, 0.0)], cruise_speed_m_s=0.2)
    loop.run_for(2.0)
    x0 = loop.rover.pose.x_m
    loop.rocks = [Rock(x0 + 0.30 + 0.15 + 0.12, 0.05, 0.12)]  # 15 cm from the front edge
    out = loop.run_until(lambda o: loop.pilot.state == AVOIDING, max_s=5)
    (planned,) = [e for e in out.events if e.kind == "avoidance.planned"]
    assert (planned.data["rule"], planned.data["action"]) == (1, "backup")
    assert [type(c) for c in loop.pilot.mission_queue] == [ObstacleBackup, MoveToCommand]
    loop.run_until(lambda o: any(e.kind == "command.done" for e in o.events), max_s=20)
    backed = x0 - min(o.telemetry.pose.x_m for o in loop.outputs[-400:])
    assert backed > 0.0
    loop.run_until(mission_complete, max_s=150)
    rules = [e.data["rule"] for e in loop.events("avoidance.planned")]
    assert rules[0] == 1
    assert 2 in rules  # then the free cell, as in Fig. 13
    assert loop.min_clearance_m > 0.0


def rock_at_body(pose: Pose2D, x_m: float, y_m: float, radius_m: float) -> Rock:
    """A rock at body-frame (``x_m``, ``y_m``) of ``pose`` (x forward, y left)."""
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    return Rock(pose.x_m + c * x_m - s * y_m, pose.y_m + s * x_m + c * y_m, radius_m)


def backup_done(out: CycleOutput) -> bool:
    return any(
        e.kind == "command.done" and str(e.data["command"]).startswith("BACKUP") for e in out.events
    )


def test_a_started_backup_is_completed_before_the_next_decision() -> None:
    """Rule 1's backup runs its whole 0.4 m although the maps taken while it backs up (the
    rock no longer very close) call for a two-turn; the next decision comes from a map
    taken after it, from where it ended."""
    loop = started([MoveTo(5.0, 0.0)], cruise_speed_m_s=0.2)
    loop.run_for(2.0)
    loop.rocks = [rock_at_body(loop.rover.pose, 0.30 + 0.15 + 0.12, 0.05, 0.12)]
    loop.run_until(lambda o: loop.pilot.state == AVOIDING, max_s=5)
    start = loop.rover.pose
    done = loop.run_until(backup_done, max_s=20)
    end = loop.rover.pose
    assert math.hypot(end.x_m - start.x_m, end.y_m - start.y_m) >= 0.39
    assert [e.data["rule"] for e in loop.events("avoidance.planned")] == [1]
    done_s = done.telemetry.stamp_s
    loop.run_until(lambda o: any(e.kind == "avoidance.planned" for e in o.events), max_s=5)
    second = loop.events("avoidance.planned")[1]
    assert second.data["rule"] == 2
    assert second.time_s > done_s


def test_rule_1_backs_up_along_the_path_the_rover_came() -> None:
    """Turning toward a goal off to the left, the rover meets a very close rock: its
    backup retraces the curved path it came along (ground its body has just covered, where
    a straight line back would leave it for the outside of the turn), and is done after
    0.4 m of travel."""
    loop = started([MoveTo(1.5, 3.0)], cruise_speed_m_s=0.2)
    loop.run_for(4.0)
    start = loop.rover.pose
    assert start.heading_rad > math.radians(30.0)  # in the turn
    loop.rocks = [rock_at_body(start, 0.30 + 0.15 + 0.12, 0.05, 0.12)]
    loop.run_until(lambda o: loop.pilot.state == AVOIDING, max_s=5)
    (backup, _) = list(loop.pilot.mission_queue)
    assert isinstance(backup, ObstacleBackup)
    assert backup.track_xy
    begin = len(loop.outputs)
    came = [reference_xy(o.telemetry.pose) for o in loop.outputs]
    loop.run_until(backup_done, max_s=20)
    path = [reference_xy(o.telemetry.pose) for o in loop.outputs[begin:]]
    # The wheels first decelerate from 0.2 m/s (~8 cm on along the turn); from where the
    # rover is back at its decision point, it is on the path it came along.
    ahead = max(range(len(path) // 2), key=lambda k: math.dist(path[k], path[0]))
    back = next(k for k in range(ahead, len(path)) if math.dist(path[k], path[0]) < 0.01)
    off_m = max(min(math.dist(p, q) for q in came) for p in path[back:])
    assert off_m < 0.02
    assert math.dist(path[0], path[-1]) > 0.15  # 0.4 m of travel, out and back included
    assert loop.rover.pose.heading_rad < start.heading_rad - math.radians(5.0)


def test_a_running_two_turn_is_kept_unless_a_danger_appears_in_its_sweep() -> None:
    """While the first (right) arc runs, a very close rock on the left — outside what a
    right arc sweeps — changes nothing; one very close in CR, where the arc turns the
    front, is a new danger: the turns are replaced by a backup (rule 1)."""
    loop = started([MoveTo(5.0, 0.0)], cruise_speed_m_s=0.2)
    ahead = Rock(2.6, 0.0, 0.15)
    loop.rocks = [ahead]
    loop.run_until(lambda o: loop.pilot.state == AVOIDING, max_s=30)
    turns = list(loop.pilot.mission_queue)[:2]
    assert [type(c) for c in turns] == [ArcTurn, ArcTurn]
    loop.rocks = [ahead, rock_at_body(loop.rover.pose, 0.30 + 0.12 + 0.08, 0.38, 0.08)]
    loop.run_for(1.0)
    assert len(loop.events("avoidance.planned")) == 1
    assert list(loop.pilot.mission_queue)[:2] == turns
    loop.rocks = [ahead, rock_at_body(loop.rover.pose, 0.30 + 0.12 + 0.08, -0.36, 0.08)]
    loop.run_until(lambda o: any(e.kind == "avoidance.planned" for e in o.events), max_s=1)
    assert loop.events("avoidance.planned")[-1].data["rule"] == 1
    assert [type(c) for c in loop.pilot.mission_queue] == [ObstacleBackup, MoveToCommand]


def test_a_remembered_rock_out_of_view_steers_rule_2_to_a_cell_it_can_reach() -> None:
    """A rock seen in CR while holding, then out of view (fig13's case of 2026-12-13: beside
    the rover), stays in the obstacle memory: with a rock ahead in MF, rule 2's first free
    cell CR would swing the rover into it, so a later one in the scan, shifting left (CF
    or CL), is chosen. With nothing remembered the same map gives CR."""

    def decision_with(remembered: list[Rock]) -> str:
        pilot = make_pilot()
        assert pilot.load_mission([MoveTo(5.0, 0.0)]).accepted
        assert pilot.arm().accepted
        loop = Loop(pilot)  # HOLD: maps are remembered, not acted on
        loop.rocks = remembered
        loop.run_for(0.5)
        assert loop.events("avoidance.planned") == []
        loop.rocks = [Rock(1.05, 0.0, 0.12)]
        assert pilot.set_mode(Mode.AUTO).accepted
        loop.run_until(lambda o: any(e.kind == "avoidance.planned" for e in o.events), max_s=1)
        return str(loop.events("avoidance.planned")[0].data["cell"])

    assert decision_with([Rock(0.5, -0.42, 0.06)]) in ("CF", "CL")
    assert decision_with([]) == "CR"


def test_a_return_arc_into_a_remembered_rock_is_given_up_for_the_gated_steering() -> None:
    """A rock ahead in MF gives CR: a right arc, then the arc back left. A second rock,
    seen on the left while the first arc turns, is where that return arc's next 0.5 m
    would take the rover: not even a third of its curvature keeps 5 cm off it, so the arc
    is given up (``command_done``, how "given up") and MOVE_TO's gated steering drives
    on; the rover touches neither rock and goes on to the goal. Measured cause: marsyard
    seed 1, a full return arc into a 21 cm rock at the turn's inner side."""
    loop = started([MoveTo(5.0, 0.0)])
    loop.rocks = [Rock(1.45, 0.0, 0.12), Rock(1.7, -0.5, 0.1)]
    loop.run_until(lambda o: any(e.kind == "mission.complete" for e in o.events), max_s=90)
    done = loop.events("command.done")
    given_up = [e for e in done if str(e.data["how"]).startswith("given up")]
    assert len(given_up) == 1
    assert str(given_up[0].data["command"]).startswith("TURN left")
    assert loop.events("avoidance.planned")[0].data["cell"] == "CR"
    assert loop.min_clearance_m > 0.05
    assert loop.events("mission.complete")


def test_a_stereo_frame_goes_through_the_real_mapper_into_the_manoeuvre() -> None:
    """The lockstep path: a rendered pair (rock in MF) given to ``step``; a bad frame is
    skipped with an event and the rover keeps driving."""
    loop = started([MoveTo(5.0, 0.0)], ElevationMapper(), cruise_speed_m_s=0.1)
    loop.run_for(0.5)
    rock = synthetic_stereo.Rock(1.05, 0.0, 0.10, 0.15)
    good = synthetic_stereo.render_pair(
        synthetic_stereo.Scene(rocks=(rock,)), seed=7, cycle=loop.cycle
    )
    bad = dataclasses.replace(good, baseline_m=0.0)
    out = loop.step(stereo=bad)
    (skipped,) = [e for e in out.events if e.kind == "perception.frame_skipped"]
    assert "baseline_m" in skipped.message
    assert loop.pilot.state == DRIVING
    out = loop.step(stereo=dataclasses.replace(good, cycle=loop.cycle))
    assert out.telemetry.occupancy is not None
    assert [c for c, busy in out.telemetry.occupancy.items() if busy] == ["MF"]
    (planned,) = [e for e in out.events if e.kind == "avoidance.planned"]
    assert (planned.data["rule"], planned.data["cell"]) == (2, "CR")
    assert loop.pilot.state == AVOIDING


# --- monitors and recoveries ---------------------------------------------------------------


def test_large_tilt_backs_down_then_a_second_one_holds_the_mission() -> None:
    loop = started([MoveTo(5.0, 0.0)], cruise_speed_m_s=0.2)
    loop.pitch = lambda t: math.radians(-30.0) if 2.0 <= t < 2.5 or 10.0 <= t < 10.5 else 0.0
    out = loop.run_until(lambda o: loop.pilot.state == RECOVERING, max_s=5)
    assert "tilt.large" in [e.kind for e in out.events]
    assert [type(c) for c in loop.pilot.mission_queue] == [SlopeBackDown, MoveToCommand]
    x_before = out.telemetry.pose.x_m
    loop.run_until(lambda o: loop.pilot.state == DRIVING, max_s=10)
    assert loop.outputs[-1].telemetry.pose.x_m == pytest.approx(x_before - 0.5, abs=0.05)
    out = loop.run_until(lambda o: loop.pilot.state == IDLE, max_s=15)
    assert loop.pilot.mode is Mode.HOLD
    assert [e.kind for e in out.events if e.kind == "recovery.mission_held"] == [
        "recovery.mission_held"
    ]
    assert [type(c) for c in loop.pilot.mission_queue] == [MoveToCommand]  # kept


def test_overtemperature_pauses_until_cooled_then_resumes() -> None:
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2)
    loop.temperature = lambda t: 75.0 if 2.0 <= t < 6.0 else 50.0
    out = loop.run_until(lambda o: loop.pilot.state == COOLING, max_s=5)
    assert "motor.overtemp" in [e.kind for e in out.events]
    assert [type(c) for c in loop.pilot.mission_queue] == [WaitCool, MoveToCommand]
    loop.run_for(2.0)
    out = loop.outputs[-1]
    assert out.setpoints.drive_enabled  # paused, holding
    assert set(out.setpoints.wheel_velocity_rad_s) == {0.0}
    out = loop.run_until(lambda o: loop.pilot.state == DRIVING, max_s=10)
    assert loop.now_s >= 6.0
    assert "motor.cooled" in [e.kind for o in loop.outputs[-3:] for e in o.events]
    loop.run_until(mission_complete, max_s=60)


def test_a_silent_node_stops_safely_until_re_armed() -> None:
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2)
    loop.health = lambda t: {"wheel_RM": NodeHealth.SILENT if t >= 2.0 else NodeHealth.OK}
    out = loop.run_until(lambda o: loop.pilot.state == SAFE_STOP, max_s=5)
    assert {"node.silent", "recovery.safe_stop"} <= {e.kind for e in out.events}
    assert out.setpoints == Setpoints.stop()
    loop.run_for(1.0)
    assert all(o.setpoints == Setpoints.stop() for o in loop.outputs[-50:])
    assert not loop.pilot.arm().accepted  # not from SAFE_STOP
    assert loop.pilot.disarm().accepted
    reply = loop.pilot.arm()
    assert not reply.accepted
    assert "wheel_RM" in reply.reason
    loop.health = lambda t: {"wheel_RM": NodeHealth.OK}
    loop.step()
    assert loop.pilot.arm().accepted
    loop.run_until(mission_complete, max_s=60)  # the mission was kept


def test_a_jammed_steering_stops_safely() -> None:
    loop = started([MoveTo(1.0, 1.0)], cruise_speed_m_s=0.2)
    loop.rover.jammed_steer = 0  # LF stuck straight; the turn toward (1, 1) needs it
    out = loop.run_until(lambda o: loop.pilot.state == SAFE_STOP, max_s=5)
    (jam,) = [e for e in out.events if e.kind == "steering.jammed"]
    assert jam.data["steer"] == "LF"
    assert out.setpoints == Setpoints.stop()


def test_drives_that_do_not_obey_stop_the_rover_and_are_released_at_once() -> None:
    """Another node drives the wheels backwards while the pilot commands forward."""
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2)
    loop.run_until(lambda o: loop.rover.pose.x_m > 0.5, max_s=10)
    spoofed_at_s = loop.now_s
    loop.rover.spoofed_rad_s = -8.0
    out = loop.run_until(lambda o: not o.setpoints.drive_enabled, max_s=2)
    assert loop.pilot.state == SAFE_STOP
    (bad,) = loop.events("drive.disobeyed")
    assert bad.data["drive"] == "LF"
    assert bad.time_s - spoofed_at_s <= 0.5
    assert out.setpoints.release_now  # the drives are released at once, not braked
    loop.step()
    assert loop.outputs[-1].setpoints == Setpoints.stop()


def test_obeying_drives_raise_nothing_over_a_whole_mission() -> None:
    loop = started([MoveTo(2.0, 1.0), MoveTo(0.0, 2.0)], cruise_speed_m_s=0.3)
    loop.run_until(mission_complete, max_s=120)
    assert not [e for o in loop.outputs for e in o.events if e.kind == "drive.disobeyed"]


def test_diagnosis_takes_the_most_urgent_event_of_a_cycle_first() -> None:
    """Tilt (CRITICAL) and over-temperature (WARNING) in the same cycle: the back-down is
    planned first, then the pause goes in front of it. The other order would have ignored
    the tilt (nothing reacts to a tilt while COOLING)."""
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2)
    loop.pitch = lambda t: math.radians(-30.0) if t >= 2.0 else 0.0
    loop.temperature = lambda t: 80.0 if t >= 2.0 else 40.0
    out = loop.run_until(lambda o: loop.pilot.state == COOLING, max_s=5)
    assert {"tilt.large", "motor.overtemp"} <= {e.kind for e in out.events}
    assert [type(c) for c in loop.pilot.mission_queue] == [WaitCool, SlopeBackDown, MoveToCommand]
    changes = [
        (e.data["source"], e.data["target"]) for e in out.events if e.kind == "fsm.state_changed"
    ]
    assert changes == [("DRIVING", "RECOVERING"), ("RECOVERING", "COOLING")]


def test_motors_hot_while_held_cool_down_before_driving_again() -> None:
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2)
    loop.run_for(1.0)
    assert loop.pilot.set_mode(Mode.HOLD).accepted
    loop.temperature = lambda t: 80.0 if t < 4.0 else 40.0
    loop.run_for(1.0)
    assert loop.pilot.state == IDLE  # a held rover just reports the overheating
    assert loop.events("motor.overtemp")
    assert loop.pilot.set_mode(Mode.AUTO).accepted
    loop.step()
    assert loop.pilot.state == COOLING
    assert [type(c) for c in loop.pilot.mission_queue] == [WaitCool, MoveToCommand]
    loop.run_until(mission_complete, max_s=60)
    assert loop.now_s > 4.0


def test_too_few_encoders_stop_safely() -> None:
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2)
    loop.invalid_wheels = lambda t: (0, 1, 2, 3) if t >= 1.0 else ()
    out = loop.run_until(lambda o: loop.pilot.state == SAFE_STOP, max_s=3)
    assert "estimator.odometry_degraded" in [e.kind for e in out.events]


def test_passed_goal_completes_the_command() -> None:
    """A goal inside the rover's turning circle: it cannot be reached, only passed."""
    loop = started([MoveTo(0.1, 0.3, tolerance_m=0.05)], cruise_speed_m_s=0.2)
    loop.run_until(mission_complete, max_s=30)
    (done,) = loop.events("command.done")
    assert done.data["how"] == "passed"
    (passed,) = loop.events("goal.passed")
    assert float(passed.data["distance_m"]) <= 0.30


def test_with_the_final_condition_off_the_rover_comes_back_to_the_goal() -> None:
    """Fig. 11's experiment: the detector off, the rover overpasses the goal and the
    fuzzy controller brings it back, again and again."""
    loop = started([MoveTo(1.0, 1.0)], cruise_speed_m_s=0.2, final_condition_enabled=False)
    loop.run_for(60.0)
    assert not loop.events("command.done")
    assert not loop.events("goal.passed")
    distances = [
        math.hypot(x - 1.0, y - 1.0)
        for x, y in (reference_xy(o.telemetry.pose) for o in loop.outputs)
    ]
    visits = 0
    away = True
    for d in distances:
        if away and d < 0.10:
            visits, away = visits + 1, False
        elif d > 0.30:
            away = True
    assert visits >= 2, "the rover did not come back to the overpassed goal"


def test_a_failed_command_holds_the_mission() -> None:
    loop = started([MoveTo(9.0, 0.0, timeout_s=1.0), MoveTo(0.0, 1.0)], cruise_speed_m_s=0.2)
    out = loop.run_until(lambda o: any(e.kind == "command.failed" for e in o.events), max_s=3)
    assert loop.pilot.state == IDLE
    assert loop.pilot.mode is Mode.HOLD
    assert "recovery.mission_held" in [e.kind for e in out.events]
    assert [c.seq for c in loop.pilot.mission_queue] == [1]
    assert loop.pilot.set_mode(Mode.AUTO).accepted
    loop.run_until(mission_complete, max_s=60)


def test_event_lifo_overflow_is_reported_and_the_most_urgent_kept() -> None:
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2, event_capacity=1)
    loop.pitch = lambda t: math.radians(-30.0) if t >= 1.0 else 0.0
    loop.health = lambda t: {"imu": NodeHealth.FAULT if t >= 1.0 else NodeHealth.OK}
    out = loop.run_until(lambda o: loop.pilot.state == SAFE_STOP, max_s=3)
    (overflow,) = [e for e in out.events if e.kind == "queue.overflow"]
    assert overflow.data["queue"] == "events"
    assert out.telemetry.queues["events"].overflows == 1


def test_a_recovery_that_does_not_fit_stops_safely() -> None:
    """With no room kept for recoveries the manoeuvre cannot be inserted: the pilot stops
    rather than drive on into the obstacle."""
    loop = started([MoveTo(5.0, 0.0)], cruise_speed_m_s=0.2, mission_capacity=1, recovery_reserve=1)
    loop.rocks = [Rock(2.6, 0.0, 0.15)]
    out = loop.run_until(lambda o: loop.pilot.state == SAFE_STOP, max_s=30)
    (overflow,) = [e for e in out.events if e.kind == "queue.overflow"]
    assert overflow.data["queue"] == "commands"
    assert [type(c) for c in loop.pilot.mission_queue] == [MoveToCommand]  # nothing half-inserted
    assert out.setpoints == Setpoints.stop()


# --- operator inputs -----------------------------------------------------------------------


def test_guided_targets_are_driven_to_and_replace_each_other() -> None:
    pilot = make_pilot(cruise_speed_m_s=0.2)
    loop = Loop(pilot)
    assert pilot.load_mission([Follow.toward(Cardinal.N, 10.0)]).accepted
    assert pilot.arm().accepted
    assert pilot.set_mode(Mode.GUIDED).accepted
    assert pilot.set_guided_target(1.0, -1.0).accepted
    loop.run_for(2.0)
    assert pilot.state == DRIVING
    assert pilot.set_guided_target(0.0, 1.0).accepted  # modified in place
    assert len(pilot.guided_queue) == 1
    loop.run_until(lambda o: pilot.state == IDLE, max_s=60)
    rx, ry = reference_xy(loop.rover.pose)
    assert math.hypot(rx, ry - 1.0) < 0.15
    assert [type(c).__name__ for c in pilot.mission_queue] == ["FollowCommand"]  # untouched


def test_mission_inputs_are_checked() -> None:
    pilot = make_pilot(mission_capacity=2)
    reply = pilot.load_mission([MoveTo(1.0, 0.0)] * 3)
    assert not reply.accepted
    assert "capacity" in reply.reason
    assert not list(pilot.mission)
    assert pilot.load_mission([MoveTo(1.0, 0.0), MoveTo(2.0, 0.0)]).accepted
    assert [spec.seq for spec in pilot.mission[:2]] == [0, 1]
    assert not pilot.set_current(5).accepted
    assert pilot.set_current(1).accepted
    assert [c.seq for c in pilot.mission_queue] == [1]
    assert not pilot.set_speed(0.0).accepted
    assert not pilot.set_speed(math.inf).accepted
    assert pilot.set_speed(0.3).accepted
    assert not pilot.set_guided_target(math.nan, 0.0).accepted
    assert pilot.clear_mission().accepted
    assert len(pilot.mission_queue) == 0
    with pytest.raises(ValueError, match="dt_s"):
        pilot.step(0.0, 0.0, KinematicRover().samples(0))


def test_set_speed_changes_the_driving_speed() -> None:
    loop = started([Follow.toward(Cardinal.N, 20.0)], cruise_speed_m_s=0.1)
    loop.run_for(3.0)
    assert loop.outputs[-1].telemetry.motion.speed_m_s == pytest.approx(0.1)
    assert loop.pilot.set_speed(0.25).accepted
    loop.run_for(3.0)
    assert loop.outputs[-1].telemetry.motion.speed_m_s == pytest.approx(0.25)
    assert loop.outputs[-1].telemetry.cruise_speed_m_s == 0.25


def test_state_changes_fired_between_steps_come_out_with_the_next_step() -> None:
    """Arming and disarming change the FSM's state between steps; the next step reports
    each change, at its own time, in the order it happened."""
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2)
    first = loop.step()
    said = [
        (e.data["source"], e.data["target"], e.data["trigger"])
        if e.kind == "fsm.state_changed"
        else e.message
        for e in first.events
        if e.kind in ("fsm.state_changed", "operator.input")
    ]
    assert said == [
        "mission loaded: 1 items",
        "mode AUTO",
        ("DISARMED", "IDLE", "arm"),
        "armed",
        ("IDLE", "DRIVING", "dispatch_planner"),
    ]
    loop.run_for(0.5)
    assert loop.pilot.disarm().accepted
    now_s = loop.now_s
    out = loop.step()
    (change,) = [e for e in out.events if e.kind == "fsm.state_changed"]
    assert (change.data["source"], change.data["target"]) == ("DRIVING", "DISARMED")
    assert change.time_s == now_s
