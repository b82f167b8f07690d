"""``pilot.tunables``: the flat list of live tunables, and the effect of each one.

Every tunable is set while the pilot runs in the closed kinematic loop of
``tests/unit/test_piloting.py`` and its effect is observed from the next cycle on: in the
commanded body motion or wheel setpoints, in the events the monitors raise, in the
manoeuvre the avoidance plans, or in the elevation map the real mapper makes of a
ray-cast stereo pair. Where a controller's law is simple (the paper's proportional band,
the curvature scale) the expected value is computed here from ``docs/fuzzy-control.md``;
elsewhere the test compares *twin* loops — two identical pilots stepped identically (the
loop is deterministic), one of them changed — so both see exactly the same state.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from pilot.commands import (
    ArcTurn,
    Border,
    BorderCommand,
    Follow,
    FollowCommand,
    Landmark,
    MoveTo,
    ObstacleBackup,
    PlannerCommand,
    Reach,
    ReachCommand,
)
from pilot.elevation import ElevationMapper
from pilot.forward import BorderRock, FollowLine, Side
from pilot.geometry import ROCKY7
from pilot.outputs import CycleOutput, Mode
from pilot.reaction_table import AVOIDING, COOLING, DRIVING, RECOVERING
from pilot.stereo_frame import StereoFrame
from pilot.tunables import PilotTunable, pilot_tunables
from pilot.types import Pose2D
from tests.support import synthetic_stereo
from tests.support.pilot_loop import Loop, Rock, make_pilot, reference_xy

Mission = Sequence[PlannerCommand]
EXPECTED_NAMES = {
    "CRUISE_SPEED",
    "WP_BAND",
    "WP_CURV_MAX",
    "VEC_BAND",
    "VEC_CURV_MAX",
    "VEC_AIM_FRAC",
    "LINE_APPROACH",
    "LINE_OFS_BAND",
    "LINE_CURV_MAX",
    "BDR_APPROACH",
    "BDR_OFS_BAND",
    "BDR_CURV_MAX",
    "BDR_CLEAR_MIN",
    "TILT_MAX",
    "TILT_CLEAR",
    "TEMP_HOT",
    "TEMP_RESUME",
    "GOAL_PASSED_R",
    "AVOID_CLOSE",
    "AVOID_BACKUP",
    "AVOID_TURN_R",
    "AVOID_SPD_FRAC",
    "OBST_COUNT",
    "OBST_HEIGHT",
}
CRUISE_M_S = 0.2


def tunables(loop: Loop) -> dict[str, PilotTunable]:
    return {t.name: t for t in pilot_tunables(loop.pilot)}


def setting(loop: Loop, name: str, value: float) -> None:
    tunables(loop)[name].set(value)


def running(mission: Mission, *, mapper: ElevationMapper | None = None) -> Loop:
    pilot = make_pilot(mapper, cruise_speed_m_s=CRUISE_M_S)
    assert pilot.load_mission(mission).accepted
    assert pilot.set_mode(Mode.AUTO).accepted
    assert pilot.arm().accepted
    return Loop(pilot)


def twins(
    mission: Mission,
    *,
    setup_s: float,
    name: str,
    value: float,
    both: Callable[[Loop], None] = lambda _loop: None,
) -> tuple[CycleOutput, CycleOutput, Loop]:
    """Two identical loops run ``setup_s``; ``name`` is set on the second; both step once.

    Returns (unchanged output, changed output, the changed loop)."""
    same, changed = running(mission), running(mission)
    for loop in (same, changed):
        both(loop)
        loop.run_for(setup_s)
    assert same.outputs[-1].telemetry.pose == changed.outputs[-1].telemetry.pose
    setting(changed, name, value)
    return same.step(), changed.step(), changed


def curvature(out: CycleOutput) -> float:
    return out.telemetry.motion.curvature_1_m


def bearing_rad(pose: Pose2D, target: tuple[float, float]) -> float:
    """Bearing of ``target`` from the reference point, relative to the heading."""
    px, py = reference_xy(pose)
    angle = math.atan2(target[1] - py, target[0] - px) - pose.heading_rad
    return math.remainder(angle, math.tau)


def kinds(out: CycleOutput) -> list[str]:
    return [e.kind for e in out.events]


# --- the list ------------------------------------------------------------------------------


def test_the_list_is_flat_unique_and_mavlink_ready() -> None:
    with_mapper = pilot_tunables(make_pilot(ElevationMapper()))
    names = [t.name for t in with_mapper]
    assert set(names) == EXPECTED_NAMES
    assert len(names) == len(set(names))
    for t in with_mapper:
        assert re.fullmatch(r"[A-Z0-9_]{1,16}", t.name), t.name
        assert t.min_value <= t.default <= t.max_value, t.name
        assert t.get() == t.default, t.name
        assert t.description, t.name
    without = {t.name for t in pilot_tunables(make_pilot())}
    assert without == EXPECTED_NAMES - {"OBST_COUNT", "OBST_HEIGHT"}


def test_docs_list_every_tunable() -> None:
    doc = (Path(__file__).resolve().parents[2] / "docs" / "piloting.md").read_text()
    rows = {line.split("|")[1].strip(" `") for line in doc.splitlines() if line.startswith("| `")}
    assert rows >= EXPECTED_NAMES


def _inside(t: PilotTunable) -> float:
    """A value in range a tenth of the way from the default toward a limit."""
    if t.max_value > t.default:
        value = t.default + 0.1 * (t.max_value - t.default)
    else:
        value = t.default - 0.1 * (t.default - t.min_value)
    return float(round(value)) if t.name == "OBST_COUNT" else value


@pytest.mark.parametrize("name", sorted(EXPECTED_NAMES))
def test_every_setter_refuses_bad_values_and_keeps_good_ones(name: str) -> None:
    loop = running([MoveTo(2.0, 0.0)], mapper=ElevationMapper())
    loop.step()
    t = tunables(loop)[name]
    span = t.max_value - t.min_value
    for bad in (math.nan, math.inf, t.min_value - 0.1 * span - 1e-3, t.max_value + 0.1 * span):
        with pytest.raises(ValueError, match=name):
            t.set(bad)
        assert t.get() == t.default
    value = _inside(t)
    t.set(value)
    assert t.get() == value
    loop.step()  # the pilot runs on with it
    assert loop.pilot.state == DRIVING


def test_cross_checks_name_the_other_tunable_and_change_nothing() -> None:
    loop = running([MoveTo(2.0, 0.0)])
    with pytest.raises(ValueError, match=r"TILT_MAX.*tilt_clear_rad"):
        setting(loop, "TILT_MAX", 0.3)  # under TILT_CLEAR's 0.349 rad
    with pytest.raises(ValueError, match=r"TEMP_RESUME.*resume_c < hot_c"):
        setting(loop, "TEMP_RESUME", 72.0)  # over TEMP_HOT's 70 degC
    with pytest.raises(ValueError, match=r"OBST_COUNT.*whole number"):
        tunables(Loop(make_pilot(ElevationMapper())))["OBST_COUNT"].set(2.5)
    assert loop.pilot.monitors.tilt.limit_rad == pytest.approx(math.radians(25.0))
    assert loop.pilot.monitors.temperature.resume_c == 55.0


# --- speed and the forward controllers -----------------------------------------------------


def test_cruise_speed_changes_the_commanded_wheel_speed() -> None:
    loop = running([Follow(0.0, 20.0)])
    loop.run_for(2.0)
    r = ROCKY7.wheel_radius_m
    assert loop.outputs[-1].setpoints.wheel_velocity_rad_s == pytest.approx([0.2 / r] * 6)
    setting(loop, "CRUISE_SPEED", 0.25)
    assert loop.step().telemetry.motion.speed_m_s == 0.25
    loop.run_for(1.0)  # the wheels accelerate within their limit
    assert loop.outputs[-1].setpoints.wheel_velocity_rad_s == pytest.approx([0.25 / r] * 6)


def test_a_wider_waypoint_band_turns_more_gently_on_the_same_error() -> None:
    goal = (10.0, 0.3)  # ~1.7 deg to the left: inside the 5 deg band
    same, wide, _ = twins([MoveTo(*goal)], setup_s=0.1, name="WP_BAND", value=math.radians(20.0))
    theta = bearing_rad(wide.telemetry.pose, goal)
    assert 0.0 < theta < math.radians(5.0)
    # turn = Orientation / band inside the band, times the full-turn curvature (2 /m).
    assert curvature(same) == pytest.approx(2.0 * theta / math.radians(5.0), rel=1e-6)
    assert curvature(wide) == pytest.approx(2.0 * theta / math.radians(20.0), rel=1e-6)
    assert 0.0 < curvature(wide) < curvature(same)


def test_waypoint_max_curvature_is_the_saturated_turn() -> None:
    same, sharper, _ = twins([MoveTo(-1.0, 1.0)], setup_s=0.1, name="WP_CURV_MAX", value=3.0)
    assert curvature(same) == pytest.approx(2.0)
    assert curvature(sharper) == pytest.approx(3.0)


def _vector_curvature(
    command: ReachCommand, pose: Pose2D, *, band_rad: float, aim_fraction: float, max_1_m: float
) -> float:
    """The law of "go to a vector" as docs/fuzzy-control.md §4 states it (unsaturated)."""
    gx, gy = command.goal_xy
    px, py = reference_xy(pose)
    behind = aim_fraction * math.hypot(gx - px, gy - py)
    aim = (
        gx - behind * math.cos(command.approach_rad),
        gy - behind * math.sin(command.approach_rad),
    )
    theta = bearing_rad(pose, aim)
    assert abs(theta) < band_rad, "the check needs the proportional region"
    return max_1_m * theta / band_rad


REACH = [Reach(Landmark(3.0, 1.0, 0.2), standoff_m=0.3)]


def test_the_vector_band_and_max_curvature_reach_the_controller() -> None:
    # Starting on the approach line, the aim is 17.6 deg left: saturated at 5 deg.
    same, sharper, _ = twins(REACH, setup_s=0.1, name="VEC_CURV_MAX", value=3.0)
    assert curvature(same) == pytest.approx(2.0)
    assert curvature(sharper) == pytest.approx(3.0)
    same, wide, loop = twins(REACH, setup_s=0.1, name="VEC_BAND", value=math.radians(60.0))
    command = loop.pilot.mission_queue.peek()
    assert isinstance(command, ReachCommand)
    expected = _vector_curvature(
        command, wide.telemetry.pose, band_rad=math.radians(60.0), aim_fraction=0.5, max_1_m=2.0
    )
    assert curvature(wide) == pytest.approx(expected, rel=1e-6)
    assert 0.0 < curvature(wide) < curvature(same)


def test_the_vector_aim_fraction_moves_the_aim_point() -> None:
    def proportional(loop: Loop) -> None:
        setting(loop, "VEC_BAND", 1.5)

    same, changed, loop = twins(
        REACH, setup_s=3.0, name="VEC_AIM_FRAC", value=0.2, both=proportional
    )
    command = loop.pilot.mission_queue.peek()
    assert isinstance(command, ReachCommand)
    pose = changed.telemetry.pose
    for out, fraction in ((same, 0.5), (changed, 0.2)):
        expected = _vector_curvature(
            command, pose, band_rad=1.5, aim_fraction=fraction, max_1_m=2.0
        )
        assert curvature(out) == pytest.approx(expected, rel=1e-6)
    assert abs(curvature(changed) - curvature(same)) > 0.01


LINE = [Follow(0.5, 10.0)]  # the line runs 29 deg left of the rover's heading


def test_line_max_curvature_scales_the_turn() -> None:
    same, sharper, _ = twins(LINE, setup_s=1.5, name="LINE_CURV_MAX", value=3.0)
    assert curvature(same) > 0.05
    assert curvature(sharper) == pytest.approx(1.5 * curvature(same), rel=1e-9)


ROCK = Landmark(0.0, 1.0, 0.3)
BORDER = [Border(ROCK, clearance_m=0.5, side=Side.LEFT, sweep_rad=2.0 * math.pi)]
PATH_CURVATURE_1_M = 1.0 / (0.3 + 0.5)  # the circle's own, fed forward (rock on the left)


def test_border_max_curvature_scales_the_fuzzy_part_of_the_turn() -> None:
    same, sharper, _ = twins(BORDER, setup_s=1.0, name="BDR_CURV_MAX", value=3.0)
    fuzzy = curvature(same) - PATH_CURVATURE_1_M
    assert abs(fuzzy) > 0.05
    assert curvature(sharper) - PATH_CURVATURE_1_M == pytest.approx(1.5 * fuzzy, rel=1e-9)


@pytest.mark.parametrize(
    ("mission", "name", "value"),
    [
        (LINE, "LINE_APPROACH", 1.2),
        (LINE, "LINE_OFS_BAND", 2.0),
        (BORDER, "BDR_APPROACH", 1.2),
        (BORDER, "BDR_OFS_BAND", 2.0),
    ],
    ids=["LINE_APPROACH", "LINE_OFS_BAND", "BDR_APPROACH", "BDR_OFS_BAND"],
)
def test_a_wider_tracking_set_weakens_its_own_error_term(
    mission: Mission, name: str, value: float
) -> None:
    """Near the path the turn is about ``h / a - o / b`` (docs/fuzzy-control.md §5): a
    wider approach angle ``a`` weakens the heading-error term, a wider offset band ``b``
    the offset term, so the turn moves the other way from what that term asked."""
    same, changed, loop = twins(mission, setup_s=1.0, name=name, value=value)
    command = loop.pilot.mission_queue.peek()
    assert isinstance(command, FollowCommand | BorderCommand)
    assert isinstance(command.controller, FollowLine | BorderRock)
    heading_error, offset = command.controller.errors(changed.telemetry.pose)
    assert abs(heading_error) > 0.02
    assert abs(offset) > 0.01
    delta = curvature(changed) - curvature(same)
    assert abs(delta) > 1e-3
    if name.endswith("APPROACH"):
        assert math.copysign(1.0, delta) == -math.copysign(1.0, heading_error)
    else:
        assert math.copysign(1.0, delta) == math.copysign(1.0, offset)


def test_the_border_clearance_floor_widens_a_running_border() -> None:
    same, wider, loop = twins(BORDER, setup_s=3.0, name="BDR_CLEAR_MIN", value=0.8)
    command = loop.pilot.mission_queue.peek()
    assert isinstance(command, BorderCommand)
    assert command.clearance_m == 0.8
    assert curvature(wider) != curvature(same)  # from the next cycle
    loop.run_for(30.0)
    clearances = [
        math.hypot(x - ROCK.x_m, y - ROCK.y_m) - ROCK.radius_m
        for x, y in (reference_xy(o.telemetry.pose) for o in loop.outputs[-500:])
    ]
    assert min(clearances) > 0.75
    assert max(clearances) < 0.85


# --- monitors ------------------------------------------------------------------------------


def test_a_lower_tilt_limit_sees_a_tilt_the_default_does_not() -> None:
    loop = running([MoveTo(5.0, 0.0)])
    loop.pitch = lambda t: -0.3 if t >= 0.5 else 0.0  # 17 deg: under the 25 deg limit
    loop.run_for(1.5)
    assert not loop.events("tilt.large")
    setting(loop, "TILT_CLEAR", 0.2)
    setting(loop, "TILT_MAX", 0.25)
    out = loop.step()
    assert "tilt.large" in kinds(out)
    assert loop.pilot.state == RECOVERING


def test_the_tilt_clear_level_decides_when_a_tilt_is_over() -> None:
    loop = running([MoveTo(5.0, 0.0)])
    loop.pitch = lambda t: -0.5 if 0.5 <= t < 1.0 else -0.3
    loop.run_for(0.8)
    assert loop.events("tilt.large")
    setting(loop, "TILT_CLEAR", 0.25)
    loop.run_for(1.0)  # back at 0.3 rad: over the new clear level
    assert not loop.events("tilt.cleared")
    setting(loop, "TILT_CLEAR", 0.35)
    assert "tilt.cleared" in kinds(loop.step())


def test_a_lower_hot_limit_pauses_the_rover() -> None:
    loop = running([MoveTo(5.0, 0.0)])
    loop.temperature = lambda _t: 65.0
    loop.run_for(1.0)
    assert not loop.events("motor.overtemp")
    setting(loop, "TEMP_HOT", 60.0)
    out = loop.step()
    assert "motor.overtemp" in kinds(out)
    assert loop.pilot.state == COOLING


def test_a_higher_resume_level_resumes_sooner() -> None:
    loop = running([MoveTo(5.0, 0.0)])
    loop.temperature = lambda t: 75.0 if t < 1.0 else 60.0
    loop.run_for(2.0)
    assert loop.pilot.state == COOLING  # 60 degC: not yet at the 55 degC resume level
    setting(loop, "TEMP_RESUME", 62.0)
    assert "motor.cooled" in kinds(loop.step())
    loop.step()
    assert loop.pilot.state == DRIVING


def test_the_passed_goal_radius_decides_whether_a_pass_completes_the_goal() -> None:
    """A goal inside the turning circle is orbited, never reached, only passed."""
    mission: Mission = [MoveTo(0.1, 0.3, tolerance_m=0.05)]
    default, narrow = running(mission), running(mission)
    setting(narrow, "GOAL_PASSED_R", 0.05)
    default.run_until(lambda o: "goal.passed" in kinds(o), max_s=20)
    narrow.run_for(20.0)
    assert not narrow.events("goal.passed")
    assert narrow.pilot.state == DRIVING
    setting(narrow, "GOAL_PASSED_R", 1.0)
    narrow.run_until(lambda o: "goal.passed" in kinds(o), max_s=20)


# --- avoidance -----------------------------------------------------------------------------


def _rock_ahead(loop: Loop, gap_m: float) -> None:
    """Put a rock ``gap_m`` ahead of the front edge, on the rover's axis."""
    x0 = loop.rover.pose.x_m
    loop.rocks = [Rock(x0 + 0.30 + gap_m + 0.12, 0.05, 0.12)]


