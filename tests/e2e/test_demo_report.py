"""The measurements behind ``morca demo``'s report, on recordings built for the purpose:
stops, collisions, clearance, estimator error, the pilot frame, the seed option and the
progress bar. (The whole chain, from a real run, is ``test_demo.py``.)"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from pilot import events
from pilot.commands import Follow, MoveTo
from vcan_sim.demo.footprints import RoverFootprint, clearances_m, rock_outline
from vcan_sim.demo.mission import PilotFrame
from vcan_sim.demo.progress import ProgressBar
from vcan_sim.demo.report import RunFacts, build_report
from vcan_sim.demo.verdict import wilson_interval
from vcan_sim.harness.recording import ContactChange, PilotRow, Recording, TruthRow
from vcan_sim.scenarios.model import Rock, RockShape, Scenario, StartPose
from vcan_sim.scenarios.reader import load_scenario, parse_scenario, scenario_dir

pytestmark = pytest.mark.sim  # the footprints come from the plant's rock meshes

DT_S = 0.02
SCENARIO = parse_scenario(
    """
name = "metrics"
seed = 5
time_limit_s = 100.0
[start]
x_m = 0.0
y_m = 0.0
heading_deg = 0.0
[terrain]
friction = 0.9
[[rocks]]
name = "tall"
shape = "box"
x_m = 5.0
y_m = 0.0
size_m = [0.4, 0.4, 0.25]
[[rocks]]
name = "pebble"
shape = "box"
x_m = 5.0
y_m = 2.0
size_m = [0.1, 0.1, 0.04]
[[mission]]
command = "MOVE_TO"
x_m = 10.0
y_m = 0.0
""",
    source="metrics.toml",
)


def recording_of(
    speeds_m_s: Sequence[float],
    *,
    activity: Sequence[str | None] | None = None,
    est_drift_m_per_m: float = 0.0,
) -> Recording:
    """A rover driving along +x at the given speed each cycle (truth), with an estimate
    that drifts sideways by ``est_drift_m_per_m`` per metre driven."""
    rec = Recording()
    x = 0.0
    for k, v in enumerate(speeds_m_s):
        x += v * DT_S
        rec.truth.append(TruthRow(k, (k + 1) * DT_S, x, 0.0, 0.0, 0.0, 0.0))
        rec.pilot.append(
            PilotRow(
                cycle=k,
                time_s=k * DT_S,
                x_m=x,
                y_m=est_drift_m_per_m * x,
                heading_rad=0.0,
                odometer_m=x,
                speed_m_s=v,
                fsm_state="DRIVING",
                activity=activity[k] if activity is not None else "MOVE_TO (10.00, 0.00) m",
                distance_to_goal_m=10.0 - x,
            )
        )
    return rec


def facts(rec: Recording, *, goal_reached: bool = True, scenario: Scenario = SCENARIO) -> RunFacts:
    return RunFacts(
        scenario=scenario,
        speed_m_s=0.1,
        rate_hz=50.0,
        latency_s=0.3,
        estimate_arrived=goal_reached,
        end_reason="mission.complete" if goal_reached else "time_limit",
        armed_at_s=0.0,
        end_at_s=rec.truth[-1].sim_time_s,
        wall_s=2.0,
        cpu_s=1.5,
        setup_wall_s=0.5,
    )


def report_of(rec: Recording, *, goal_reached: bool = True) -> dict[str, Any]:
    return build_report(rec, facts(rec, goal_reached=goal_reached), PilotFrame(SCENARIO.start))


def seconds(s: float) -> int:
    return round(s / DT_S)


# --- stops ------------------------------------------------------------------------------------


def test_continuous_driving_has_no_stop() -> None:
    report = report_of(recording_of([0.1] * seconds(20)))
    assert report["stops"] == 0
    assert report["distance_m"] == pytest.approx(2.0, abs=0.01)


def test_standing_still_for_two_seconds_mid_traverse_is_one_stop() -> None:
    speeds = [0.1] * seconds(5) + [0.0] * seconds(2) + [0.1] * seconds(5)
    report = report_of(recording_of(speeds))
    assert report["stops"] == 1
    [stop] = report["stop_list"]
    assert stop["start_s"] == pytest.approx(5.0, abs=0.2)
    assert stop["duration_s"] == pytest.approx(2.0, abs=0.3)


def test_a_short_pause_and_standing_before_the_start_are_not_stops() -> None:
    speeds = [0.0] * seconds(3) + [0.1] * seconds(5) + [0.0] * seconds(0.3) + [0.1] * seconds(5)
    assert report_of(recording_of(speeds))["stops"] == 0


def test_standing_still_inside_a_backup_is_not_a_stop() -> None:
    speeds = [0.1] * seconds(5) + [0.0] * seconds(1) + [-0.05] * seconds(4) + [0.1] * seconds(5)
    activity: list[str | None] = ["MOVE_TO (10.00, 0.00) m"] * len(speeds)
    for k in range(seconds(5), seconds(10)):
        activity[k] = "BACKUP 0.40 m"
    assert report_of(recording_of(speeds, activity=activity))["stops"] == 0
    assert report_of(recording_of(speeds))["stops"] == 1


def test_never_moving_is_one_stop() -> None:
    assert report_of(recording_of([0.0] * seconds(5)), goal_reached=False)["stops"] == 1


# --- collisions and clearance ----------------------------------------------------------------


def test_contacts_count_per_episode_and_pebbles_apart() -> None:
    rec = recording_of([0.1] * seconds(20))
    rec.contacts = [
        ContactChange(50, 1.0, (0,)),
        ContactChange(60, 1.2, ()),
        ContactChange(75, 1.5, (0,)),  # back within 0.5 s: the same episode
        ContactChange(80, 1.6, ()),
        ContactChange(250, 5.0, (0, 1)),  # a new episode, and a pebble
        ContactChange(300, 6.0, ()),
    ]
    report = report_of(rec)
    assert report["collisions"] == 2
    assert report["pebble_contacts"] == 1
    first, second = report["collision_list"]
    assert (first["start_s"], first["end_s"]) == (1.0, 1.6)
    assert second["rock"] == "tall"
    assert report["body_collisions"] == 0
    assert {e["parts"] for e in report["collision_list"]} == {"wheels"}


def test_a_rock_touching_more_than_the_wheels_is_a_body_collision() -> None:
    rec = recording_of([0.1] * seconds(20))
    rec.contacts = [
        ContactChange(50, 1.0, (1,)),  # a wheel rolls onto the pebble
        ContactChange(60, 1.2, (1,), (1,)),  # and the bogie scrapes it
        ContactChange(75, 1.5, ()),
    ]
    report = report_of(rec)
    assert report["collisions"] == 0
    assert report["body_collisions"] == 1
    [pebble] = report["pebble_contact_list"]
    assert (pebble["rock"], pebble["parts"]) == ("pebble", "body")


def test_min_clearance_is_the_gap_to_the_tall_rock_only() -> None:
    # The rover's front edge stops 0.5 m short of the tall rock's near face (x = 4.8).
    front_m = RoverFootprint.of().half_length_m
    stop_x = 4.8 - 0.5 - front_m
    speeds = [0.1] * round(stop_x / 0.1 / DT_S)
    report = report_of(recording_of(speeds))
    assert report["min_clearance_rock"] == "tall"
    assert report["min_clearance_m"] == pytest.approx(0.5, abs=0.01)


def brute_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Distance between two convex polygons by the definition: 0 when one contains a
    point of the other or their edges cross; else the smallest segment-to-segment gap."""

    def inside(p: np.ndarray, poly: np.ndarray) -> bool:
        edges = np.roll(poly, -1, axis=0) - poly
        rel = p - poly
        cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
        return bool(np.all(cross >= 0) or np.all(cross <= 0))

    def seg_point(p: np.ndarray, s0: np.ndarray, s1: np.ndarray) -> float:
        d = s1 - s0
        t = np.clip(np.dot(p - s0, d) / np.dot(d, d), 0.0, 1.0)
        return float(np.linalg.norm(p - s0 - t * d))

    def crosses(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> bool:
        def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
            return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))

        return (
            orient(p0, p1, q0) * orient(p0, p1, q1) < 0
            and orient(q0, q1, p0) * orient(q0, q1, p1) < 0
        )

    if any(inside(p, b) for p in a) or any(inside(q, a) for q in b):
        return 0.0
    ea = list(zip(a, np.roll(a, -1, axis=0), strict=True))
    eb = list(zip(b, np.roll(b, -1, axis=0), strict=True))
    if any(crosses(*e, *f) for e in ea for f in eb):
        return 0.0
    gaps = [seg_point(p, *f) for p in a for f in eb] + [seg_point(q, *e) for q in b for e in ea]
    return min(gaps)


