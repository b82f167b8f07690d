"""Live tuning: ``PilotingLayer.retune`` (forward controllers) and ``reconfigure`` (the rest).

Run in the closed kinematic loop of ``tests/unit/test_piloting.py`` (real estimator,
queues, FSM, commands, fuzzy controllers and coordinator; the test-side rover honours
the kinematic contract). The point of each test: a change made while a command runs is
used from the next cycle, and the command keeps its progress.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from pilot.commands import (
    Border,
    BorderCommand,
    Cardinal,
    Follow,
    FollowCommand,
    ForwardTuning,
    Landmark,
    MoveTo,
    MoveToCommand,
    QueuedPlannerCommand,
    Reach,
    ReachCommand,
    build,
)
from pilot.forward import (
    BorderParams,
    BorderRock,
    FollowLine,
    ForwardController,
    GoToVector,
    GoToWaypoint,
    Side,
    TrackingParams,
    VectorParams,
    WaypointParams,
)
from pilot.geometry import ROCKY7
from pilot.layer import PilotingLayer
from pilot.outputs import Mode
from pilot.params import PilotParams
from tests.support.pilot_loop import Loop, make_pilot, reference_xy


def running(mission: list[Border | Follow | MoveTo | Reach], **params: object) -> Loop:
    pilot = make_pilot(None, cruise_speed_m_s=0.2, **params)
    assert pilot.load_mission(mission).accepted
    assert pilot.set_mode(Mode.AUTO).accepted
    assert pilot.arm().accepted
    return Loop(pilot)


def command_done(loop: Loop) -> bool:
    return any(e.kind == "command.done" for e in loop.outputs[-1].events)


def controller_of(command: QueuedPlannerCommand) -> ForwardController | None:
    """The command's controller now (a call, so each read is fresh for the type checker)."""
    return command.controller


def front(pilot: PilotingLayer) -> object:
    item = pilot.mission_queue.peek()
    assert item is not None
    return item


# --- the running command keeps its progress ----------------------------------------------


def test_a_retuned_follow_keeps_its_start_point_and_progress() -> None:
    heading = 0.5
    loop = running([Follow(heading, 2.0)])
    loop.run_for(3.0)
    command = front(loop.pilot)
    assert isinstance(command, FollowCommand)
    origin, started_s = command.origin_xy, command.started_s
    progress = command.progress_m(loop.outputs[-1].telemetry.pose)
    assert 0.4 < progress < 1.0

    tuning = dataclasses.replace(
        loop.pilot.tuning, tracking=TrackingParams(approach_angle_rad=0.4, offset_band_m=0.3)
    )
    assert loop.pilot.retune(tuning).accepted
    assert front(loop.pilot) is command
    assert (command.origin_xy, command.started_s) == (origin, started_s)
    assert command.progress_m(loop.outputs[-1].telemetry.pose) == progress
    assert isinstance(command.controller, FollowLine)
    assert command.controller.params is tuning.tracking
    assert command.controller.point_m == origin

    loop.run_until(lambda o: command_done(loop), max_s=30)
    # Done 2.0 m along the line from the *original* start point, not from the retune.
    rx, ry = reference_xy(loop.outputs[-1].telemetry.pose)
    along = (rx - origin[0]) * math.cos(heading) + (ry - origin[1]) * math.sin(heading)
    assert along == pytest.approx(2.0, abs=0.01)


def test_a_retuned_border_keeps_its_swept_angle() -> None:
    rock = Landmark(0.0, 1.0, 0.3, name="rock")
    loop = running([Border(rock, clearance_m=0.5, side=Side.LEFT, sweep_rad=math.pi)])
    loop.step()
    start_angle = math.atan2(
        reference_xy(loop.outputs[-1].telemetry.pose)[1] - rock.y_m,
        reference_xy(loop.outputs[-1].telemetry.pose)[0] - rock.x_m,
    )
    loop.run_for(6.0)
    command = front(loop.pilot)
    assert isinstance(command, BorderCommand)
    swept = command.swept_rad
    assert 0.8 < swept < 2.0

    border = BorderParams(approach_angle_rad=0.6, offset_band_m=0.3, max_curvature_1_m=3.0)
    assert loop.pilot.retune(dataclasses.replace(loop.pilot.tuning, border=border)).accepted
    assert command.swept_rad == swept
    assert isinstance(command.controller, BorderRock)
    assert command.controller.params.approach_angle_rad == 0.6
    assert command.controller.params.clearance_m == 0.5  # the spec's, kept

    loop.run_until(lambda o: command_done(loop), max_s=60)
    rx, ry = reference_xy(loop.outputs[-1].telemetry.pose)
    end_angle = math.atan2(ry - rock.y_m, rx - rock.x_m)
    # Half a turn around the rock in all, counted from the start of the command.
    assert math.remainder(end_angle - start_angle - math.pi, math.tau) == pytest.approx(
        0.0, abs=0.02
    )


