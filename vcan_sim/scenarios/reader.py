"""Scenario files: the world, the start, the mission and the faults of one simulated run.

A scenario is a TOML file a user can write by hand; ``docs/scenarios.md`` documents every
key. ``load_scenario("fig13")`` finds a shipped scenario (``vcan_sim/scenarios/*.toml``,
package data) by name, ``load_scenario(path)`` reads any file, ``parse_scenario(text)``
reads a string. A file that cannot be used raises :class:`ScenarioError` whose message
names the file and the key (``fig13.toml: rocks[1].size_m: expected 3 numbers, got 2``);
unknown keys are errors too, so a misspelt key never silently falls back to a default.

Angles are degrees in the file (an operator edge: ``heading_deg``) and radians here.
World frame as in ``pilot.geometry``: x along the start heading unless the scenario says
otherwise, y left, z up. Mission entries become ``pilot.commands`` planner command specs
(the pilot's own types), so named directions follow its convention: north is world +x,
east is world −y. A rock field is expanded into concrete rocks when the file is read (seeded by
the scenario's ``seed``), so the same file always gives the same world.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import re
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from drivers.cia402.config import frame_names
from drivers.codec import Codec
from drivers.protocol import ALL_NODES, PILOT_NODE
from pilot.commands import (
    Border,
    Cardinal,
    Climb,
    Follow,
    Landmark,
    MoveTo,
    PlannerCommand,
    Reach,
)
from pilot.forward import Side

SCENARIO_SUFFIX = ".toml"
MAX_TERRAIN_CELLS = 4_000_000
"""Most grid cells of a terrain (the plant samples every layer onto the whole grid, in
memory: 200 × 200 m at 0.1 m); also refuses positions so far out that the extent's
margin vanishes in floating point."""
MAX_OCTAVES = 16
"""Most roughness octaves: the plant samples each onto the whole grid, and the 16th has
1/65,536 of the first one's amplitude (at most 1 m): 15 µm, below any grid's detail."""
MAX_FIELD_ROCKS = 500
"""Most rocks a ``rock_field`` may ask for: placement tries up to 200 candidates a rock,
each checked against every rock placed, so the loader's time grows with the square of
the count (500 in a region too small for them: ~6 s to find out)."""


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the file and the key."""


# --------------------------------------------------------------------------- the world


@dataclass(frozen=True, slots=True)
class StartPose:
    """Where the rover is put down: world position (m) and heading (rad, CCW from x)."""

    x_m: float
    y_m: float
    heading_rad: float


@dataclass(frozen=True, slots=True)
class Roughness:
    """Procedural roughness: smooth noise of ``octaves`` octaves, seeded by the scenario.

    The first octave has wavelength ``wavelength_m`` and peak amplitude ``amplitude_m``;
    each further octave halves both.
    """

    amplitude_m: float
    wavelength_m: float
    octaves: int


@dataclass(frozen=True, slots=True)
class Slope:
    """A planar ramp: rises at ``angle_rad`` towards ``uphill_heading_rad``.

    The height is ``tan(angle) * s`` where ``s`` is the distance uphill from the foot line
    through ``foot_x_m, foot_y_m``, clamped to ``[0, length_m]`` (a plateau after it);
    ``length_m`` None means the ramp never ends (the whole map is inclined beyond the
    foot, and declined before it when ``both_sides``).
    """

    foot_x_m: float
    foot_y_m: float
    uphill_heading_rad: float
    angle_rad: float
    length_m: float | None
    both_sides: bool


@dataclass(frozen=True, slots=True)
class HeightfieldFile:
    """Heights from a file: a 2-D array (``.npy`` or comma-separated ``.csv``) in metres.

    Element ``[i, j]`` is the height at ``x = origin_x_m + j * cell_m``,
    ``y = origin_y_m + i * cell_m`` (rows run along +y, columns along +x).
    """

    path: Path
    cell_m: float
    origin_x_m: float
    origin_y_m: float


@dataclass(frozen=True, slots=True)
class TerrainSpec:
    """The ground: heights (sum of the layers, flat when none), extent and friction.

    ``extent_m`` is ``(x_min, y_min, x_max, y_max)`` of the heightfield and of the drawn
    ground; None lets the loader derive it from the start, mission, rocks and patches.
    ``friction`` is the wheel–ground friction coefficient outside any patch.
    """

    extent_m: tuple[float, float, float, float]
    cell_m: float
    friction: float
    roughness: Roughness | None
    slopes: tuple[Slope, ...]
    heightfield: HeightfieldFile | None

    @property
    def is_flat(self) -> bool:
        """True when the ground is the plane z = 0 (no layer at all)."""
        return self.roughness is None and not self.slopes and self.heightfield is None


