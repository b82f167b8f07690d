"""Reading scenario files into the model (``vcan_sim.scenarios.model``).

More: ``docs/scenarios.md`` (vcan_sim.scenarios.reader).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

from gateway.toml_schema import Problems, SchemaError, Table, parse_toml
from pilot.commands import Border, Climb, Follow, Landmark, MoveTo, Reach
from pilot.forward import Side
from vcan_sim.scenarios.fault_entries import read_fault
from vcan_sim.scenarios.model import (
    MissionCommand,
    Patch,
    Rock,
    RockShape,
    Scenario,
    ScenarioError,
    StartPose,
    StereoSpec,
)
from vcan_sim.scenarios.rock_field import expand_rock_field, read_rock_field
from vcan_sim.scenarios.terrain_reader import read_heading, read_terrain
from vcan_sim.scenarios.trap import read_trap, trap_rocks

SCENARIO_SUFFIX = ".toml"
COMMANDS = ("MOVE_TO", "FOLLOW", "BORDER", "REACH", "CLIMB")
T = TypeVar("T")


def scenario_dir() -> Path:
    """The folder of the shipped scenarios (package data)."""
    return Path(str(resources.files("vcan_sim.scenarios")))


def available_scenarios() -> list[str]:
    """Names of the shipped scenarios, sorted."""
    return sorted(p.stem for p in scenario_dir().glob(f"*{SCENARIO_SUFFIX}"))


def scenario_path(name_or_path: str | Path) -> Path:
    """The file of a shipped scenario's name (``"fig13"``), or ``name_or_path`` itself when
    it looks like a path (a ``Path``, a ``/`` in it, or the ``.toml`` suffix); ScenarioError
    naming the shipped scenarios for an unknown name."""
    text_arg = str(name_or_path)
    if isinstance(name_or_path, Path) or text_arg.endswith(SCENARIO_SUFFIX) or "/" in text_arg:
        return Path(name_or_path)
    path = scenario_dir() / f"{text_arg}{SCENARIO_SUFFIX}"
    if not path.is_file():
        known = ", ".join(available_scenarios())
        raise ScenarioError([f"no shipped scenario called {text_arg!r} (known: {known})"])
    return path


def load_scenario(name_or_path: str | Path, *, seed: int | None = None) -> Scenario:
    """A shipped scenario by name (``"fig13"``) or any scenario file by path, built with
    ``seed`` instead of the file's own when given."""
    path = scenario_path(name_or_path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError([f"{path}: cannot read: {exc.strerror or exc}"]) from exc
    source = path.name if seed is None else f"{path.name} (seed {seed})"
    return parse_scenario(
        _text(raw, path), source=source, base_dir=path.parent, default_name=path.stem, seed=seed
    )


def _text(raw: bytes, path: Path) -> str:
    """The scenario file's bytes as text; ScenarioError for a binary or non-UTF-8 file."""
    if b"\x00" in raw:
        raise ScenarioError([f"{path}: a binary file (NUL bytes), not a scenario's TOML text"])
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            [f"{path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})"]
        ) from None


def parse_scenario(
    text: str,
    *,
    source: str = "<string>",
    base_dir: Path | None = None,
    default_name: str = "unnamed",
    seed: int | None = None,
) -> Scenario:
    """Parse and validate scenario TOML ``text``; ``source`` names it in every problem.

    ``base_dir`` resolves relative paths (a heightfield file); default: the current
    directory. ``seed`` replaces the file's ``seed`` (the rock field is drawn from it).
    """
    try:
        data = parse_toml(text, where=source)
    except SchemaError as exc:
        raise ScenarioError(exc.problems) from exc
    problems = Problems(prefix=f"{source}: ")
    root = Table(data, path="", problems=problems)
    scenario = _build(
        root, source=source, base_dir=base_dir or Path.cwd(), default_name=default_name, seed=seed
    )
    if problems or scenario is None:
        raise ScenarioError(problems.lines)
    return scenario


def _read(problems: Problems, read: Callable[[], T], fallback: T) -> T:
    """``read()``, or ``fallback`` after a problem (recorded; reading goes on)."""
    with problems.guard():
        return read()
    return fallback