def _planned(loop: Loop) -> dict[str, object]:
    out = loop.run_until(lambda o: "avoidance.planned" in kinds(o), max_s=5)
    (event,) = [e for e in out.events if e.kind == "avoidance.planned"]
    return dict(event.data)


def test_a_larger_very_close_distance_backs_up_from_a_farther_obstacle() -> None:
    default, cautious = running([MoveTo(5.0, 0.0)]), running([MoveTo(5.0, 0.0)])
    setting(cautious, "AVOID_CLOSE", 0.6)
    for loop in (default, cautious):
        loop.run_for(1.0)
        _rock_ahead(loop, 0.45)
    assert _planned(default)["rule"] == 2
    assert _planned(cautious)["rule"] == 1
    assert isinstance(cautious.pilot.mission_queue.peek(), ObstacleBackup)


def test_the_backup_length_is_how_far_rule_one_backs_up() -> None:
    backed = []
    for backup_m in (None, 0.7):
        loop = running([MoveTo(5.0, 0.0)])
        # Still "very close" all the way back, so no new decision cuts the backup short.
        setting(loop, "AVOID_CLOSE", 1.0)
        if backup_m is not None:
            setting(loop, "AVOID_BACKUP", backup_m)
        loop.run_for(1.0)
        _rock_ahead(loop, 0.15)
        assert _planned(loop)["rule"] == 1
        backup = loop.pilot.mission_queue.peek()
        assert isinstance(backup, ObstacleBackup)
        x0 = loop.outputs[-1].telemetry.pose.x_m
        loop.run_until(lambda o: "command.done" in kinds(o), max_s=20)
        backed.append((backup.distance_m, x0 - loop.outputs[-1].telemetry.pose.x_m))
    (default_m, default_backed), (longer_m, longer_backed) = backed
    assert (default_m, longer_m) == (0.4, 0.7)
    assert default_backed == pytest.approx(0.4, abs=0.02)
    assert longer_backed == pytest.approx(0.7, abs=0.02)