class RockShape(enum.Enum):
    """How a rock is drawn and collides (a convex hull for all but the box)."""

    BOX = "box"
    ELLIPSOID = "ellipsoid"
    BOULDER = "boulder"


@dataclass(frozen=True, slots=True)
class Rock:
    """A static rock standing on the ground at ``(x_m, y_m)``.

    ``size_m`` is (length along its own x, width, height above the ground); ``yaw_rad``
    turns it about z. Ellipsoids and boulders are half buried (their widest section is
    at ground level); a box stands on the ground. ``seed`` shapes a boulder.
    ``friction`` (None: the plant's rock default) is the rock's own coefficient, which
    pybullet multiplies by the wheel's. ``base_m`` lifts a box's bottom above the ground:
    an overhang a wheel wedges under and stalls against (a plain wall it would climb).
    """

    name: str
    x_m: float
    y_m: float
    size_m: tuple[float, float, float]
    shape: RockShape
    yaw_rad: float
    seed: int
    friction: float | None = None
    base_m: float = 0.0

    @property
    def radius_m(self) -> float:
        """Radius of the rock's footprint circle (half its larger ground dimension)."""
        return max(self.size_m[0], self.size_m[1]) / 2.0


@dataclass(frozen=True, slots=True)
class RockField:
    """A seeded random rock field; its rocks are in ``Scenario.rocks`` as ``field-NNN``."""

    count: int
    region_m: tuple[float, float, float, float]
    diameter_min_m: float
    diameter_max_m: float
    height_ratio_min: float
    height_ratio_max: float
    shapes: tuple[RockShape, ...]
    min_gap_m: float
    clear_zones: tuple[tuple[float, float, float], ...]


@dataclass(frozen=True, slots=True)
class Patch:
    """A low-friction patch (sand): a rectangle or a circle with its own friction.

    ``slip_saturation`` (None: plain Coulomb friction) makes traction grow with wheel
    slip as in loose soil: a wheel's longitudinal friction is scaled by
    clip(slip ratio / slip_saturation, min, 1), so pulling hard means slipping.
    """

    name: str
    friction: float
    rect_m: tuple[float, float, float, float] | None
    circle_m: tuple[float, float, float] | None
    slip_saturation: float | None = None

    def contains(self, x_m: float, y_m: float) -> bool:
        """True when the ground point (x, y) lies in the patch."""
        if self.rect_m is not None:
            x0, y0, x1, y1 = self.rect_m
            return x0 <= x_m <= x1 and y0 <= y_m <= y1
        assert self.circle_m is not None
        cx, cy, r = self.circle_m
        return (x_m - cx) ** 2 + (y_m - cy) ** 2 <= r * r

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """Bounding box (x_min, y_min, x_max, y_max)."""
        if self.rect_m is not None:
            return self.rect_m
        assert self.circle_m is not None
        cx, cy, r = self.circle_m
        return (cx - r, cy - r, cx + r, cy + r)


# ------------------------------------------------------------------------- the mission

MissionCommand = PlannerCommand
"""A mission entry is a ``pilot.commands`` planner command spec (MOVE_TO, FOLLOW, …)."""


# -------------------------------------------------------------------------- the faults


class FaultKind(enum.Enum):
    """What a fault entry does (the electronics of ``vcan_sim`` apply them)."""

    DROP_FRAMES = "drop_frames"
    DELAY_FRAMES = "delay_frames"
    DUPLICATE_FRAMES = "duplicate_frames"
    CORRUPT_FRAMES = "corrupt_frames"
    DEAD_NODE = "dead_node"
    STUCK_ENCODER = "stuck_encoder"
    GYRO_BIAS_STEP = "gyro_bias_step"
    OVERHEAT = "overheat"
    JAMMED_STEERING = "jammed_steering"