def _entries(table: Table, key: str, read: Callable[[Table, int], T]) -> tuple[list[T], bool]:
    """(each readable entry of the array of tables ``key``, whether all were readable)."""
    problems = table.problems
    before = len(problems.lines)
    out: list[T] = []
    with problems.guard():
        for i, entry in enumerate(table.tables(key)):
            with problems.guard():
                out.append(read(entry, i))
    return out, len(problems.lines) == before


def _build(
    root: Table, *, source: str, base_dir: Path, default_name: str, seed: int | None
) -> Scenario | None:
    """The scenario, or None when a part could not be read (its problems recorded)."""
    problems = root.problems
    name = _read(problems, lambda: root.string("name", default_name), default_name)
    description = _read(problems, lambda: root.string("description", ""), "")
    file_seed = _read(problems, lambda: root.integer("seed", 0, minimum=0), 0)
    seed = file_seed if seed is None else seed
    time_limit_s = _read(problems, lambda: root.number("time_limit_s", 600.0, positive=True), 600.0)
    start = _read(problems, lambda: _read_start(root), StartPose(0.0, 0.0, 0.0))
    rocks, rocks_read = _entries(root, "rocks", lambda t, i: _read_rock(t, index=i, seed=seed))
    with problems.guard():
        _check_unique_names(root, "rocks", [r.name for r in rocks])
    patches, _ = _entries(root, "patches", lambda t, i: _read_patch(t, index=i))
    with problems.guard():
        _check_unique_names(root, "patches", [p.name for p in patches])
    with problems.guard():
        trap_table = root.table("trap")
        if trap_table is not None:
            rocks += trap_rocks(read_trap(trap_table, seed=seed), seed=seed)
    rock_field = None
    with problems.guard():
        field_table = root.table("rock_field")
        if field_table is not None:
            rock_field = read_rock_field(field_table)
            if rocks_read:
                rocks += expand_rock_field(
                    rock_field, seed=seed, fixed=rocks, start=start, table=field_table
                )
    mission, _ = _entries(
        root, "mission", lambda t, i: _read_command(t, rocks, seq=i, rocks_read=rocks_read)
    )
    stereo = _read(problems, lambda: _read_stereo(root.table("stereo")), None)
    faults, _ = _entries(root, "faults", lambda t, _i: read_fault(t))
    terrain = None
    with problems.guard():
        terrain_table = root.table("terrain") or Table({}, path="terrain", problems=problems)
        terrain = read_terrain(
            terrain_table,
            base_dir=base_dir,
            start=start,
            rocks=rocks,
            patches=patches,
            mission=mission,
            derive_extent=not problems,  # from everything read before it
        )
    with problems.guard():
        root.finish()
    if problems or terrain is None or stereo is None:
        return None
    return Scenario(
        name=name,
        description=description,
        source=source,
        seed=seed,
        time_limit_s=time_limit_s,
        start=start,
        terrain=terrain,
        rocks=tuple(rocks),
        rock_field=rock_field,
        patches=tuple(patches),
        mission=tuple(mission),
        stereo=stereo,
        faults=tuple(faults),
    )


def _check_unique_names(root: Table, key: str, names: Sequence[str]) -> None:
    seen: set[str] = set()
    for i, n in enumerate(names):
        if n in seen:
            root.fail(f"{key}[{i}].name", f"duplicate name {n!r}")
        seen.add(n)


def _read_start(root: Table) -> StartPose:
    table = root.table("start")
    if table is None:
        return StartPose(0.0, 0.0, 0.0)
    start = StartPose(
        x_m=table.number("x_m", 0.0),
        y_m=table.number("y_m", 0.0),
        heading_rad=math.radians(table.number("heading_deg", 0.0)),
    )
    table.finish()
    return start


def _read_rock(table: Table, *, index: int, seed: int) -> Rock:
    shape = RockShape(table.string("shape", "boulder", choices=[s.value for s in RockShape]))
    size = table.numbers("size_m", 3, positive=True)
    rock = Rock(
        name=table.string("name", f"rock-{index}"),
        x_m=table.number("x_m"),
        y_m=table.number("y_m"),
        size_m=(size[0], size[1], size[2]),
        shape=shape,
        yaw_rad=math.radians(table.number("yaw_deg", 0.0)),
        seed=seed * 1000 + index,
        friction=table.optional_number("friction", positive=True),
        base_m=table.number("base_m", 0.0, minimum=0.0),
    )
    if rock.base_m > 0.0 and shape is not RockShape.BOX:
        table.fail("base_m", "only a box can float above the ground (an overhang)")
    table.finish()
    return rock


