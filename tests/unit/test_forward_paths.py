"""Follow a Cartesian line, border a rock, go to a Cartesian vector, on the kinematic Rocky 7."""

from __future__ import annotations

import doctest
import importlib
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from pilot.forward import (
    BorderParams,
    BorderRock,
    FollowLine,
    GoToVector,
    Side,
    TrackingParams,
    VectorParams,
    WaypointParams,
    describe,
    reference_point_m,
    tracking_rule_base,
    wrap_angle_rad,
)
from pilot.fuzzy import WeightedAverage
from pilot.geometry import ROCKY7
from pilot.types import Pose2D
from tests.support.kinematic_model import drive


def pose_with_reference_at(x_m: float, y_m: float, heading_rad: float) -> Pose2D:
    """The body-origin pose whose reference point is at (x_m, y_m)."""
    ox = ROCKY7.pivot_x_m
    return Pose2D(x_m - ox * math.cos(heading_rad), y_m - ox * math.sin(heading_rad), heading_rad)


# --- the tracking rule base -------------------------------------------------------------------


def test_tracking_rules_turn_toward_the_path_and_never_plateau() -> None:
    engine = WeightedAverage(tracking_rule_base(math.radians(45.0), 0.5))

    def turn(heading_deg: float, offset_m: float) -> float:
        inputs = {"heading_error_rad": math.radians(heading_deg), "offset_m": offset_m}
        return engine.infer(inputs)["turn"]

    assert turn(0.0, 0.0) == pytest.approx(0.0)
    assert turn(10.0, 0.0) > 0.0  # path to the left: turn left
    assert turn(0.0, 0.2) < 0.0  # rover left of the path: turn right
    assert turn(45.0, 5.0) == pytest.approx(0.0)  # far left, heading 45 deg toward it: hold
    # A heading error beyond twice the approach angle always turns the rover round.
    for offset in (-3.0, -0.3, 0.0, 0.3, 3.0):
        assert turn(120.0, offset) == pytest.approx(1.0)
        assert turn(-120.0, offset) == pytest.approx(-1.0)
    assert len(tracking_rule_base(math.radians(45.0), 0.5).rules) == 15


# --- follow a Cartesian line ------------------------------------------------------------------


@pytest.mark.parametrize("heading_deg", [0.0, 90.0, -60.0, 150.0, 180.0])
def test_follow_line_cross_track_error_converges(heading_deg: float) -> None:
    """Start 1 m left of the x axis, at various headings (even facing backwards)."""
    line = FollowLine(x_m=0.0, y_m=0.0, direction_rad=0.0)
    run = drive(line, pose_with_reference_at(0.0, 1.0, math.radians(heading_deg)), duration_s=100.0)
    cross = np.array([line.errors(s.pose)[1] for s in run])
    heading = np.array([line.errors(s.pose)[0] for s in run])
    assert abs(cross[0]) == pytest.approx(1.0)
    # Converged: the last 20 s stay within 1 cm of the line, heading along it.
    tail = slice(-int(20.0 / 0.02), None)
    assert np.max(np.abs(cross[tail])) < 0.01
    assert np.max(np.abs(heading[tail])) < math.radians(2.0)
    # Moving along the line's direction, not against it.
    assert run[-1].pose.x_m > run[-1 - 500].pose.x_m + 0.4
    # Decaying: the envelope of |error| shrinks over successive 10 s windows once the
    # rover has turned onto the line (no growing oscillation).
    windows = [np.max(np.abs(cross[i : i + 500])) for i in range(2500, len(cross) - 499, 500)]
    assert all(b <= a + 1e-3 for a, b in itertools.pairwise(windows))


def test_follow_line_in_any_direction_and_place() -> None:
    direction = math.radians(-120.0)
    line = FollowLine(x_m=3.0, y_m=-2.0, direction_rad=direction)
    run = drive(line, Pose2D(0.0, 0.0, 0.0), duration_s=80.0)
    heading_error, cross = line.errors(run[-1].pose)
    assert abs(cross) < 0.01
    assert abs(heading_error) < math.radians(2.0)
    assert line.nav_errors(run[-1].pose).cross_track_m == pytest.approx(cross)


# --- border a rock ----------------------------------------------------------------------------

ROCK = (2.0, 0.0)
ROCK_RADIUS_M = 0.3
CLEARANCE_M = 0.5