FRAME_FAULTS = frozenset(
    {
        FaultKind.DROP_FRAMES,
        FaultKind.DELAY_FRAMES,
        FaultKind.DUPLICATE_FRAMES,
        FaultKind.CORRUPT_FRAMES,
    }
)


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One entry of the fault plan, active for ``start_s <= t < end_s`` of sim time.

    ``target`` is a CAN node of the DBC (``WD_LF`` … ``IMU``) or, for the frame faults, a
    node or a DBC message name. Only the parameters of the kind are meaningful:
    ``probability`` (frame faults: chance per frame, 1 = every frame), ``delay_s``
    (delay_frames), ``axis`` and ``step_rad_s`` (gyro_bias_step), ``extra_heat_w``
    (overheat: heat added to the winding).
    """

    kind: FaultKind
    target: str
    start_s: float
    end_s: float | None
    probability: float = 1.0
    delay_s: float | None = None
    axis: str | None = None
    step_rad_s: float | None = None
    extra_heat_w: float | None = None

    def active_at(self, time_s: float) -> bool:
        """True when the fault acts at sim time ``time_s``."""
        return self.start_s <= time_s and (self.end_s is None or time_s < self.end_s)


# ------------------------------------------------------------------------ the scenario


@dataclass(frozen=True, slots=True)
class StereoSpec:
    """Stereo frames: taken every ``period_s`` of sim time when ``enabled``."""

    period_s: float
    enabled: bool


@dataclass(frozen=True, slots=True)
class Scenario:
    """One simulated run's world, start, mission and faults (see ``docs/scenarios.md``)."""

    name: str
    description: str
    source: str
    seed: int
    time_limit_s: float
    start: StartPose
    terrain: TerrainSpec
    rocks: tuple[Rock, ...]
    rock_field: RockField | None
    patches: tuple[Patch, ...]
    mission: tuple[MissionCommand, ...]
    stereo: StereoSpec
    faults: tuple[FaultSpec, ...] = field(default_factory=tuple)

    def rock(self, name: str) -> Rock:
        """The rock called ``name``; KeyError when there is none."""
        for rock in self.rocks:
            if rock.name == name:
                return rock
        raise KeyError(name)


# ----------------------------------------------------------------------------- loading


def scenario_dir() -> Path:
    """The folder of the shipped scenarios (package data)."""
    return Path(str(resources.files("vcan_sim.scenarios")))


def available_scenarios() -> list[str]:
    """Names of the shipped scenarios, sorted."""
    return sorted(p.stem for p in scenario_dir().glob(f"*{SCENARIO_SUFFIX}"))


def load_scenario(name_or_path: str | Path, *, seed: int | None = None) -> Scenario:
    """A shipped scenario by name (``"fig13"``) or any scenario file by path, built with
    ``seed`` instead of the file's own when given."""
    text_arg = str(name_or_path)
    looks_like_path = (
        isinstance(name_or_path, Path) or text_arg.endswith(SCENARIO_SUFFIX) or "/" in text_arg
    )
    if looks_like_path:
        path = Path(name_or_path)
    else:
        path = scenario_dir() / f"{text_arg}{SCENARIO_SUFFIX}"
        if not path.is_file():
            known = ", ".join(available_scenarios())
            raise ScenarioError(f"no shipped scenario called {text_arg!r} (known: {known})")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    source = path.name if seed is None else f"{path.name} (seed {seed})"
    return parse_scenario(
        text, source=source, base_dir=path.parent, default_name=path.stem, seed=seed
    )


