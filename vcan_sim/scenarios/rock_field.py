"""A scenario's ``[rock_field]``: read from its table, and drawn into rocks from the seed."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gateway.toml_schema import Table
from vcan_sim.scenarios.model import Rock, RockField, RockShape, StartPose

MAX_FIELD_ROCKS = 500
"""Most rocks a ``rock_field`` may ask for: placement tries up to 200 candidates a rock,
each checked against every rock placed, so the time grows with the square of the count."""
PLACEMENT_TRIES = 200
START_CLEARANCE_M = 0.8


def read_rock_field(table: Table) -> RockField:
    """The field's parameters (``docs/scenarios.md``)."""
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
        power_exponent=table.optional_number("power_exponent", positive=True),
    )
    table.finish()
    return rock_field


def expand_rock_field(
    spec: RockField, *, seed: int, fixed: Sequence[Rock], start: StartPose, table: Table
) -> list[Rock]:
    """Place ``spec.count`` rocks at random, keeping gaps and clear zones (deterministic).

    A candidate that overlaps a rock (plus ``min_gap_m``), a clear zone or the start is
    drawn again, up to ``PLACEMENT_TRIES`` a rock; fewer rocks than asked means the region
    is too crowded, a problem of ``table``'s ``count`` rather than a silent shortfall.
    """
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = spec.region_m
    zones = [*spec.clear_zones, (start.x_m, start.y_m, START_CLEARANCE_M)]
    placed: list[Rock] = list(fixed)
    out: list[Rock] = []
    tries = 0
    while len(out) < spec.count:
        tries += 1
        if tries > PLACEMENT_TRIES * spec.count:
            table.fail(
                "count",
                f"could place only {len(out)} of {spec.count} rocks in {spec.region_m} with "
                f"min_gap_m {spec.min_gap_m:g}; lower count or gap",
            )
        if spec.power_exponent is None:
            diameter = float(rng.uniform(spec.diameter_min_m, spec.diameter_max_m))
        else:
            diameter = _power_law(float(rng.uniform()), spec)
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


def _power_law(u: float, spec: RockField) -> float:
    """The diameter at quantile ``u`` of the truncated power law (inverse CDF)."""
    k = spec.power_exponent
    assert k is not None
    low, high = spec.diameter_min_m**-k, spec.diameter_max_m**-k
    return float((low - u * (low - high)) ** (-1.0 / k))


__all__ = ["MAX_FIELD_ROCKS", "expand_rock_field", "read_rock_field"]