def _read_patch(table: Table, *, index: int) -> Patch:
    has_rect = table.has("region_m")
    has_circle = table.has("center_m") or table.has("radius_m")
    if has_rect == has_circle:
        table.fail_table("a patch needs either region_m or center_m with radius_m")
    rect = None
    circle = None
    if has_rect:
        x0, y0, x1, y1 = table.numbers("region_m", 4)
        if x1 <= x0 or y1 <= y0:
            table.fail("region_m", "expected [x_min, y_min, x_max, y_max] with max > min")
        rect = (x0, y0, x1, y1)
    else:
        cx, cy = table.numbers("center_m", 2)
        circle = (cx, cy, table.number("radius_m", positive=True))
    patch = Patch(
        name=table.string("name", f"patch-{index}"),
        friction=table.number("friction", positive=True, maximum=3.0),
        rect_m=rect,
        circle_m=circle,
        slip_saturation=table.optional_number("slip_saturation", positive=True, maximum=1.0),
    )
    table.finish()
    return patch


def _read_command(
    table: Table, rocks: Sequence[Rock], *, seq: int, rocks_read: bool
) -> MissionCommand:
    """One ``[[mission]]`` entry as a ``pilot.commands`` spec (its own checks apply).

    A landmark that names no rock is a problem only when every rock could be read."""
    kind = table.string("command", choices=COMMANDS)
    options: dict[str, Any] = {}

    def option(key: str, field_name: str | None = None, *, degrees: bool = False) -> None:
        value = table.optional_number(key)
        if value is not None:
            options[field_name or key] = math.radians(value) if degrees else value

    option("timeout_s")
    command: MissionCommand
    try:
        if kind == "MOVE_TO":
            option("tolerance_m")
            command = MoveTo(table.number("x_m"), table.number("y_m"), seq=seq)
        elif kind in ("FOLLOW", "CLIMB"):
            heading = read_heading(table, required=True)
            assert heading is not None
            distance = table.number("distance_m", positive=True)
            if kind == "FOLLOW":
                command = Follow(heading, distance, seq=seq)
            else:
                option("speed_fraction")
                command = Climb(heading, distance, seq=seq)
        else:
            landmark = _landmark(table, rocks, rocks_read=rocks_read)
            if kind == "BORDER":
                option("clearance_m")
                option("sweep_deg", "sweep_rad", degrees=True)
                side = table.string("side", "left", choices=("left", "right"))
                command = Border(
                    landmark, side=Side.LEFT if side == "left" else Side.RIGHT, seq=seq
                )
            else:
                option("standoff_m")
                option("tolerance_m")
                command = Reach(landmark, seq=seq)
        if options:
            command = dataclasses.replace(command, **options)
    except ValueError as exc:
        table.fail("command", f"{kind}: {exc}")
    table.finish()
    return command


def _landmark(table: Table, rocks: Sequence[Rock], *, rocks_read: bool) -> Landmark:
    name = table.string("landmark")
    rock = next((r for r in rocks if r.name == name), None)
    if rock is None:
        if not rocks_read:  # the rock may be one that could not be read
            table.give_up()
        names = ", ".join(r.name for r in rocks if not r.name.startswith("field-"))
        table.fail("landmark", f"no rock called {name!r} (named rocks: {names or 'none'})")
    return Landmark(rock.x_m, rock.y_m, rock.radius_m, name=rock.name)


def _read_stereo(table: Table | None) -> StereoSpec:
    if table is None:
        return StereoSpec(period_s=2.0, enabled=True)
    spec = StereoSpec(
        period_s=table.number("period_s", 2.0, positive=True),
        enabled=table.boolean("enabled", True),
    )
    table.finish()
    return spec


__all__ = [
    "SCENARIO_SUFFIX",
    "available_scenarios",
    "load_scenario",
    "parse_scenario",
    "scenario_dir",
]
