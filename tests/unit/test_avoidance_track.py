"""The rover's own track, and rule 1's backup along it (``pilot.avoidance.DrivenTrack``,
``pilot.commands.ObstacleBackup`` with ``track_xy``).

Closed loop on the kinematic rover of ``tests/support/kinematic_model.py`` through the real
wheel coordinator (steering slew and wheel limits included): a fake plant honest to the
kinematic contract, enough to check the geometry of retracing a path.
"""

from __future__ import annotations

import itertools
import math

import pytest

from pilot.avoidance import DrivenTrack
from pilot.commands import CommandContext, ObstacleBackup, Status
from pilot.forward import reference_point_m
from pilot.geometry import ROCKY7
from pilot.motion import BodyMotion, WheelCoordinator
from pilot.types import Pose2D
from tests.support.kinematic_model import KinematicRover

DT_S = 0.02
SPEED_M_S = 0.1


class Loop:
    """Kinematic rover + wheel coordinator + the driven track, one cycle at a time."""

    def __init__(self) -> None:
        self.rover = KinematicRover(Pose2D(0.0, 0.0, 0.0))
        self.coordinator = WheelCoordinator(ROCKY7)
        self.track = DrivenTrack()
        self.odometer_m = 0.0
        self.now_s = 0.0
        self.refs: list[tuple[float, float]] = []

    def cycle(self, motion: BodyMotion) -> None:
        setpoints = self.coordinator.setpoints(motion, dt_s=DT_S, drive_enabled=True)
        speed_m_s, _ = self.rover.body_rates(setpoints)
        pose = self.rover.step(setpoints, DT_S)
        self.now_s += DT_S
        self.odometer_m += abs(speed_m_s) * DT_S
        ref = reference_point_m(pose, ROCKY7)
        self.refs.append(ref)
        self.track.update(ref, pose.heading_rad, speed_m_s)

    def ctx(self) -> CommandContext:
        return CommandContext(
            now_s=self.now_s,
            pose=self.rover.pose,
            odometer_m=self.odometer_m,
            roll_rad=0.0,
            pitch_rad=0.0,
            cruise_speed_m_s=SPEED_M_S,
            motors_hot=False,
        )

    def drive(self, motion: BodyMotion, seconds: float) -> None:
        for _ in range(round(seconds / DT_S)):
            self.cycle(motion)

    def back_up(self, item: ObstacleBackup) -> list[tuple[float, float]]:
        """Run ``item`` to its end; the reference point's positions on the way."""
        item.start(self.ctx())
        path: list[tuple[float, float]] = []
        for _ in range(2000):
            if item.verify(self.ctx()) is not Status.RUNNING:
                return path
            self.cycle(item.motion(self.ctx()))
            path.append(self.refs[-1])
        raise AssertionError("the backup did not end")


def distance_to_path_m(point: tuple[float, float], path: list[tuple[float, float]]) -> float:
    return min(math.hypot(point[0] - x, point[1] - y) for x, y in path)


def left_turn_then_straight(loop: Loop) -> list[tuple[float, float]]:
    """Straight 0.3 m, a 90° left arc of 0.5 m radius, straight 0.1 m; the path driven."""
    loop.drive(BodyMotion(SPEED_M_S, 0.0), 3.0)
    loop.drive(BodyMotion(SPEED_M_S, 2.0), (math.pi / 2 * 0.5) / SPEED_M_S)
    loop.drive(BodyMotion(SPEED_M_S, 0.0), 1.0)
    return list(loop.refs)


