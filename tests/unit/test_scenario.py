"""Scenario files (vcan_sim/scenarios/reader.py, docs/scenarios.md): every shipped scenario loads
and is what its name promises; broken files fail with an error naming the file and key."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from pilot.commands import Border, Cardinal, Climb, Follow, MoveTo, Reach
from pilot.forward import Side
from vcan_sim.scenarios.model import FaultKind, RockShape, ScenarioError
from vcan_sim.scenarios.reader import available_scenarios, load_scenario, parse_scenario

SHIPPED = (
    "fig11",
    "fig13",
    "marsyard",
    "sand",
    "slope",
    "hillside",
    "traps",
    "trap_u",
    "trap_wall",
    "trap_corridor",
)


def test_every_shipped_scenario_loads() -> None:
    assert set(SHIPPED) <= set(available_scenarios())
    for name in available_scenarios():
        scenario = load_scenario(name)
        assert scenario.name == name
        assert scenario.mission, f"{name} has no mission"
        assert scenario.description


def test_load_by_path_equals_load_by_name() -> None:
    by_name = load_scenario("fig13")
    by_path = load_scenario(Path(__file__).parents[2] / "vcan_sim" / "scenarios" / "fig13.toml")
    assert by_path == by_name


def test_unknown_name_lists_the_known_ones() -> None:
    with pytest.raises(ScenarioError, match=r"no shipped scenario called 'fig99'.*fig11"):
        load_scenario("fig99")


def test_missing_file_is_a_scenario_error(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "absent.toml")


def test_fig11_is_flat_with_the_goal_at_1_1() -> None:
    s = load_scenario("fig11")
    assert s.terrain.is_flat
    assert s.rocks == ()
    assert (s.start.x_m, s.start.y_m, s.start.heading_rad) == (0.0, 0.0, 0.0)
    assert s.mission == (MoveTo(1.0, 1.0, seq=0),)


def test_fig13_has_two_rocks_met_as_the_paper_says() -> None:
    s = load_scenario("fig13")
    assert s.mission == (MoveTo(100.0, 0.0, seq=0),)
    first, second = s.rock("rock-1"), s.rock("rock-2")
    front_edge_m = 0.30  # body origin to the rover's front edge
    # Rock 1 ahead on the start line, its near face inside the 1.5 m grid (in its far
    # row, 1.0-1.5 m beyond the front edge) once the rover has driven 1.5 m.
    face_beyond_edge_m = first.x_m - first.radius_m - (1.5 + front_edge_m)
    assert 1.0 <= face_beyond_edge_m <= 1.5
    assert abs(first.y_m) < first.radius_m
    # Rock 2 as the paper describes it: very close (its near face within the close row,
    # 0.5 m, beyond the front edge) when the rover is at (4.2, -0.75) on its near-parallel
    # leg, and on its right (the rover backs up, then passes it on the left).
    assert 0.0 < second.x_m - second.radius_m - (4.2 + front_edge_m) < 0.5
    assert -1.0 < second.y_m < -0.75
    assert all(r.size_m[2] > 0.2 for r in (first, second))  # too tall to drive over


def test_marsyard_is_a_seeded_rock_field_with_a_goal_across() -> None:
    s = load_scenario("marsyard")
    field = s.rock_field
    assert field is not None
    x0, y0, x1, y1 = field.region_m
    assert x1 - x0 >= 20.0
    assert y1 - y0 >= 20.0
    assert len(s.rocks) == field.count >= 50
    diameters = [max(r.size_m[:2]) for r in s.rocks]
    assert min(diameters) >= 0.10
    assert max(diameters) <= 0.40
    goal = s.mission[-1]
    assert isinstance(goal, MoveTo)
    assert goal.x_m - s.start.x_m >= x1 - x0
    assert s.terrain.roughness is not None
    # The rocks fall where the seed says: a reload is identical, another seed is not.
    assert load_scenario("marsyard").rocks == s.rocks
    text = (Path(__file__).parents[2] / "vcan_sim" / "scenarios" / "marsyard.toml").read_text()
    other = parse_scenario(text.replace("seed = 1997", "seed = 1998"))
    assert other.rocks != s.rocks


def test_slope_and_sand() -> None:
    slope = load_scenario("slope")
    assert len(slope.terrain.slopes) == 1
    assert math.radians(15) <= slope.terrain.slopes[0].angle_rad <= math.radians(25)
    assert isinstance(slope.mission[0], Climb)
    sand = load_scenario("sand")
    assert sand.patches
    assert all(p.friction < sand.terrain.friction for p in sand.patches)
    assert any(p.slip_saturation is not None for p in sand.patches)
    assert sand.patches[0].contains(3.0, 0.0)
    assert not sand.patches[0].contains(0.0, 0.0)


MINIMAL = 'name = "t"\n'


def test_mission_entries_become_pilot_planner_commands() -> None:
    s = parse_scenario(
        MINIMAL
        + """
