"""A scenario's ``[trap]``: rock walls that box a reactive pilot in, drawn from the seed.

Three kinds, each across the straight line from the start (0, 0) towards +x, with the
goal behind it (``docs/scenarios.md``):

- ``u``: a U open towards the rover (a cup that catches it), its back wall across the line;
- ``wall_gap``: a long wall across the line with one gap, off the line;
- ``corridor``: two walls along the line, closed at the far end (a dead end).

``kind = "any"`` draws the kind from the seed too. Every dimension left out is drawn from
the seed within the ranges below; a file that gives them all is a hand-written member.
Walls are rows of boulders ``ROCK_SPACING_M`` apart: too close for the rover to pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gateway.toml_schema import Table
from vcan_sim.scenarios.model import Rock, RockShape

KINDS = ("u", "wall_gap", "corridor")
ROCK_SPACING_M = 0.3
ROCK_SIZE_M = (0.32, 0.30, 0.28)
RANGES = {
    "distance_m": (3.0, 5.0),
    "width_m": (2.0, 3.5),
    "depth_m": (1.5, 2.5),
    "length_m": (8.0, 12.0),
    "gap_m": (1.3, 1.7),
    "gap_offset_m": (1.5, 3.5),
    "spacing_m": (1.3, 1.7),
    "offset_m": (-0.4, 0.4),
    "yaw_deg": (-15.0, 15.0),
}
"""What each dimension is drawn from (uniform), in m or degrees."""
LIMITS = {
    "distance_m": (0.5, 50.0),
    "width_m": (0.5, 50.0),
    "depth_m": (0.3, 50.0),
    "length_m": (0.5, 100.0),
    "gap_m": (0.0, 20.0),
    "gap_offset_m": (-50.0, 50.0),
    "spacing_m": (0.5, 20.0),
    "offset_m": (-50.0, 50.0),
    "yaw_deg": (-180.0, 180.0),
}
"""What a file may give for each dimension: a trap on a marsyard, a few hundred boulders."""


@dataclass(frozen=True, slots=True)
class TrapSpec:
    """The trap's kind and dimensions (drawn ones filled in), world frame.

    ``distance_m`` is how far ahead of the start its near side is, ``offset_m`` its
    sideways shift, ``yaw_deg`` its turn about its centre; ``width_m``/``depth_m`` (u),
    ``length_m``/``gap_m``/``gap_offset_m`` (wall_gap, the gap's centre off the line, to
    a side drawn from the seed), ``spacing_m``/``depth_m`` (corridor: its width, length).
    """

    kind: str
    values: dict[str, float]


def read_trap(table: Table, *, seed: int) -> TrapSpec:
    """The ``[trap]`` table, with what it leaves out drawn from ``seed``."""
    rng = np.random.default_rng([seed, 0x7A9])
    kind = table.string("kind", choices=[*KINDS, "any"])
    if kind == "any":
        kind = KINDS[int(rng.integers(len(KINDS)))]
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    values: dict[str, float] = {}
    for key, (low, high) in RANGES.items():
        drawn = float(rng.uniform(low, high))  # drawn even when given: the others stay put
        if key == "gap_offset_m":
            drawn *= side
        low_limit, high_limit = LIMITS[key]
        given = table.has(key)
        values[key] = table.number(key, minimum=low_limit, maximum=high_limit) if given else drawn
    table.finish()
    return TrapSpec(kind, values)


def trap_rocks(spec: TrapSpec, *, seed: int) -> list[Rock]:
    """The boulders of the trap's walls."""
    v = spec.values
    walls = _walls(spec.kind, v)
    near = v["distance_m"]
    span_x = max(max(x0, x1) for (x0, _, x1, _) in walls) - near
    cx, cy = near + span_x / 2.0, v["offset_m"]
    yaw = math.radians(v["yaw_deg"])
    rng = np.random.default_rng([seed, 0x7A9, 1])
    rocks: list[Rock] = []
    for x0, y0, x1, y1 in walls:
        length = math.hypot(x1 - x0, y1 - y0)
        count = max(1, round(length / ROCK_SPACING_M)) + 1
        for k in range(count):
            t = k / (count - 1) if count > 1 else 0.5
            x, y = x0 + t * (x1 - x0) - cx, y0 + t * (y1 - y0)
            wx = cx + x * math.cos(yaw) - y * math.sin(yaw)
            wy = cy + x * math.sin(yaw) + y * math.cos(yaw)
            rocks.append(
                Rock(
                    name=f"trap-{spec.kind}-{len(rocks):03d}",
                    x_m=wx,
                    y_m=wy,
                    size_m=ROCK_SIZE_M,
                    shape=RockShape.BOULDER,
                    yaw_rad=float(rng.uniform(-math.pi, math.pi)),
                    seed=int(rng.integers(2**31)),
                )
            )
    return rocks


def _walls(kind: str, v: dict[str, float]) -> list[tuple[float, float, float, float]]:
    """The wall segments (x0, y0, x1, y1) before the offset and the turn."""
    near = v["distance_m"]
    if kind == "u":
        half, far = v["width_m"] / 2.0, near + v["depth_m"]
        return [(near, half, far, half), (far, half, far, -half), (far, -half, near, -half)]
    if kind == "wall_gap":
        half, gap = v["length_m"] / 2.0, v["gap_m"] / 2.0
        centre = v["gap_offset_m"]
        return [(near, -half, near, centre - gap), (near, centre + gap, near, half)]
    half, far = v["spacing_m"] / 2.0, near + 2.0 * v["depth_m"]
    return [(near, half, far, half), (far, half, far, -half), (far, -half, near, -half)]


__all__ = ["KINDS", "RANGES", "TrapSpec", "read_trap", "trap_rocks"]