def test_the_turn_radius_and_speed_fraction_shape_the_manoeuvre() -> None:
    loop = running([MoveTo(5.0, 0.0)])
    setting(loop, "AVOID_TURN_R", 1.0)
    setting(loop, "AVOID_SPD_FRAC", 0.5)
    loop.rocks = [Rock(2.6, 0.0, 0.15)]
    assert _planned(loop)["rule"] == 2
    first, second = list(loop.pilot.mission_queue)[:2]
    assert isinstance(first, ArcTurn)
    assert isinstance(second, ArcTurn)
    assert (first.curvature_1_m, second.curvature_1_m) == (-1.0, 1.0)
    out = loop.step()
    assert loop.pilot.state == AVOIDING
    assert out.telemetry.motion.speed_m_s == pytest.approx(0.5 * CRUISE_M_S)
    assert out.telemetry.motion.curvature_1_m == -1.0


# --- the elevation map's thresholds --------------------------------------------------------


@functools.cache
def _rock_pair() -> StereoFrame:
    rock = synthetic_stereo.Rock(1.05, 0.0, 0.10, 0.15)  # 15 cm tall, in MF
    return synthetic_stereo.render_pair(synthetic_stereo.Scene(rocks=(rock,)), seed=7)


def _occupied_after(loop: Loop) -> list[str]:
    frame = _rock_pair()
    out = loop.step(stereo=dataclasses.replace(frame, cycle=loop.cycle))
    assert out.telemetry.occupancy is not None
    return [c for c, busy in out.telemetry.occupancy.items() if busy]


def test_the_lowest_advertised_obstacle_height_is_accepted() -> None:
    """OBST_HEIGHT's range stops above the mapper's detection margin, which it must exceed."""
    loop = running([MoveTo(2.0, 0.0)], mapper=ElevationMapper())
    loop.step()
    t = tunables(loop)["OBST_HEIGHT"]
    t.set(t.min_value)
    assert t.get() == t.min_value
    loop.step()


@pytest.mark.parametrize(("name", "value"), [("OBST_HEIGHT", 0.2), ("OBST_COUNT", 59.0)])
def test_the_map_thresholds_decide_what_is_an_obstacle(name: str, value: float) -> None:
    loop = running([MoveTo(5.0, 0.0)], mapper=ElevationMapper())
    loop.step()
    assert loop.pilot.set_mode(Mode.HOLD).accepted  # stays where the pair was taken, reacts not
    assert _occupied_after(loop) == ["MF"]
    setting(loop, name, value)
    assert _occupied_after(loop) == []
