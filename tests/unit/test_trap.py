"""Out of traps: the trap monitor, the choice of side, and the escape along the boundary
of the obstacle memory in the closed kinematic loop (``tests.support.pilot_loop``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pilot.avoidance.escape import BoundaryEscape, TrapRetrace, choose_side, is_narrow
from pilot.avoidance.params import TrapParams
from pilot.commands import MoveTo, MoveToCommand
from pilot.forward import Side
from pilot.monitors.trap import TrapMonitor
from pilot.types import Pose2D
from tests.support.pilot_loop import Rock, started


def _shuttle(monitor: TrapMonitor, *, gain_m_per_m: float, driven_m: float) -> list[str]:
    """Drive ``driven_m`` in 1 cm steps getting ``gain_m_per_m`` nearer a goal 10 m off."""
    kinds = []
    for k in range(int(driven_m / 0.01) + 1):
        odometer_m = k * 0.01
        x = gain_m_per_m * odometer_m
        out = monitor.update(
            k * 0.1,
            reference_xy=(x, 0.0),
            goal_xy=(10.0, 0.0),
            odometer_m=odometer_m,
            escaping=False,
        )
        kinds += [e.kind for e in out]
    return kinds


def test_driving_that_gets_hardly_nearer_the_goal_is_a_trap_once_per_window() -> None:
    monitor = TrapMonitor(TrapParams(window_m=8.0, min_progress_m=1.0))
    assert _shuttle(monitor, gain_m_per_m=0.1, driven_m=7.9) == []  # window not yet full
    monitor = TrapMonitor(TrapParams(window_m=8.0, min_progress_m=1.0))
    assert _shuttle(monitor, gain_m_per_m=0.1, driven_m=16.5) == ["trap.detected"] * 2
    assert monitor.telemetry()["detections"] == 2


def test_progress_toward_the_goal_is_no_trap() -> None:
    monitor = TrapMonitor()
    assert _shuttle(monitor, gain_m_per_m=0.2, driven_m=30.0) == []


def test_no_trap_near_the_goal_nor_while_escaping_nor_disabled() -> None:
    near = TrapMonitor(TrapParams(near_goal_m=11.0))  # the whole shuttle is "near"
    assert _shuttle(near, gain_m_per_m=0.0, driven_m=20.0) == []
    off = TrapMonitor(TrapParams(enabled=False))
    assert _shuttle(off, gain_m_per_m=0.0, driven_m=20.0) == []
    escaping = TrapMonitor()
    for k in range(3000):
        assert not escaping.update(
            k * 0.1,
            reference_xy=(0.0, 0.0),
            goal_xy=(10.0, 0.0),
            odometer_m=k * 0.01,
            escaping=True,
        )


def test_trap_params_refuse_what_cannot_work() -> None:
    with pytest.raises(ValueError, match="under window_m"):
        TrapParams(window_m=1.0, min_progress_m=2.0)
    with pytest.raises(ValueError, match="finite"):
        TrapParams(clearance_m=math.nan)


def test_the_escape_goes_round_the_nearer_end_of_what_was_seen() -> None:
    wall = np.array([[2.0, y] for y in np.arange(-3.0, 1.01, 0.05)])  # 1 m left, 3 m right
    pose = Pose2D(0.0, 0.0, 0.0)
    assert choose_side(wall, pose, (6.0, 0.0)) is Side.RIGHT  # round the left end
    assert choose_side(wall * [1.0, -1.0], pose, (6.0, 0.0)) is Side.LEFT
    assert choose_side(np.zeros((0, 2)), pose, (6.0, 0.0)) is Side.LEFT


def test_walls_along_both_sides_within_the_turning_room_are_a_narrow_passage() -> None:
    xs = np.arange(-0.3, 0.8, 0.05)
    pose = Pose2D(0.0, 0.0, 0.0)
    corridor = np.vstack([np.column_stack([xs, np.full_like(xs, y)]) for y in (0.6, -0.6)])
    kw = {"half_length_m": 0.32, "half_width_m": 0.21}
    assert is_narrow(corridor, pose, **kw)
    assert not is_narrow(corridor * [1.0, 1.5], pose, **kw)  # 0.9 m either side
    assert not is_narrow(corridor[: len(xs)], pose, **kw)  # one wall
    ahead = np.column_stack([np.full(21, 0.6), np.linspace(-1.0, 1.0, 21)])
    assert not is_narrow(ahead, pose, **kw)  # a wall across the way
    assert not is_narrow(np.zeros((0, 2)), pose, **kw)


def _wall(x0: float, y0: float, x1: float, y1: float) -> list[Rock]:
    n = max(1, round(math.hypot(x1 - x0, y1 - y0) / 0.3)) + 1
    return [
        Rock(x0 + (x1 - x0) * k / (n - 1), y0 + (y1 - y0) * k / (n - 1), 0.15) for k in range(n)
    ]


def test_a_rover_boxed_in_a_u_detects_it_escapes_along_the_boundary_and_reaches_the_goal() -> None:
    """A U of boulders 3 m × 2 m open toward the rover, the goal behind it: without the
    escape the rover shuttles inside until the time limit."""
    loop = started([MoveTo(8.0, 0.0)], cruise_speed_m_s=0.2)
    loop.rocks = (
        _wall(2.0, 1.5, 4.0, 1.5) + _wall(4.0, 1.5, 4.0, -1.5) + _wall(4.0, -1.5, 2.0, -1.5)
    )
    loop.run_until(lambda o: any(e.kind == "trap.detected" for e in o.events), max_s=120)
    queue = list(loop.pilot.mission_queue)
    assert [type(c) for c in queue if isinstance(c, BoundaryEscape | TrapRetrace)] in (
        [BoundaryEscape],
        [TrapRetrace, BoundaryEscape],  # backed out first: the U is narrow where it stands
    )
    assert isinstance(queue[-1], MoveToCommand)
    loop.run_until(lambda o: any(e.kind == "mission.complete" for e in o.events), max_s=400)
    escapes = [
        e for e in loop.events("command.done") if str(e.data["command"]).startswith("ESCAPE")
    ]
    assert escapes, "the escape ended"
    assert loop.min_clearance_m > 0.0, "the rover touched a boulder"
    assert math.hypot(loop.rover.pose.x_m - 8.0, loop.rover.pose.y_m) < 0.5