@pytest.mark.parametrize("shape", [RockShape.BOX, RockShape.ELLIPSOID, RockShape.BOULDER])
def test_clearance_matches_the_definition_for_any_pose(shape: RockShape) -> None:
    rock = Rock("r", 0.0, 0.0, (0.5, 0.12, 0.2), shape, math.radians(30.0), seed=3)
    outline = rock_outline(rock)
    footprint = RoverFootprint.of()
    rng = np.random.default_rng(7)
    poses = np.column_stack(
        [rng.uniform(-1.2, 1.2, 300), rng.uniform(-1.2, 1.2, 300), rng.uniform(-3.2, 3.2, 300)]
    )
    got = clearances_m(poses, [outline], footprint, beyond_m=10.0)[:, 0]
    want = [brute_distance(footprint.corners(*pose), outline) for pose in poses]
    assert got == pytest.approx(want, abs=1e-9)
    assert (got == 0).any()
    assert (got > 0.3).any()


def test_a_rock_outline_is_its_ground_footprint() -> None:
    box = rock_outline(Rock("b", 1.0, 2.0, (0.4, 0.2, 0.3), RockShape.BOX, math.pi / 2, 0))
    assert box.min(axis=0) == pytest.approx([0.9, 1.8])
    assert box.max(axis=0) == pytest.approx([1.1, 2.2])
    ellipse = rock_outline(Rock("e", 0.0, 0.0, (0.4, 0.2, 0.3), RockShape.ELLIPSOID, 0.0, 0))
    assert np.hypot(ellipse[:, 0] / 0.2, ellipse[:, 1] / 0.1).max() == pytest.approx(1.0, abs=0.02)


