"""A scenario's ``[terrain]``: heights (roughness, slopes, a heightfield file), friction,
extent and grid, read from its table."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gateway.toml_schema import Table
from pilot.commands import Border, Cardinal, MoveTo, Reach
from vcan_sim.scenarios.model import (
    HeightfieldFile,
    MissionCommand,
    Patch,
    Rock,
    Roughness,
    Slope,
    StartPose,
    TerrainSpec,
    load_heightfield_array,
)

MAX_TERRAIN_CELLS = 4_000_000
"""Most grid cells of a terrain (the plant samples every layer onto the whole grid, in
memory: 200 × 200 m at 0.1 m); also refuses positions so far out that the extent's
margin vanishes in floating point."""
MAX_OCTAVES = 16
"""Most roughness octaves: the plant samples each onto the whole grid, and the 16th has
1/65,536 of the first one's amplitude (at most 1 m): 15 µm, below any grid's detail."""
EXTENT_MARGIN_M = 4.0


def read_heading(table: Table, *, required: bool) -> float | None:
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


def read_terrain(
    table: Table,
    *,
    base_dir: Path,
    start: StartPose,
    rocks: Sequence[Rock],
    patches: Sequence[Patch],
    mission: Sequence[MissionCommand],
    derive_extent: bool = True,
) -> TerrainSpec:
    """The ``[terrain]`` table (``docs/scenarios.md``); without ``extent_m`` the extent is
    derived from the start, the rocks, the patches and the mission (unless
    ``derive_extent`` is False: one of them could not be read)."""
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
        if not derive_extent:
            table.finish()
            table.give_up()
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
    m = EXTENT_MARGIN_M
    return (min(xs) - m, min(ys) - m, max(xs) + m, max(ys) + m)


def _read_slope(table: Table) -> Slope:
    foot = table.numbers("foot_m", 2, default=[0.0, 0.0])
    heading = read_heading(table, required=True)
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


def _read_heightfield(table: Table, base_dir: Path) -> HeightfieldFile:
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


__all__ = ["MAX_OCTAVES", "MAX_TERRAIN_CELLS", "read_heading", "read_terrain"]
