""" "Go to a waypoint" (the paper's Figs. 6, 7 and 11) on the kinematic Rocky 7."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pilot.forward import GoToWaypoint, WaypointParams, orientation_rule_base, reference_point_m
from pilot.fuzzy import WeightedAverage
from pilot.geometry import ROCKY7
from pilot.types import Pose2D
from tests.support.kinematic_model import Sample, drive

GOAL = (1.0, 1.0)
REACHED_M = 0.05  # the test's own final-condition detector


def distance_to_goal(pose: Pose2D) -> float:
    x, y = reference_point_m(pose, ROCKY7)
    return math.hypot(GOAL[0] - x, GOAL[1] - y)


def test_sets_partition_the_circle_and_give_the_proportional_band() -> None:
    base = orientation_rule_base(math.radians(5.0))
    sets = base.variable("orientation_rad").terms
    for deg in np.linspace(-180.0, 180.0, 3601):
        x = math.radians(float(deg))
        assert sets["L"].degree(x) + sets["R"].degree(x) == pytest.approx(1.0)
    controller = GoToWaypoint(x_m=0.0, y_m=0.0)
    for deg in np.linspace(-180.0, 180.0, 721):
        turn = controller.turn(math.radians(float(deg)))
        assert turn == pytest.approx(float(np.clip(deg / 5.0, -1.0, 1.0)), abs=1e-12)
    assert base.describe() == [
        "IF orientation_rad IS L THEN turn IS left",
        "IF orientation_rad IS R THEN turn IS right",
    ]
    assert WeightedAverage(base).infer({"orientation_rad": math.radians(2.5)})["turn"] == (
        pytest.approx(0.5)
    )


def test_the_band_is_a_tunable() -> None:
    controller = GoToWaypoint(x_m=0.0, y_m=0.0, params=WaypointParams(band_rad=math.radians(20)))
    assert controller.turn(math.radians(10.0)) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="band_rad"):
        WaypointParams(band_rad=math.radians(120.0))
    with pytest.raises(ValueError, match="finite"):
        GoToWaypoint(x_m=math.nan, y_m=0.0)


def test_fig11_turns_hard_toward_the_goal_then_runs_straight() -> None:
    """From (0, 0) heading 0 to (1, 1): a saturated left turn, then a straight run."""
    controller = GoToWaypoint(x_m=GOAL[0], y_m=GOAL[1])
    run = drive(
        controller,
        Pose2D(0.0, 0.0, 0.0),
        duration_s=60.0,
        until=lambda p: distance_to_goal(p) < REACHED_M,
    )
    assert distance_to_goal(run[-1].pose) < REACHED_M + 0.01
    k_max = controller.params.max_curvature_1_m
    curvature = np.array([s.applied.curvature_1_m for s in run])
    # Turning hard: saturated at the full left curvature within the first second...
    hard = np.flatnonzero(curvature > 0.99 * k_max)
    assert hard.size > 0
    assert run[hard[0]].time_s < 1.5
    # ...and staying saturated until the rover points at the goal (one contiguous turn).
    turn_end = hard[-1]
    assert np.all(curvature[hard[0] : turn_end + 1] > 0.99 * k_max)
    assert abs(controller.orientation_rad(run[turn_end + 1].pose)) < math.radians(5.0)
    # Then straight: the rest of the path (over half of it) has no curvature to speak of.
    straight = curvature[turn_end + 1 + 50 :]
    assert straight.size > len(run) / 2
    assert np.max(np.abs(straight)) < 0.02 * k_max
    # Only left turns: the rover never swung right of its path.
    assert np.min(curvature) > -0.01 * k_max


def overpass_run() -> list[Sample]:
    controller = GoToWaypoint(x_m=GOAL[0], y_m=GOAL[1])
    return drive(controller, Pose2D(0.0, 0.0, 0.0), duration_s=80.0)  # no final condition


def test_without_the_final_condition_the_rover_comes_back_to_the_overpassed_goal() -> None:
    run = overpass_run()
    distance = np.array([distance_to_goal(s.pose) for s in run])
    first = int(np.argmax(distance < REACHED_M))
    assert distance[first] < REACHED_M, "never reached the goal"
    # It drives over the goal and away from it...
    away = first + int(np.argmax(distance[first:] > 0.5))
    assert distance[away] > 0.5, "never passed the goal"
    # ...then turns round and comes back to it.
    back = distance[away:]
    assert np.min(back) < REACHED_M, f"came back only to {np.min(back):.3f} m"
    # Robustly: it stays near the goal instead of wandering off.
    assert np.max(distance[first:]) < 1.5
