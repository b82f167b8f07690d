"""What ``morca demo`` refuses before it starts a run: a scenario it could only drive to
its time limit or to a tilt stop (no mission, a goal inside a rock, a start on a slope
beyond the pilot's tilt limit). Each problem is one line naming the scenario.

More: ``docs/demo.md`` (vcan_sim.demo.preflight).
"""

from __future__ import annotations

import math

from pilot.commands import MoveTo
from pilot.geometry import ROCKY7
from pilot.params import PilotParams
from vcan_sim.plant.heights import build_height_grid
from vcan_sim.scenarios.model import Rock, RockShape, Scenario


def scenario_problem(scenario: Scenario) -> str | None:
    """Why the demo cannot fly ``scenario``, or None."""
    where = scenario.source
    if not scenario.mission:
        return f"{where}: no [[mission]] entry: the rover would have nowhere to go"
    for index, command in enumerate(scenario.mission):
        if not isinstance(command, MoveTo):
            continue
        rock = next((r for r in scenario.rocks if inside(r, command.x_m, command.y_m)), None)
        if rock is not None:
            return (
                f"{where}: mission[{index}] goal ({command.x_m:g}, {command.y_m:g}) m is "
                f"inside rock {rock.name!r}"
            )
    tilt_rad = start_slope_rad(scenario)
    limit_rad = PilotParams().tilt_limit_rad
    if tilt_rad > limit_rad:
        return (
            f"{where}: the start is on a {math.degrees(tilt_rad):.1f}° slope, beyond the "
            f"rover's tilt limit of {math.degrees(limit_rad):.0f}°"
        )
    return None


def inside(rock: Rock, x_m: float, y_m: float) -> bool:
    """True when the ground point (x, y) lies in the rock's footprint."""
    dx, dy = x_m - rock.x_m, y_m - rock.y_m
    c, s = math.cos(rock.yaw_rad), math.sin(rock.yaw_rad)
    along, across = c * dx + s * dy, -s * dx + c * dy  # in the rock's own frame
    half_length, half_width = rock.size_m[0] / 2.0, rock.size_m[1] / 2.0
    if rock.shape is RockShape.BOX:
        return abs(along) <= half_length and abs(across) <= half_width
    return (along / half_length) ** 2 + (across / half_width) ** 2 <= 1.0


def start_slope_rad(scenario: Scenario) -> float:
    """The ground's slope under the start, over the rover's half track either way."""
    if scenario.terrain.is_flat:
        return 0.0
    grid = build_height_grid(scenario.terrain, seed=scenario.seed)
    x, y, d = scenario.start.x_m, scenario.start.y_m, ROCKY7.track_m / 2.0
    gx = (grid.height_at(x + d, y) - grid.height_at(x - d, y)) / (2.0 * d)
    gy = (grid.height_at(x, y + d) - grid.height_at(x, y - d)) / (2.0 * d)
    return math.atan(math.hypot(gx, gy))