@pytest.mark.parametrize("side", [Side.LEFT, Side.RIGHT])
def test_border_rock_holds_the_clearance_within_10_cm(side: Side) -> None:
    """Start at the set clearance along the circle and go twice round the rock."""
    rock = BorderRock(x_m=ROCK[0], y_m=ROCK[1], radius_m=ROCK_RADIUS_M, side=side)
    bearing = -math.pi / 2.0  # start south of the rock
    radius = ROCK_RADIUS_M + CLEARANCE_M
    start = pose_with_reference_at(
        ROCK[0] + radius * math.cos(bearing),
        ROCK[1] + radius * math.sin(bearing),
        bearing + side.value * math.pi / 2.0,
    )
    laps = 2.0
    duration = laps * 2.0 * math.pi * radius / rock.params.speed_m_s
    run = drive(rock, start, duration_s=duration)
    clearance = np.array([rock.clearance_m(s.pose) for s in run])
    assert np.max(np.abs(clearance - CLEARANCE_M)) <= 0.10
    # It really went round, on the requested side (CCW keeps the rock on the left).
    angles = np.unwrap(
        [math.atan2(*reversed(np.subtract(reference_point_m(s.pose, ROCKY7), ROCK))) for s in run]
    )
    assert side.value * (angles[-1] - angles[0]) > 0.95 * laps * 2.0 * math.pi


@pytest.mark.parametrize(("side", "start_clearance_m"), [(Side.LEFT, 1.0), (Side.RIGHT, 0.3)])
def test_border_rock_converges_to_the_clearance_from_off_it(
    side: Side, start_clearance_m: float
) -> None:
    rock = BorderRock(x_m=ROCK[0], y_m=ROCK[1], radius_m=ROCK_RADIUS_M, side=side)
    radius = ROCK_RADIUS_M + start_clearance_m
    start = pose_with_reference_at(ROCK[0], -radius, 0.0)  # heading east: wrong way for RIGHT
    run = drive(rock, start, duration_s=120.0)
    clearance = np.array([rock.clearance_m(s.pose) for s in run])
    settled = clearance[int(40.0 / 0.02) :]
    assert np.max(np.abs(settled - CLEARANCE_M)) <= 0.10
    assert np.min(clearance) > 0.1  # never ran into the rock on the way


def test_border_rock_clearance_is_a_tunable_with_a_range() -> None:
    rock = BorderRock(
        x_m=0.0, y_m=0.0, radius_m=0.2, side=Side.LEFT, params=BorderParams(clearance_m=1.0)
    )
    assert rock.clearance_m(pose_with_reference_at(0.0, -1.2, 0.0)) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="clearance_m"):
        BorderParams(clearance_m=0.1)
    names = [info.name for info in describe(BorderParams)]
    assert names[-1] == "clearance_m"
    assert "approach_angle_rad" in names


# --- go to a Cartesian vector -----------------------------------------------------------------


@pytest.mark.parametrize(
    "start",
    [
        (0.0, 0.0, 0.0),
        (0.0, 0.0, math.pi),
        (2.0, 0.0, 0.0),
        (1.0, -1.0, math.pi / 2),
        (1.0, 2.0, 0.5),
    ],
)
def test_go_to_vector_arrives_along_the_direction(start: tuple[float, float, float]) -> None:
    """Goal (1, 1) arriving heading north, from beside, behind and beyond the goal."""
    goal, direction = (1.0, 1.0), math.pi / 2.0
    vector = GoToVector(x_m=goal[0], y_m=goal[1], direction_rad=direction)

    def arrived(pose: Pose2D) -> bool:
        return vector.nav_errors(pose).distance_m < 0.05  # type: ignore[operator]

    run = drive(vector, Pose2D(*start), duration_s=200.0, until=arrived)
    final = run[-1].pose
    assert vector.nav_errors(final).distance_m < 0.06  # type: ignore[operator]
    assert abs(wrap_angle_rad(final.heading_rad - direction)) < math.radians(10.0)


def test_tunables_are_documented_with_ranges() -> None:
    for info in describe(TrackingParams):
        assert info.lo <= info.default <= info.hi
        assert info.doc
        assert info.unit
    with pytest.raises(ValueError, match="speed_m_s"):
        TrackingParams(speed_m_s=2.0)


def test_docs_list_every_tunable_with_its_default() -> None:
    doc = (Path(__file__).resolve().parents[2] / "docs" / "fuzzy-control.md").read_text()
    for params in (WaypointParams, VectorParams, TrackingParams, BorderParams):
        assert f"`{params.__name__}`" in doc
        for info in describe(params):
            row = next((line for line in doc.splitlines() if f"| `{info.name}` |" in line), None)
            assert row is not None, f"{params.__name__}.{info.name} not documented"
    for name in ("max_wheel_speed_rad_s", "max_wheel_accel_rad_s2", "max_steer_rate_rad_s"):
        assert f"`{name}`" in doc


@pytest.mark.parametrize(
    "module", ["pilot.fuzzy.membership", "pilot.fuzzy.rules", "pilot.motion.body"]
)
def test_docstring_examples_run(module: str) -> None:
    result = doctest.testmod(importlib.import_module(module))
    assert result.attempted > 0
    assert result.failed == 0