# --- the estimator error -----------------------------------------------------------------------


def test_estimator_error_and_checkpoints_use_the_true_path() -> None:
    report = report_of(recording_of([0.5] * seconds(50), est_drift_m_per_m=0.01))
    assert report["distance_m"] == pytest.approx(25.0, abs=0.02)
    assert report["estimator_error_m"] == pytest.approx(0.25, abs=0.01)
    assert report["estimator_error_pct"] == pytest.approx(1.0, abs=0.02)
    marks = report["estimator_checkpoints"]
    assert [round(p["distance_m"]) for p in marks] == [10, 20]
    assert [p["error_pct"] for p in marks] == pytest.approx([1.0, 1.0], abs=0.02)


def test_manoeuvres_and_backups_come_from_the_avoidance_events() -> None:
    rec = recording_of([0.1] * seconds(10))
    rec.events = [
        events.AVOIDANCE_PLANNED.make(2.0, "rule 2", rule=2, action="two_turn", cell="CR"),
        events.AVOIDANCE_PLANNED.make(6.0, "rule 1", rule=1, action="backup", cell=""),
        events.OBSTACLE_DETECTED.make(6.0, "obstacle in CF"),
    ]
    report = report_of(rec)
    assert report["avoidance_manoeuvres"] == 2
    assert report["backups"] == 1
    first = report["manoeuvres"][0]
    assert first["x_m"] == pytest.approx(0.2, abs=0.01)
    assert len(report["events"]) == 3


# --- the frames, the seed, the progress bar ---------------------------------------------------


def test_the_pilot_frame_is_the_world_moved_to_the_start() -> None:
    frame = PilotFrame(StartPose(2.0, 1.0, math.pi / 2))
    assert frame.to_pilot(2.0, 3.0) == pytest.approx((2.0, 0.0))
    assert frame.to_world(*frame.to_pilot(-4.0, 7.5)) == pytest.approx((-4.0, 7.5))
    move = frame.command_to_pilot(MoveTo(2.0, 3.0, tolerance_m=0.2, seq=1))
    assert isinstance(move, MoveTo)
    assert (move.x_m, move.y_m) == pytest.approx((2.0, 0.0))
    assert (move.tolerance_m, move.seq) == (0.2, 1)
    follow = frame.command_to_pilot(Follow(math.pi / 2, 5.0))
    assert isinstance(follow, Follow)
    assert follow.heading_rad == pytest.approx(0.0)


def test_a_seed_redraws_the_rock_field_and_nothing_else() -> None:
    base = load_scenario("marsyard")
    one, two = (load_scenario("marsyard", seed=s) for s in (1, 2))
    assert (one.seed, two.seed) == (1, 2)
    assert len(one.rocks) == len(two.rocks) == len(base.rocks)
    assert [r.x_m for r in one.rocks] != [r.x_m for r in two.rocks]
    assert one.mission == two.mission == base.mission
    assert one.terrain.extent_m == base.terrain.extent_m