def test_a_retuned_move_to_keeps_its_goal_and_arrives() -> None:
    loop = running([MoveTo(2.0, 1.0)])
    loop.run_for(2.0)
    command = front(loop.pilot)
    assert isinstance(command, MoveToCommand)
    waypoint = WaypointParams(band_rad=math.radians(20.0), max_curvature_1_m=1.0)
    assert loop.pilot.retune(dataclasses.replace(loop.pilot.tuning, waypoint=waypoint)).accepted
    assert isinstance(command.controller, GoToWaypoint)
    assert command.controller.params is waypoint
    assert command.goal_xy == command.controller.goal_m == (2.0, 1.0)
    loop.run_until(lambda o: command_done(loop), max_s=60)
    rx, ry = reference_xy(loop.outputs[-1].telemetry.pose)
    assert math.hypot(rx - 2.0, ry - 1.0) <= 0.11


def test_a_retuned_reach_keeps_its_approach_line() -> None:
    rock = Landmark(3.0, 1.0, 0.2, name="rock")
    loop = running([Reach(rock, standoff_m=0.3)])
    loop.run_for(3.0)
    command = front(loop.pilot)
    assert isinstance(command, ReachCommand)
    goal, approach = command.goal_xy, command.approach_rad
    vector = VectorParams(band_rad=math.radians(10.0), aim_fraction=0.3)
    assert loop.pilot.retune(dataclasses.replace(loop.pilot.tuning, vector=vector)).accepted
    assert (command.goal_xy, command.approach_rad) == (goal, approach)
    assert isinstance(command.controller, GoToVector)
    assert command.controller.params is vector
    assert command.controller.goal_m == goal
    loop.run_until(lambda o: command_done(loop), max_s=60)
    assert command.front_range_m(loop.outputs[-1].telemetry.pose) <= 0.3 + 0.1


# --- queued and later commands ------------------------------------------------------------


def test_queued_and_later_commands_use_the_new_tuning() -> None:
    loop = running([MoveTo(1.0, 0.0), Follow.toward(Cardinal.W, 1.0)])
    loop.run_for(1.0)
    queued = list(loop.pilot.mission_queue)[1]
    assert isinstance(queued, FollowCommand)
    assert controller_of(queued) is None  # its line starts where the rover is at start
    tracking = TrackingParams(approach_angle_rad=0.5)
    tuning = dataclasses.replace(loop.pilot.tuning, tracking=tracking)
    assert loop.pilot.retune(tuning).accepted
    assert queued.tuning is tuning
    loop.run_until(lambda o: loop.pilot.mission_queue.peek() is queued, max_s=30)
    loop.step()
    line = controller_of(queued)
    assert isinstance(line, FollowLine)
    assert line.params is tracking

    # Built after the retune: a restarted mission and a GUIDED target.
    assert loop.pilot.set_current(0).accepted
    assert all(
        isinstance(c, QueuedPlannerCommand) and c.tuning is tuning for c in loop.pilot.mission_queue
    )
    assert loop.pilot.set_mode(Mode.GUIDED).accepted
    assert loop.pilot.set_guided_target(0.0, 2.0).accepted
    (guided,) = list(loop.pilot.guided_queue)
    assert isinstance(guided, MoveToCommand)
    assert guided.tuning is tuning
    # A queued GUIDED target is retuned too.
    again = dataclasses.replace(tuning, waypoint=WaypointParams(band_rad=0.2))
    assert loop.pilot.retune(again).accepted
    assert guided.tuning is again
    assert isinstance(guided.controller, GoToWaypoint)
    assert guided.controller.params.band_rad == 0.2


