"""Planner commands and recovery directives: start / verify (done, failed) semantics.

The commands are driven on an exact kinematic model of ``BodyMotion`` (the reference point
moves along the rover axis at ``speed``, turning at ``speed * curvature``), the contract
``pilot.motion.body`` states; the real fuzzy controllers of ``pilot.forward`` steer.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from pilot.commands import (
    ArcTurn,
    Border,
    Cardinal,
    Climb,
    CommandContext,
    CommandKind,
    Follow,
    ForwardTuning,
    Landmark,
    MoveTo,
    ObstacleBackup,
    QueuedCommand,
    Reach,
    SlopeBackDown,
    Status,
    WaitCool,
    build,
)
from pilot.forward import Side, reference_point_m
from pilot.geometry import ROCKY7
from pilot.motion import BodyMotion
from pilot.types import Pose2D

TUNING = ForwardTuning()
DT_S = 0.05


def ctx(
    pose: Pose2D,
    *,
    now_s: float = 0.0,
    odometer_m: float = 0.0,
    pitch_rad: float = 0.0,
    hot: bool = False,
) -> CommandContext:
    return CommandContext(
        now_s=now_s,
        pose=pose,
        odometer_m=odometer_m,
        roll_rad=0.0,
        pitch_rad=pitch_rad,
        cruise_speed_m_s=0.2,
        motors_hot=hot,
    )


def advance(pose: Pose2D, motion: BodyMotion, dt_s: float) -> Pose2D:
    """Move the body reference point exactly along the arc; return the body-origin pose."""
    px, py = reference_point_m(pose, ROCKY7)
    ds = motion.speed_m_s * dt_s
    dh = ds * motion.curvature_1_m
    h = pose.heading_rad
    if abs(dh) < 1e-12:
        px += ds * math.cos(h)
        py += ds * math.sin(h)
    else:
        r = 1.0 / motion.curvature_1_m
        px += r * (math.sin(h + dh) - math.sin(h))
        py -= r * (math.cos(h + dh) - math.cos(h))
    h += dh
    ahead = -ROCKY7.pivot_x_m
    return Pose2D(px + ahead * math.cos(h), py + ahead * math.sin(h), h)


def run(
    command: QueuedCommand,
    pose: Pose2D,
    *,
    max_s: float = 200.0,
    pitch: Callable[[Pose2D], float] | None = None,
) -> tuple[Status, Pose2D, list[Pose2D], float]:
    """Start and drive ``command`` until it is not RUNNING; returns status, pose, path, time."""
    t = 0.0
    path = [pose]
    command.start(ctx(pose, now_s=t))
    while t < max_s:
        pitch_rad = pitch(pose) if pitch is not None else 0.0
        c = ctx(pose, now_s=t, pitch_rad=pitch_rad)
        status = command.verify(c)
        if status is not Status.RUNNING:
            return status, pose, path, t
        pose = advance(pose, command.motion(c), DT_S)
        path.append(pose)
        t += DT_S
    raise AssertionError(f"{command.describe()} still running after {max_s} s")


def test_move_to_drives_the_reference_point_to_the_goal() -> None:
    command = build(MoveTo(1.0, 1.0, tolerance_m=0.05), TUNING)
    assert command.kind is CommandKind.PLANNER
    assert command.goal_xy == (1.0, 1.0)
    status, pose, _, _ = run(command, Pose2D(0.0, 0.0, 0.0))
    assert status is Status.DONE
    rx, ry = reference_point_m(pose, ROCKY7)
    assert math.hypot(rx - 1.0, ry - 1.0) <= 0.05


def test_follow_runs_along_the_cardinal_direction_for_its_distance() -> None:
    command = build(Follow.toward(Cardinal.W, 2.0), TUNING)
    assert command.describe() == "FOLLOW W 2.0 m"
    status, pose, path, _ = run(command, Pose2D(0.0, 0.0, 0.3))
    assert status is Status.DONE
    rx, ry = reference_point_m(pose, ROCKY7)
    start_rx, start_ry = reference_point_m(path[0], ROCKY7)
    assert ry - start_ry == pytest.approx(2.0, abs=0.02)  # W is +y (N is +x)
    assert abs(rx - start_rx) < 0.15  # converged back onto the line


def test_border_sweeps_around_the_landmark_at_the_clearance() -> None:
    rock = Landmark(2.0, 1.0, 0.3, name="Yogi")
    command = build(Border(rock, clearance_m=0.5, side=Side.LEFT, sweep_rad=math.pi), TUNING)
    assert not command.avoids_obstacles(ctx(Pose2D(0.0, 0.0, 0.0)))
    # Start on the circle, heading along it counter-clockwise (rock on the left).
    status, pose, path, _ = run(command, Pose2D(2.0 + 0.15, 1.0 - 0.8, 0.0))
    assert status is Status.DONE
    rx, ry = reference_point_m(pose, ROCKY7)
    assert math.atan2(ry - 1.0, rx - 2.0) == pytest.approx(math.pi / 2, abs=0.15)
    for p in path[len(path) // 4 :]:
        px, py = reference_point_m(p, ROCKY7)
        assert math.hypot(px - 2.0, py - 1.0) - 0.3 == pytest.approx(0.5, abs=0.1)


def test_reach_stops_at_the_standoff_facing_the_landmark() -> None:
    rock = Landmark(3.0, 1.0, 0.2)
    command = build(Reach(rock, standoff_m=0.3), TUNING)
    status, pose, _, _ = run(command, Pose2D(0.0, 0.0, 0.0))
    assert status is Status.DONE
    front_x = pose.x_m + 0.30 * math.cos(pose.heading_rad)
    front_y = pose.y_m + 0.30 * math.sin(pose.heading_rad)
    assert 0.25 <= math.hypot(front_x - 3.0, front_y - 1.0) - 0.2 <= 0.40
    bearing = math.atan2(1.0 - pose.y_m, 3.0 - pose.x_m)
    assert abs(math.remainder(bearing - pose.heading_rad, 2 * math.pi)) < math.radians(10)


def test_climb_stops_at_the_crest() -> None:
    """A slope between x = 0.5 and 1.5 m (pitch −10°): done when level again after it."""

    def pitch(pose: Pose2D) -> float:
        return math.radians(-10.0) if 0.5 < pose.x_m < 1.5 else 0.0

    command = build(Climb(0.0, 5.0), TUNING)
    status, pose, _, _ = run(command, Pose2D(0.0, 0.0, 0.0), pitch=pitch)
    assert status is Status.DONE
    assert 1.5 <= pose.x_m < 1.6


def test_climb_also_ends_after_its_distance() -> None:
    command = build(Climb(math.pi / 2, 1.0, speed_fraction=0.5), TUNING)
    status, pose, _path, t = run(command, Pose2D(0.0, 0.0, math.pi / 2))
    assert status is Status.DONE
    assert pose.y_m == pytest.approx(1.0, abs=0.02)
    assert t == pytest.approx(1.0 / 0.1, rel=0.05)  # half the 0.2 m/s cruise speed


def test_a_planner_command_fails_after_its_timeout() -> None:
    command = build(MoveTo(10.0, 0.0, timeout_s=2.0), TUNING)
    status, _, _, t = run(command, Pose2D(0.0, 0.0, 0.0))
    assert status is Status.FAILED
    assert "timeout" in command.failure
    assert t == pytest.approx(2.0, abs=DT_S * 1.5)


def test_verify_and_motion_need_start_and_start_is_idempotent() -> None:
    command = build(Follow.toward(Cardinal.N, 1.0), TUNING)
    with pytest.raises(RuntimeError, match="before start"):
        command.verify(ctx(Pose2D(0.0, 0.0, 0.0)))
    with pytest.raises(RuntimeError, match="before start"):
        command.motion(ctx(Pose2D(0.0, 0.0, 0.0)))
    command.start(ctx(Pose2D(0.0, 0.0, 0.0), now_s=1.0))
    command.start(ctx(Pose2D(5.0, 5.0, 0.0), now_s=9.0))  # a resume: origin kept
    assert command.started_s == 1.0
    assert command.verify(ctx(Pose2D(0.5, 0.0, 0.0), now_s=10.0)) is Status.RUNNING


@pytest.mark.parametrize(
    "make",
    [
        lambda: MoveTo(math.nan, 0.0),
        lambda: MoveTo(1.0, 0.0, tolerance_m=0.0),
        lambda: Follow.toward(Cardinal.E, -1.0),
        lambda: Follow(math.inf, 1.0),
        lambda: Landmark(0.0, 0.0, -0.1),
        lambda: Border(Landmark(0.0, 0.0, 0.1), clearance_m=0.0),
        lambda: Reach(Landmark(0.0, 0.0, 0.1), standoff_m=-1.0),
        lambda: Climb(0.0, 1.0, speed_fraction=1.5),
        lambda: Climb(0.0, 1.0, level_rad=0.2, slope_detect_rad=0.1),
        lambda: MoveTo(1.0, 1.0, timeout_s=-1.0),
    ],
)
def test_bad_specs_are_refused_with_a_clear_error(make: Callable[[], object]) -> None:
    with pytest.raises(ValueError, match=r"must|need|finite"):
        make()


def test_border_refuses_a_clearance_the_controller_cannot_hold() -> None:
    with pytest.raises(ValueError, match="clearance"):
        build(Border(Landmark(0.0, 0.0, 0.1), clearance_m=0.1), TUNING)


def test_backup_drives_straight_back_its_distance() -> None:
    item = ObstacleBackup(distance_m=0.4, speed_fraction=0.5, cruise_speed_m_s=0.2)
    assert item.kind is CommandKind.AVOIDANCE
    assert SlopeBackDown(distance_m=0.4, speed_fraction=0.5, cruise_speed_m_s=0.2).kind is (
        CommandKind.RECOVERY
    )
    status, pose, _, t = run(item, Pose2D(1.0, 1.0, math.pi / 4))
    assert status is Status.DONE
    assert math.hypot(pose.x_m - 1.0, pose.y_m - 1.0) == pytest.approx(0.4, abs=0.01)
    assert pose.x_m < 1.0
    assert pose.heading_rad == pytest.approx(math.pi / 4)
    assert t == pytest.approx(0.4 / 0.1, abs=2 * DT_S)


def test_arc_turn_stops_at_its_heading_across_the_wrap() -> None:
    item = ArcTurn(
        target_heading_rad=-3.0,
        curvature_1_m=2.0,
        speed_fraction=1.0,
        cruise_speed_m_s=0.2,
        turn_rad=0.5,
    )
    status, pose, _, _ = run(item, Pose2D(0.0, 0.0, 2.9))  # left across +pi
    assert status is Status.DONE
    assert math.remainder(pose.heading_rad - (-3.0), 2 * math.pi) == pytest.approx(
        0.0, abs=0.2 * DT_S * 2.0 + 1e-9
    )


def test_arc_turn_fails_when_it_never_gets_there() -> None:
    item = ArcTurn(
        target_heading_rad=1.0,
        curvature_1_m=2.0,
        speed_fraction=1.0,
        cruise_speed_m_s=0.2,
        turn_rad=1.0,
    )
    item.start(ctx(Pose2D(0.0, 0.0, 0.0), now_s=0.0))
    assert item.timeout_s is not None
    stuck = ctx(Pose2D(0.0, 0.0, 0.0), now_s=item.timeout_s + 0.1)  # the rover never moved
    assert item.verify(stuck) is Status.FAILED


def test_wait_cool_holds_zero_until_the_motors_cool() -> None:
    item = WaitCool(timeout_s=10.0)
    pose = Pose2D(0.0, 0.0, 0.0)
    item.start(ctx(pose, hot=True))
    assert item.kind is CommandKind.COOLING
    assert item.motion(ctx(pose, hot=True)) == BodyMotion(0.0, 0.0)
    assert item.verify(ctx(pose, now_s=5.0, hot=True)) is Status.RUNNING
    assert item.verify(ctx(pose, now_s=6.0, hot=False)) is Status.DONE
    late = WaitCool(timeout_s=10.0)
    late.start(ctx(pose, hot=True))
    assert late.verify(ctx(pose, now_s=11.0, hot=True)) is Status.FAILED