def test_a_seed_given_is_the_files_own_seed() -> None:
    text = (scenario_dir() / "marsyard.toml").read_text()
    written = parse_scenario(text.replace("seed = 1997", "seed = 3"), source="marsyard.toml")
    given = load_scenario("marsyard", seed=3)
    assert (given.seed, given.rocks, given.terrain) == (3, written.rocks, written.terrain)
    assert given.source == "marsyard.toml (seed 3)"


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_progress_bar_redraws_on_a_terminal_with_elapsed_time_and_eta() -> None:
    now = [0.0]
    tty = Terminal()
    bar = ProgressBar("fig13", time_limit_s=100.0, stream=tty, redraw_s=0.0, clock=lambda: now[0])
    bar.update(sim_s=0.0, distance_to_goal_m=100.0)
    now[0] = 40.0
    bar.update(sim_s=500.0, distance_to_goal_m=50.0)
    bar.close()
    last = tty.getvalue().rstrip("\n").split("\r")[-1]
    assert last.startswith("fig13 [##########..........]")
    assert "50.0 m to goal" in last
    assert "sim   500 s" in last
    assert " 12.5x real time" in last
    assert last.endswith("| 40 s, ETA 40 s")  # half the way in 40 s: 40 s to go


def test_off_a_terminal_the_progress_is_one_line_per_tenth_of_the_way() -> None:
    now = [0.0]
    pipe = io.StringIO()
    bar = ProgressBar("fig13", time_limit_s=100.0, stream=pipe, clock=lambda: now[0])
    for step in range(101):  # the rover closes in on the goal, a metre a second
        now[0] = float(step)
        bar.update(sim_s=10.0 * step, distance_to_goal_m=100.0 - step)
    bar.close()
    lines = pipe.getvalue().splitlines()
    assert len(lines) == 10
    assert "\r" not in pipe.getvalue()
    assert lines[0].startswith("fig13 [##..................]   90.0 m to goal")
    assert lines[0].endswith("| 10 s, ETA 90 s")
    assert lines[-1].endswith("| 100 s, ETA 0 s")


# --- judged by the truth ------------------------------------------------------------------------


def test_goal_reached_is_judged_on_the_true_pose_not_on_the_estimate() -> None:
    """The rover stops 9.2 m along the way to (10, 0): the pilot says it arrived, the truth
    (reference point 0.15 m behind: 0.95 m short, radius 0.1 m + 2 % of 9.2 m) says not."""
    report = report_of(recording_of([0.1] * 4600), goal_reached=True)
    assert report["estimate_arrived"] is True
    assert report["goal_error_m"] == pytest.approx(0.95, abs=0.01)
    assert report["goal_acceptance_m"] == pytest.approx(0.1 + 0.02 * 9.2, abs=0.01)
    assert report["goal_reached"] is False
    assert report["clean"] is False
    assert report["failure_cause"] == "estimator_drift"


def test_a_true_arrival_within_the_slack_is_clean() -> None:
    report = report_of(recording_of([0.1] * 5075), goal_reached=True)
    assert report["goal_error_m"] < report["goal_acceptance_m"]
    assert report["goal_reached"] is True
    assert report["clean"] is True
    assert report["failure_cause"] is None


def test_a_time_limit_short_of_the_goal_is_its_cause() -> None:
    report = report_of(recording_of([0.1] * seconds(20)), goal_reached=False)
    assert report["goal_reached"] is False
    assert report["failure_cause"] == "time_limit"


def test_standing_inside_a_backup_is_counted_apart() -> None:
    speeds = [0.1] * seconds(5) + [0.0] * seconds(1) + [-0.05] * seconds(4) + [0.1] * seconds(5)
    activity: list[str | None] = ["MOVE_TO (10.00, 0.00) m"] * len(speeds)
    for k in range(seconds(5), seconds(10)):
        activity[k] = "BACKUP 0.40 m"
    report = report_of(recording_of(speeds, activity=activity))
    assert report["stops"] == 0
    assert report["backup_stops"] == 1


@pytest.mark.parametrize(
    ("successes", "n", "low", "high"),
    [(29, 40, 0.5717, 0.8389), (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (0, 0, 0.0, 1.0)],
)
def test_wilson_interval(successes: int, n: int, low: float, high: float) -> None:
    lo, hi = wilson_interval(successes, n)
    assert lo == pytest.approx(low, abs=1e-4)
    assert hi == pytest.approx(high, abs=1e-4)