def parse_scenario(
    text: str,
    *,
    source: str = "<string>",
    base_dir: Path | None = None,
    default_name: str = "unnamed",
    seed: int | None = None,
) -> Scenario:
    """Parse and validate scenario TOML ``text``; ``source`` names it in errors.

    ``base_dir`` resolves relative paths (a heightfield file); default: the current
    directory. ``seed`` replaces the file's ``seed`` (the rock field is drawn from it).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from exc
    except RecursionError as exc:  # tomllib recurses once per level of nesting
        raise ScenarioError(f"{source}: values are nested too deeply") from exc
    except ValueError as exc:  # e.g. an integer of more than 4,300 digits
        raise ScenarioError(f"{source}: a value cannot be read: {exc}") from exc
    root = _Table(data, path="", source=source)
    return _build(root, base_dir=base_dir or Path.cwd(), default_name=default_name, seed=seed)


# ------------------------------------------------------------------- the key reader

_MISSING = object()
Number = float | int


class _Table:
    """A TOML table being read: typed accessors that name the key in every error.

    Every key read is remembered; ``finish()`` rejects the keys nobody asked for.
    """

    def __init__(self, data: Mapping[str, object], *, path: str, source: str) -> None:
        self._data = data
        self._path = path
        self._source = source
        self._seen: set[str] = set()

    def key_path(self, key: str) -> str:
        return f"{self._path}.{key}" if self._path else key

    def fail(self, key: str, message: str) -> NoReturn:
        raise ScenarioError(f"{self._source}: {self.key_path(key)}: {message}")

    def fail_table(self, message: str) -> NoReturn:
        where = self._path or "top level"
        raise ScenarioError(f"{self._source}: {where}: {message}")

    def has(self, key: str) -> bool:
        return key in self._data

    def _get(self, key: str, default: object) -> object:
        self._seen.add(key)
        if key in self._data:
            return self._data[key]
        if default is _MISSING:
            self.fail(key, "missing (required)")
        return default

    def number(
        self,
        key: str,
        default: float | object | None = _MISSING,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
    ) -> float:
        value = self._get(key, default)
        return self._check_number(key, value, minimum=minimum, maximum=maximum, positive=positive)

    def optional_number(
        self, key: str, *, minimum: float | None = None, positive: bool = False
    ) -> float | None:
        value = self._get(key, None)
        if value is None:
            return None
        return self._check_number(key, value, minimum=minimum, maximum=None, positive=positive)

    def _check_number(
        self,
        key: str,
        value: object,
        *,
        minimum: float | None,
        maximum: float | None,
        positive: bool,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, f"expected a number, got {_describe(value)}")
        if not _fits_float(value):
            self.fail(key, "expected a finite number, got an integer too large for a float")
        number = float(value)
        if not math.isfinite(number):
            self.fail(key, f"expected a finite number, got {number}")
        if positive and number <= 0.0:
            self.fail(key, f"must be > 0, got {number:g}")
        if minimum is not None and number < minimum:
            self.fail(key, f"must be >= {minimum:g}, got {number:g}")
        if maximum is not None and number > maximum:
            self.fail(key, f"must be <= {maximum:g}, got {number:g}")
        return number

    def integer(
        self,
        key: str,
        default: int | object = _MISSING,
        *,
        minimum: int = 0,
        maximum: int | None = None,
    ) -> int:
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"expected an integer, got {_describe(value)}")
        if value < minimum:
            self.fail(key, f"must be >= {minimum}, got {value}")
        if maximum is not None and value > maximum:
            self.fail(key, f"must be <= {maximum}, got {value}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        value = self._get(key, default)
        if not isinstance(value, bool):
            self.fail(key, f"expected true or false, got {_describe(value)}")
        return value

    def string(
        self, key: str, default: str | object = _MISSING, *, choices: Sequence[str] = ()
    ) -> str:
        value = self._get(key, default)
        if not isinstance(value, str):
            self.fail(key, f"expected a string, got {_describe(value)}")
        if choices and value not in choices:
            self.fail(key, f"must be one of {', '.join(choices)}; got {value!r}")
        return value

    def numbers(
        self, key: str, count: int, default: object = _MISSING, *, positive: bool = False
    ) -> tuple[float, ...]:
        value = self._get(key, default)
        if value is None:
            return ()
        if not isinstance(value, list):
            self.fail(key, f"expected a list of {count} numbers, got {_describe(value)}")
        if len(value) != count:
            self.fail(key, f"expected {count} numbers, got {len(value)}")
        out: list[float] = []
        for i, item in enumerate(value):
            if isinstance(item, bool) or not isinstance(item, int | float):
                self.fail(f"{key}[{i}]", f"expected a number, got {_describe(item)}")
            if not _fits_float(item) or not math.isfinite(float(item)):
                self.fail(f"{key}[{i}]", "expected a finite number")
            if positive and item <= 0:
                self.fail(f"{key}[{i}]", f"must be > 0, got {item:g}")
            out.append(float(item))
        return tuple(out)

    def strings(self, key: str, default: Sequence[str]) -> tuple[str, ...]:
        value = self._get(key, list(default))
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            self.fail(key, f"expected a list of strings, got {_describe(value)}")
        return tuple(str(v) for v in value)

    def table(self, key: str) -> _Table | None:
        value = self._get(key, None)
        if value is None:
            return None
        if not isinstance(value, dict):
            self.fail(key, f"expected a table ([{self.key_path(key)}]), got {_describe(value)}")
        return _Table(value, path=self.key_path(key), source=self._source)

    def tables(self, key: str) -> Iterator[_Table]:
        value = self._get(key, [])
        if isinstance(value, dict):
            self.fail(key, f"expected an array of tables ([[{self.key_path(key)}]]), got a table")
        if not isinstance(value, list):
            self.fail(key, f"expected an array of tables, got {_describe(value)}")
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                self.fail(f"{key}[{i}]", f"expected a table, got {_describe(item)}")
            yield _Table(item, path=f"{self.key_path(key)}[{i}]", source=self._source)

    def finish(self) -> None:
        unknown = sorted(set(self._data) - self._seen)
        if unknown:
            known = ", ".join(sorted(self._seen))
            name = unknown[0] if _BARE_KEY.fullmatch(unknown[0]) else repr(unknown[0])
            self.fail(name, f"unknown key (known here: {known})")


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
"""A key TOML writes bare; any other key is named quoted, so a message stays one line."""


def _fits_float(value: float) -> bool:
    """Whether ``value`` converts to a float (an integer beyond ~1.8e308 does not)."""
    try:
        float(value)
    except OverflowError:
        return False
    return True


def _describe(value: object) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a table"
    return f"{type(value).__name__} {value!r}"


# ------------------------------------------------------------------------ building

_EXTENT_MARGIN_M = 4.0


def _build(root: _Table, *, base_dir: Path, default_name: str, seed: int | None) -> Scenario:
    name = root.string("name", default_name)
    description = root.string("description", "")
    file_seed = root.integer("seed", 0)
    if seed is None:
        seed = file_seed
    time_limit_s = root.number("time_limit_s", 600.0, positive=True)
    start = _read_start(root)
    rocks = [_read_rock(t, index=i, seed=seed) for i, t in enumerate(root.tables("rocks"))]
    _check_unique_names(root, "rocks", [r.name for r in rocks])
    patches = [_read_patch(t, index=i) for i, t in enumerate(root.tables("patches"))]
    _check_unique_names(root, "patches", [p.name for p in patches])
    field_table = root.table("rock_field")
    rock_field = _read_rock_field(field_table) if field_table is not None else None
    if rock_field is not None and field_table is not None:
        try:
            rocks.extend(_expand_rock_field(rock_field, seed=seed, fixed=rocks, start=start))
        except ScenarioError as exc:  # name the file and the key, as every error does
            field_table.fail("count", str(exc).removeprefix("rock_field: "))
    mission = tuple(_read_command(t, rocks, seq=i) for i, t in enumerate(root.tables("mission")))
    stereo = _read_stereo(root.table("stereo"))
    faults = tuple(_read_fault(t) for t in root.tables("faults"))
    terrain = _read_terrain(
        root.table("terrain") or _Table({}, path="terrain", source=root._source),
        base_dir=base_dir,
        start=start,
        rocks=rocks,
        patches=patches,
        mission=mission,
    )
    root.finish()
    return Scenario(
        name=name,
        description=description,
        source=root._source,
        seed=seed,
        time_limit_s=time_limit_s,
        start=start,
        terrain=terrain,
        rocks=tuple(rocks),
        rock_field=rock_field,
        patches=tuple(patches),
        mission=mission,
        stereo=stereo,
        faults=faults,
    )


def _check_unique_names(root: _Table, key: str, names: Sequence[str]) -> None:
    seen: set[str] = set()
    for i, n in enumerate(names):
        if n in seen:
            root.fail(f"{key}[{i}].name", f"duplicate name {n!r}")
        seen.add(n)


def _read_start(root: _Table) -> StartPose:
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


def _read_heading(table: _Table, *, required: bool) -> float | None:
    """``heading_deg`` (CCW from world x) or ``direction`` (a ``pilot.commands.Cardinal``
    name: N is world +x, E is world −y); exactly one of them."""
    has_heading = table.has("heading_deg")
    has_direction = table.has("direction")
    if has_heading and has_direction:
        table.fail("direction", "give heading_deg or direction, not both")
    if has_direction:
        name = table.string("direction", choices=[c.name for c in Cardinal])
        return Cardinal[name].value
    if has_heading:
        return math.radians(table.number("heading_deg"))
    if required:
        table.fail("heading_deg", "missing (give heading_deg or direction)")
    return None


def _read_terrain(
    table: _Table | None,
    *,
    base_dir: Path,
    start: StartPose,
    rocks: Sequence[Rock],
    patches: Sequence[Patch],
    mission: Sequence[MissionCommand],
) -> TerrainSpec:
    if table is None:
        table = _Table({}, path="terrain", source="")
    cell_m = table.number("cell_m", 0.1, minimum=0.02, maximum=1.0)
    friction = table.number("friction", 0.9, positive=True, maximum=3.0)
    rough_table = table.table("roughness")
    roughness = None
    if rough_table is not None:
        roughness = Roughness(
            amplitude_m=rough_table.number("amplitude_m", positive=True, maximum=1.0),
            wavelength_m=rough_table.number("wavelength_m", positive=True),
            octaves=rough_table.integer("octaves", 3, minimum=1, maximum=MAX_OCTAVES),
        )
        rough_table.finish()
    slopes = tuple(_read_slope(t) for t in table.tables("slopes"))
    hf_table = table.table("heightfield")
    heightfield = _read_heightfield(hf_table, base_dir) if hf_table is not None else None
    extent = table.numbers("extent_m", 4, default=None)
    if extent:
        x0, y0, x1, y1 = extent
        if x1 <= x0 or y1 <= y0:
            table.fail("extent_m", "expected [x_min, y_min, x_max, y_max] with max > min")
        extent_m = (x0, y0, x1, y1)
    else:
        extent_m = _derived_extent(start, rocks, patches, mission, heightfield)
    x0, y0, x1, y1 = extent_m
    cells = ((x1 - x0) / cell_m + 1.0) * ((y1 - y0) / cell_m + 1.0)
    if not (x1 > x0 and y1 > y0 and cells <= MAX_TERRAIN_CELLS):
        table.fail(
            "extent_m",
            f"the terrain {extent_m} at cell_m {cell_m:g} is {cells:.3g} grid cells, the plant"
            f" builds at most {MAX_TERRAIN_CELLS:,} (a larger cell_m, a smaller extent_m,"
            " or start, rocks and mission closer together)",
        )
    table.finish()
    return TerrainSpec(
        extent_m=extent_m,
        cell_m=cell_m,
        friction=friction,
        roughness=roughness,
        slopes=slopes,
        heightfield=heightfield,
    )


def _derived_extent(
    start: StartPose,
    rocks: Sequence[Rock],
    patches: Sequence[Patch],
    mission: Sequence[MissionCommand],
    heightfield: HeightfieldFile | None,
) -> tuple[float, float, float, float]:
    xs = [start.x_m]
    ys = [start.y_m]
    for rock in rocks:
        xs.append(rock.x_m)
        ys.append(rock.y_m)
    for patch in patches:
        bx0, by0, bx1, by1 = patch.bounds_m
        xs += [bx0, bx1]
        ys += [by0, by1]
    for cmd in mission:
        if isinstance(cmd, MoveTo):
            xs.append(cmd.x_m)
            ys.append(cmd.y_m)
        elif isinstance(cmd, Border | Reach):
            xs.append(cmd.landmark.x_m)
            ys.append(cmd.landmark.y_m)
    if heightfield is not None:
        xs.append(heightfield.origin_x_m)
        ys.append(heightfield.origin_y_m)
    m = _EXTENT_MARGIN_M
    return (min(xs) - m, min(ys) - m, max(xs) + m, max(ys) + m)


def _read_slope(table: _Table) -> Slope:
    foot = table.numbers("foot_m", 2, default=[0.0, 0.0])
    heading = _read_heading(table, required=True)
    assert heading is not None
    length = table.optional_number("length_m", positive=True)
    slope = Slope(
        foot_x_m=foot[0],
        foot_y_m=foot[1],
        uphill_heading_rad=heading,
        angle_rad=math.radians(table.number("angle_deg", positive=True, maximum=60.0)),
        length_m=length,
        both_sides=table.boolean("both_sides", False),
    )
    if slope.both_sides and length is not None:
        table.fail("both_sides", "a slope with length_m has a foot and a top; drop both_sides")
    table.finish()
    return slope


def _read_heightfield(table: _Table, base_dir: Path) -> HeightfieldFile:
    rel = table.string("file")
    if "\x00" in rel:
        table.fail("file", f"a file name cannot hold a NUL character: {rel!r}")
    path = (base_dir / rel).resolve()
    if path.suffix not in (".npy", ".csv"):
        table.fail("file", f"expected a .npy or .csv file, got {rel!r}")
    if not path.is_file():
        table.fail("file", f"no such file: {path}")
    origin = table.numbers("origin_m", 2, default=[0.0, 0.0])
    hf = HeightfieldFile(
        path=path,
        cell_m=table.number("cell_m", positive=True),
        origin_x_m=origin[0],
        origin_y_m=origin[1],
    )
    table.finish()
    try:
        heights = load_heightfield_array(hf)
    except (OSError, ValueError, EOFError) as exc:  # np.load: EOFError for an empty file
        table.fail("file", f"cannot read heights: {exc}")
    if heights.ndim != 2 or min(heights.shape) < 2:
        table.fail("file", f"expected a 2-D array of at least 2 × 2, got shape {heights.shape}")
    if not np.all(np.isfinite(heights)):
        table.fail("file", "heights must all be finite numbers")
    return hf


def load_heightfield_array(hf: HeightfieldFile) -> np.ndarray:
    """The heights of ``hf`` as a float64 array (rows along +y, columns along +x)."""
    if hf.path.suffix == ".npy":
        return np.asarray(np.load(hf.path, allow_pickle=False), dtype=np.float64)
    return np.asarray(np.loadtxt(hf.path, delimiter=",", ndmin=2), dtype=np.float64)


def _read_rock(table: _Table, *, index: int, seed: int) -> Rock:
    shape = RockShape(table.string("shape", "boulder", choices=[s.value for s in RockShape]))
    rock = Rock(
        name=table.string("name", f"rock-{index}"),
        x_m=table.number("x_m"),
        y_m=table.number("y_m"),
        size_m=_size3(table),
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


def _size3(table: _Table) -> tuple[float, float, float]:
    size = table.numbers("size_m", 3, positive=True)
    return (size[0], size[1], size[2])


def _read_patch(table: _Table, *, index: int) -> Patch:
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
        slip_saturation=table.optional_number("slip_saturation", positive=True),
    )
    if patch.slip_saturation is not None and patch.slip_saturation > 1.0:
        table.fail("slip_saturation", f"must be <= 1, got {patch.slip_saturation:g}")
    table.finish()
    return patch


def _read_rock_field(table: _Table) -> RockField:
    x0, y0, x1, y1 = table.numbers("region_m", 4)
    if x1 <= x0 or y1 <= y0:
        table.fail("region_m", "expected [x_min, y_min, x_max, y_max] with max > min")
    if not (math.isfinite(x1 - x0) and math.isfinite(y1 - y0)):
        table.fail("region_m", "too large: its width or depth is not a finite number")
    dmin, dmax = table.numbers("diameter_m", 2, positive=True)
    if dmax < dmin:
        table.fail("diameter_m", "expected [min, max] with max >= min")
    hmin, hmax = table.numbers("height_ratio", 2, default=[0.4, 0.8], positive=True)
    if hmax < hmin:
        table.fail("height_ratio", "expected [min, max] with max >= min")
    names = table.strings("shapes", ["boulder", "ellipsoid"])
    shapes: list[RockShape] = []
    for i, name in enumerate(names):
        try:
            shapes.append(RockShape(name))
        except ValueError:
            table.fail(f"shapes[{i}]", f"must be one of box, ellipsoid, boulder; got {name!r}")
    if not shapes:
        table.fail("shapes", "needs at least one shape")
    zones: list[tuple[float, float, float]] = []
    for zone in table.tables("clear"):
        cx, cy = zone.numbers("center_m", 2)
        zones.append((cx, cy, zone.number("radius_m", positive=True)))
        zone.finish()
    rock_field = RockField(
        count=table.integer("count", minimum=1, maximum=MAX_FIELD_ROCKS),
        region_m=(x0, y0, x1, y1),
        diameter_min_m=dmin,
        diameter_max_m=dmax,
        height_ratio_min=hmin,
        height_ratio_max=hmax,
        shapes=tuple(shapes),
        min_gap_m=table.number("min_gap_m", 0.3, minimum=0.0),
        clear_zones=tuple(zones),
    )
    table.finish()
    return rock_field


def _expand_rock_field(
    spec: RockField, *, seed: int, fixed: Sequence[Rock], start: StartPose
) -> list[Rock]:
    """Place ``spec.count`` rocks at random, keeping gaps and clear zones (deterministic).

    A candidate that overlaps a rock (plus ``min_gap_m``), a clear zone or the start
    is drawn again, up to a bounded number of tries; fewer rocks than asked means the
    region is too crowded, which is an error rather than a silent shortfall.
    """
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = spec.region_m
    zones = [*spec.clear_zones, (start.x_m, start.y_m, 0.8)]
    placed: list[Rock] = list(fixed)
    out: list[Rock] = []
    tries = 0
    while len(out) < spec.count:
        tries += 1
        if tries > 200 * spec.count:
            raise ScenarioError(
                f"rock_field: could place only {len(out)} of {spec.count} rocks in "
                f"{spec.region_m} with min_gap_m {spec.min_gap_m:g}; lower count or gap"
            )
        diameter = float(rng.uniform(spec.diameter_min_m, spec.diameter_max_m))
        aspect = float(rng.uniform(0.7, 1.0))
        height = diameter * float(rng.uniform(spec.height_ratio_min, spec.height_ratio_max))
        x = float(rng.uniform(x0, x1))
        y = float(rng.uniform(y0, y1))
        yaw = float(rng.uniform(-math.pi, math.pi))
        shape = spec.shapes[int(rng.integers(len(spec.shapes)))]
        radius = diameter / 2.0
        if any(math.hypot(x - zx, y - zy) < zr + radius for zx, zy, zr in zones):
            continue
        if any(
            math.hypot(x - r.x_m, y - r.y_m) < r.radius_m + radius + spec.min_gap_m for r in placed
        ):
            continue
        rock = Rock(
            name=f"field-{len(out):03d}",
            x_m=x,
            y_m=y,
            size_m=(diameter, diameter * aspect, height),
            shape=shape,
            yaw_rad=yaw,
            seed=int(rng.integers(2**31)),
        )
        placed.append(rock)
        out.append(rock)
    return out


def _read_command(table: _Table, rocks: Sequence[Rock], *, seq: int) -> MissionCommand:
    """One ``[[mission]]`` entry as a ``pilot.commands`` spec (its own checks apply)."""
    kind = table.string("command", choices=("MOVE_TO", "FOLLOW", "BORDER", "REACH", "CLIMB"))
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
            heading = _read_heading(table, required=True)
            assert heading is not None
            distance = table.number("distance_m", positive=True)
            if kind == "FOLLOW":
                command = Follow(heading, distance, seq=seq)
            else:
                option("speed_fraction")
                command = Climb(heading, distance, seq=seq)
        else:
            name = table.string("landmark")
            rock = next((r for r in rocks if r.name == name), None)
            if rock is None:
                names = ", ".join(r.name for r in rocks if not r.name.startswith("field-"))
                table.fail("landmark", f"no rock called {name!r} (named rocks: {names or 'none'})")
            landmark = Landmark(rock.x_m, rock.y_m, rock.radius_m, name=rock.name)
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
        if isinstance(exc, ScenarioError):
            raise
        table.fail("command", f"{kind}: {exc}")
    table.finish()
    return command


def _read_stereo(table: _Table | None) -> StereoSpec:
    if table is None:
        return StereoSpec(period_s=2.0, enabled=True)
    spec = StereoSpec(
        period_s=table.number("period_s", 2.0, positive=True),
        enabled=table.boolean("enabled", True),
    )
    table.finish()
    return spec


# Per fault kind: which parameter keys it takes, with defaults (``_MISSING``: required).
_FAULT_PARAMS: dict[FaultKind, dict[str, object]] = {
    FaultKind.DROP_FRAMES: {"probability": 1.0},
    FaultKind.DELAY_FRAMES: {"delay_s": _MISSING, "probability": 1.0},
    FaultKind.DUPLICATE_FRAMES: {"probability": 1.0},
    FaultKind.CORRUPT_FRAMES: {"probability": 1.0},
    FaultKind.DEAD_NODE: {},
    FaultKind.STUCK_ENCODER: {},
    FaultKind.GYRO_BIAS_STEP: {"axis": "z", "step_rad_s": _MISSING},
    FaultKind.OVERHEAT: {"extra_heat_w": 10.0},
    FaultKind.JAMMED_STEERING: {},
}


def _read_fault(table: _Table) -> FaultSpec:
    kind = FaultKind(table.string("kind", choices=[k.value for k in FaultKind]))
    target = table.string("target")
    nodes, messages = _dbc_names()
    if kind in FRAME_FAULTS:
        allowed = sorted(nodes | messages)
        ok = target in nodes or target in messages
    else:
        prefix = {
            FaultKind.STUCK_ENCODER: "WD_",
            FaultKind.OVERHEAT: "WD_",
            FaultKind.JAMMED_STEERING: "SD_",
            FaultKind.GYRO_BIAS_STEP: "IMU",
        }.get(kind, "")
        allowed = sorted(n for n in nodes if n.startswith(prefix) and n != "PILOT")
        ok = target in allowed
    if not ok:
        table.fail(
            "target", f"{target!r} is not a target of {kind.value} (one of: {', '.join(allowed)})"
        )
    start_s = table.number("start_s", minimum=0.0)
    end_s = table.optional_number("end_s")
    if end_s is not None and end_s <= start_s:
        table.fail("end_s", f"must be after start_s ({start_s:g}), got {end_s:g}")
    params = _FAULT_PARAMS[kind]
    values: dict[str, float | str | None] = {}
    for key, default in params.items():
        if key == "axis":
            values[key] = table.string(key, default, choices=("x", "y", "z"))
        elif key == "probability":
            values[key] = table.number(key, default, minimum=0.0, maximum=1.0)
        elif key == "step_rad_s":
            values[key] = table.number(key, default)
        else:
            values[key] = table.number(key, default, positive=True)
    table.finish()
    probability = values.get("probability", 1.0)
    assert isinstance(probability, float)
    return FaultSpec(
        kind=kind,
        target=target,
        start_s=start_s,
        end_s=end_s,
        probability=probability,
        delay_s=_opt_float(values.get("delay_s")),
        axis=_opt_str(values.get("axis")),
        step_rad_s=_opt_float(values.get("step_rad_s")),
        extra_heat_w=_opt_float(values.get("extra_heat_w")),
    )


def _opt_float(value: float | str | None) -> float | None:
    return value if isinstance(value, float) else None


def _opt_str(value: float | str | None) -> str | None:
    return value if isinstance(value, str) else None


@cache
def _dbc_names() -> tuple[frozenset[str], frozenset[str]]:
    """Node names (``drivers.protocol``) and message names: those of ``dbc/rocky7.dbc`` and
    the CANopen frames of the CiA 402 drives (``RPDO1_WD_LF`` ...)."""
    messages = frozenset(m.name for m in Codec.load().messages) | frozenset(frame_names())
    return frozenset((*ALL_NODES, PILOT_NODE)), messages