[[rocks]]
name = "big"
x_m = 3.0
y_m = 1.0
size_m = [0.6, 0.4, 0.3]
[[mission]]
command = "MOVE_TO"
x_m = 2.0
y_m = -1.0
tolerance_m = 0.2
timeout_s = 60
[[mission]]
command = "FOLLOW"
direction = "W"
distance_m = 5.0
[[mission]]
command = "BORDER"
landmark = "big"
side = "right"
sweep_deg = 90
[[mission]]
command = "REACH"
landmark = "big"
standoff_m = 0.4
[[mission]]
command = "CLIMB"
heading_deg = 45
distance_m = 3.0
"""
    )
    move, follow, border, reach, climb = s.mission
    assert move == MoveTo(2.0, -1.0, tolerance_m=0.2, timeout_s=60.0, seq=0)
    assert follow == Follow(Cardinal.W.value, 5.0, seq=1)
    assert isinstance(border, Border)
    assert border.side is Side.RIGHT
    assert border.sweep_rad == pytest.approx(math.pi / 2)
    assert (border.landmark.x_m, border.landmark.radius_m, border.landmark.name) == (
        3.0,
        0.3,
        "big",
    )
    assert isinstance(reach, Reach)
    assert reach.standoff_m == 0.4
    assert climb == Climb(math.radians(45), 3.0, seq=4)


def test_faults_parse_into_a_typed_plan() -> None:
    s = parse_scenario(
        MINIMAL
        + """