def test_a_backup_along_the_track_retraces_the_turn_a_straight_one_leaves() -> None:
    """After a left turn, backing up 0.6 m along the track keeps the reference point
    within 3 cm of the path driven (the steering's slew rounds the start); straight back
    it ends 20 cm beside it, where a rock passed in the turn can be."""
    loop = Loop()
    forward = left_turn_then_straight(loop)
    start = loop.rover.pose
    ref = reference_point_m(start, ROCKY7)
    assert loop.track.length_m(ref) > 1.0
    along = ObstacleBackup(
        distance_m=0.6,
        speed_fraction=1.0,
        cruise_speed_m_s=SPEED_M_S,
        track_xy=loop.track.behind(ref),
        pivot_x_m=ROCKY7.pivot_x_m,
    )
    assert along.describe() == "BACKUP 0.60 m along the track"
    odometer_before = loop.odometer_m
    path = loop.back_up(along)
    assert loop.odometer_m - odometer_before == pytest.approx(0.6, abs=0.01)
    assert max(distance_to_path_m(p, forward) for p in path) < 0.03
    # The heading is retraced too: the arc's 90° are partly undone.
    assert loop.rover.pose.heading_rad < start.heading_rad - math.radians(30.0)

    straight = Loop()
    left_turn_then_straight(straight)
    path = straight.back_up(
        ObstacleBackup(distance_m=0.6, speed_fraction=1.0, cruise_speed_m_s=SPEED_M_S)
    )
    assert distance_to_path_m(path[-1], forward) > 0.2


def test_backing_up_consumes_the_track_so_a_second_backup_goes_on_along_it() -> None:
    """Back 0.4 m, forward 0.2 m, back 0.4 m again: the second backup continues along
    the older path (the points the first one passed are gone), ending 0.6 m back along
    the path from where the first began, on it."""
    loop = Loop()
    forward = left_turn_then_straight(loop)

    def along() -> ObstacleBackup:
        ref = reference_point_m(loop.rover.pose, ROCKY7)
        return ObstacleBackup(
            distance_m=0.4,
            speed_fraction=1.0,
            cruise_speed_m_s=SPEED_M_S,
            track_xy=loop.track.behind(ref),
            pivot_x_m=ROCKY7.pivot_x_m,
        )

    first = loop.back_up(along())
    loop.drive(BodyMotion(SPEED_M_S, 0.0), 2.0)
    second = loop.back_up(along())
    assert max(distance_to_path_m(p, forward) for p in first + second) < 0.04
    # Along the path: the end is 0.6 m of arc length back from the first start.
    arc = [0.0]
    for a, b in itertools.pairwise(forward):
        arc.append(arc[-1] + math.hypot(b[0] - a[0], b[1] - a[1]))
    end = second[-1]
    nearest = min(range(len(forward)), key=lambda k: math.dist(forward[k], end))
    assert arc[-1] - arc[nearest] == pytest.approx(0.6, abs=0.05)


def test_the_track_keeps_forward_motion_only_and_its_last_metres() -> None:
    track = DrivenTrack(spacing_m=0.02, length_m=0.5)
    assert track.length_m((0.0, 0.0)) == 0.0
    assert track.behind((0.0, 0.0)) == ((0.0, 0.0),)
    for k in range(50):  # 1 m along +x, a point every 2.01 cm
        track.update((0.0201 * k, 0.0), 0.0, 0.1)
    track.update((1.0, 0.0), 0.0, 0.1)
    behind = track.behind((1.0, 0.0))
    assert behind[1][0] == pytest.approx(1.0, abs=0.021)  # within a spacing
    assert all(a[0] >= b[0] for a, b in itertools.pairwise(behind))
    assert track.length_m((1.0, 0.0)) == pytest.approx(0.5, abs=0.021)
    track.update((0.9, 0.0), 0.0, -0.1)  # backed up 10 cm: the points ahead are gone
    assert max(x for x, _ in track.behind((0.9, 0.0))[1:]) <= 0.9
    track.update((0.9, 0.0), 0.0, 0.0)  # standing still changes nothing
    assert track.length_m((0.9, 0.0)) == pytest.approx(0.4, abs=0.021)
    track.clear()
    assert track.length_m((0.9, 0.0)) == 0.0
    with pytest.raises(ValueError, match="spacing"):
        DrivenTrack(spacing_m=0.0)


def test_a_backup_refuses_a_track_that_is_not_finite() -> None:
    with pytest.raises(ValueError, match="finite"):
        ObstacleBackup(
            distance_m=0.4,
            speed_fraction=1.0,
            cruise_speed_m_s=0.1,
            track_xy=((0.0, 0.0), (math.nan, 0.0)),
        )