def test_retune_events_and_telemetry() -> None:
    loop = running([MoveTo(2.0, 0.0)])
    loop.step()
    tuning = dataclasses.replace(loop.pilot.tuning, waypoint=WaypointParams(band_rad=0.3))
    assert loop.pilot.retune(tuning).accepted
    assert loop.pilot.tuning is tuning
    out = loop.step()
    assert [e.message for e in out.events if e.kind == "operator.input"] == [
        "forward tuning changed"
    ]


# --- refusals -----------------------------------------------------------------------------


def test_a_retune_that_changes_the_geometry_is_refused_and_changes_nothing() -> None:
    loop = running([Follow.toward(Cardinal.N, 3.0), MoveTo(0.0, 0.0)])
    loop.run_for(1.0)
    before = loop.pilot.tuning
    other = dataclasses.replace(ROCKY7, wheel_radius_m=0.07)
    reply = loop.pilot.retune(dataclasses.replace(before, geometry=other))
    assert not reply.accepted
    assert "geometry" in reply.reason
    assert loop.pilot.tuning is before
    assert all(
        isinstance(c, QueuedPlannerCommand) and c.tuning is before for c in loop.pilot.mission_queue
    )
    # The same guard on one command alone.
    command = front(loop.pilot)
    assert isinstance(command, FollowCommand)
    controller = command.controller
    with pytest.raises(ValueError, match="geometry"):
        command.retune(ForwardTuning(geometry=other))
    assert command.tuning is before
    assert command.controller is controller


def test_forward_tuning_is_validated_when_built() -> None:
    with pytest.raises(ValueError, match="min_border_clearance_m"):
        ForwardTuning(min_border_clearance_m=0.1)
    with pytest.raises(ValueError, match="min_border_clearance_m"):
        ForwardTuning(min_border_clearance_m=math.nan)
    with pytest.raises(ValueError, match="front_x_m"):
        ForwardTuning(front_x_m=math.inf)
    with pytest.raises(ValueError, match="band_rad"):
        WaypointParams(band_rad=0.0)


def test_the_border_clearance_floor_raises_a_smaller_clearance_only() -> None:
    rock = Landmark(0.0, 1.0, 0.3)
    tuning = ForwardTuning(min_border_clearance_m=0.6)
    low = build(Border(rock, clearance_m=0.3), tuning)
    high = build(Border(rock, clearance_m=0.9), tuning)
    assert isinstance(low, BorderCommand)
    assert isinstance(high, BorderCommand)
    assert low.clearance_m == 0.6
    assert isinstance(low.controller, BorderRock)
    assert low.controller.params.clearance_m == 0.6
    assert high.clearance_m == 0.9
    # A clearance the controller cannot hold is still refused, floor or not.
    with pytest.raises(ValueError, match="clearance"):
        build(Border(rock, clearance_m=0.1), tuning)


def test_reconfigure_applies_live_values_and_refuses_fixed_ones() -> None:
    loop = running([MoveTo(3.0, 0.0)])
    loop.step()
    pilot = loop.pilot
    changed = dataclasses.replace(pilot.params, tilt_limit_rad=0.3, tilt_clear_rad=0.2, hot_c=60.0)
    assert pilot.reconfigure(changed).accepted
    assert pilot.params is changed
    assert (pilot.monitors.tilt.limit_rad, pilot.monitors.tilt.clear_rad) == (0.3, 0.2)
    assert pilot.monitors.temperature.hot_c == 60.0

    reply = pilot.reconfigure(dataclasses.replace(changed, mission_capacity=10))
    assert not reply.accepted
    assert "mission_capacity" in reply.reason
    assert pilot.set_speed(0.4).accepted
    reply = pilot.reconfigure(dataclasses.replace(changed, max_speed_m_s=0.3))
    assert not reply.accepted
    assert "cruise speed" in reply.reason
    assert pilot.params is changed


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"tilt_clear_rad": 0.5, "tilt_limit_rad": 0.4}, "tilt_clear_rad"),
        ({"tilt_limit_rad": 1.6}, "tilt_limit_rad"),
        ({"resume_c": 70.0}, "resume_c < hot_c"),
        ({"passed_goal_radius_m": 0.0}, "passed_goal_radius_m"),
        ({"hot_c": math.nan}, "finite"),
        ({"cool_timeout_s": -1.0}, "cool_timeout_s"),
    ],
)
def test_inconsistent_pilot_params_are_refused_with_a_clear_error(
    changes: dict[str, float], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(PilotParams(), **changes)  # type: ignore[arg-type]