[[faults]]
kind = "drop_frames"
target = "WHEEL_STATUS_LF"
start_s = 10
end_s = 20
probability = 0.5
[[faults]]
kind = "gyro_bias_step"
target = "IMU"
start_s = 5
axis = "z"
step_rad_s = 0.01
[[faults]]
kind = "dead_node"
target = "SD_RF"
start_s = 30
[[faults]]
kind = "overheat"
target = "WD_RM"
start_s = 0
"""
    )
    drop, bias, dead, heat = s.faults
    assert (drop.kind, drop.target, drop.start_s, drop.end_s, drop.probability) == (
        FaultKind.DROP_FRAMES,
        "WHEEL_STATUS_LF",
        10.0,
        20.0,
        0.5,
    )
    assert drop.active_at(10.0)
    assert not drop.active_at(20.0)
    assert (bias.axis, bias.step_rad_s, bias.end_s) == ("z", 0.01, None)
    assert bias.active_at(1e6)
    assert dead.kind is FaultKind.DEAD_NODE
    assert heat.extra_heat_w == 10.0  # the documented default


def test_heightfield_files_npy_and_csv(tmp_path: Path) -> None:
    heights = np.arange(12, dtype=np.float64).reshape(3, 4) / 100.0
    np.save(tmp_path / "h.npy", heights)
    np.savetxt(tmp_path / "h.csv", heights, delimiter=",")
    for name in ("h.npy", "h.csv"):
        (tmp_path / "s.toml").write_text(
            f'name = "hf"\n[terrain.heightfield]\nfile = "{name}"\ncell_m = 0.5\n'
            "origin_m = [1.0, 2.0]\n"
        )
        s = load_scenario(tmp_path / "s.toml")
        assert s.terrain.heightfield is not None
        assert s.terrain.heightfield.path == (tmp_path / name).resolve()
        assert not s.terrain.is_flat


def test_rock_field_that_cannot_fit_is_an_error() -> None:
    with pytest.raises(ScenarioError, match="could place only"):
        parse_scenario(
            MINIMAL
            + "[rock_field]\ncount = 500\nregion_m = [1, 0, 2, 1]\ndiameter_m = [0.3, 0.4]\n"
        )


def test_rock_shapes_and_defaults() -> None:
    s = parse_scenario(MINIMAL + "[[rocks]]\nx_m = 1\ny_m = 0\nsize_m = [0.2, 0.2, 0.1]\n")
    (rock,) = s.rocks
    assert rock.shape is RockShape.BOULDER
    assert rock.name == "rock-0"
    assert s.stereo.period_s == 2.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name = [", "not valid TOML"),
        ('name = "x"\nseed = "one"', "seed: expected an integer, got string 'one'"),
        ('name = "x"\nsed = 3', "sed: unknown key"),
        ("[start]\nx_m = 1\nheading = 3", "start.heading: unknown key"),
        ("[[rocks]]\ny_m = 0\nsize_m = [1, 1, 1]", "rocks[0].x_m: missing (required)"),
        (
            "[[rocks]]\nx_m = 0\ny_m = 0\nsize_m = [1, 1]",
            "rocks[0].size_m: expected 3 numbers, got 2",
        ),
        ("[[rocks]]\nx_m = 0\ny_m = 0\nsize_m = [1, -1, 1]", r"rocks[0].size_m[1]: must be > 0"),
        (
            "[[rocks]]\nx_m = 0\ny_m = 0\nsize_m = [1, 1, 1]\nshape = 'cube'",
            "rocks[0].shape: must be one of box, ellipsoid, boulder; got 'cube'",
        ),
        ("[terrain]\nfriction = -0.5", "terrain.friction: must be > 0"),
        ("[terrain]\nextent_m = [0, 0, -1, 5]", "terrain.extent_m: expected [x_min"),
        ("[terrain.roughness]\nwavelength_m = 1", "terrain.roughness.amplitude_m: missing"),
        ("[[terrain.slopes]]\nangle_deg = 20", "terrain.slopes[0].heading_deg: missing"),
        (
            "[[terrain.slopes]]\nangle_deg = 20\nheading_deg = 0\ndirection = 'N'",
            "terrain.slopes[0].direction: give heading_deg or direction, not both",
        ),
        (
            "[terrain.heightfield]\nfile = 'nope.npy'\ncell_m = 0.1",
            "terrain.heightfield.file: no such file",
        ),
        ("[[patches]]\nfriction = 0.2", "patches[0]: a patch needs either region_m or center_m"),
        ("[[mission]]\ncommand = 'GO'", "mission[0].command: must be one of MOVE_TO"),
        ("[[mission]]\ncommand = 'MOVE_TO'\nx_m = 1", "mission[0].y_m: missing (required)"),
        (
            "[[mission]]\ncommand = 'REACH'\nlandmark = 'ghost'",
            "mission[0].landmark: no rock called 'ghost'",
        ),
        (
            "[[mission]]\ncommand = 'MOVE_TO'\nx_m = 1\ny_m = 1\ntolerance_m = 0",
            "mission[0].command: MOVE_TO:",
        ),
        ("[stereo]\nperiod_s = 0", "stereo.period_s: must be > 0"),
        (
            "[[faults]]\nkind = 'meteor'\ntarget = 'IMU'\nstart_s = 0",
            "faults[0].kind: must be one of",
        ),
        (
            "[[faults]]\nkind = 'stuck_encoder'\ntarget = 'IMU'\nstart_s = 0",
            "faults[0].target: 'IMU' is not a target of stuck_encoder",
        ),
        (
            "[[faults]]\nkind = 'drop_frames'\ntarget = 'WD_XX'\nstart_s = 0",
            "faults[0].target: 'WD_XX' is not a target of drop_frames",
        ),
        (
            "[[faults]]\nkind = 'dead_node'\ntarget = 'WD_LF'\nstart_s = 5\nend_s = 2",
            "faults[0].end_s: must be after start_s",
        ),
        (
            "[[faults]]\nkind = 'delay_frames'\ntarget = 'IMU'\nstart_s = 0",
            "faults[0].delay_s: missing (required)",
        ),
        (
            "[[faults]]\nkind = 'drop_frames'\ntarget = 'IMU'\nstart_s = 0\nprobability = 2",
            "faults[0].probability: must be <= 1",
        ),
        (
            "[[faults]]\nkind = 'dead_node'\ntarget = 'IMU'\nstart_s = 0\ndelay_s = 1",
            "faults[0].delay_s: unknown key",
        ),
        ("rocks = 3", "rocks: expected an array of tables"),
        ("[rocks]\nx_m = 1", "rocks: expected an array of tables ([[rocks]]), got a table"),
    ],
)
def test_broken_file_names_the_key(text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, source="broken.toml", base_dir=Path("/nonexistent"))
    assert str(info.value).startswith("broken.toml: ")
    assert message in str(info.value)


def test_the_documented_example_loads() -> None:
    doc = (Path(__file__).parents[2] / "docs" / "scenarios.md").read_text(encoding="utf-8")
    example = doc.split("```toml\n", 1)[1].split("```", 1)[0]
    s = parse_scenario(example, source="docs/scenarios.md")
    assert s.name == "demo"
    assert [type(c) for c in s.mission] == [Reach, MoveTo]
    assert s.patches[0].slip_saturation == 0.3
    assert s.faults[0].kind is FaultKind.GYRO_BIAS_STEP
    assert s.terrain.slopes[0].uphill_heading_rad == Cardinal.N.value


# --- the trap family and the second terrain ---------------------------------------------------


def test_the_trap_family_draws_every_kind_and_keeps_the_goal_behind_the_walls() -> None:
    kinds = set()
    for seed in range(1, 13):
        scenario = load_scenario("traps", seed=seed)
        kind = scenario.rocks[0].name.split("-")[1]
        kinds.add(kind)
        goal_x = scenario.mission[-1].x_m  # type: ignore[union-attr]
        assert all(r.x_m < goal_x - 1.5 for r in scenario.rocks)
        assert all(r.name.startswith(f"trap-{kind}-") for r in scenario.rocks)
        assert load_scenario("traps", seed=seed).rocks == scenario.rocks  # deterministic
    assert kinds == {"u", "wall_gap", "corridor"}


def test_a_wall_with_a_gap_leaves_one_opening_off_the_line() -> None:
    rocks = load_scenario("trap_wall").rocks
    ys = sorted(r.y_m for r in rocks)
    gaps = [(b - a, (a + b) / 2) for a, b in itertools.pairwise(ys) if b - a > 0.5]
    [(width, centre)] = gaps
    assert width == pytest.approx(1.5, abs=0.35)
    assert centre == pytest.approx(2.5, abs=0.2)
    assert all(abs(r.x_m - 4.0) < 1e-9 for r in rocks)


def test_a_power_law_field_has_many_pebbles_and_few_boulders() -> None:
    rocks = [r for r in load_scenario("hillside", seed=3).rocks if r.name.startswith("field-")]
    diameters = sorted(r.size_m[0] for r in rocks)
    assert diameters[0] >= 0.08
    assert diameters[-1] <= 0.55
    median = diameters[len(diameters) // 2]
    assert median < 0.15  # uniform on 8-55 cm would give ~31 cm
    assert sum(d > 0.4 for d in diameters) >= 1


def test_a_trap_dimension_out_of_the_kinds_is_named() -> None:
    text = '[trap]\nkind = "spiral"\n[[mission]]\ncommand = "MOVE_TO"\nx_m = 5.0\ny_m = 0.0\n'
    with pytest.raises(ScenarioError, match=r"trap\.kind"):
        parse_scenario(text, source="t.toml")


@pytest.mark.parametrize("key", ["length_m", "width_m", "distance_m"])
def test_a_trap_too_large_to_place_is_refused_naming_the_key(key: str) -> None:
    """A wall of 10^12 m would be 3·10^12 boulders: refused, not placed."""
    text = (
        f'[trap]\nkind = "u"\n{key} = 1e12\n'
        '[[mission]]\ncommand = "MOVE_TO"\nx_m = 5.0\ny_m = 0.0\n'
    )
    with pytest.raises(ScenarioError, match=rf"trap\.{key}"):
        parse_scenario(text, source="t.toml")
