"""``trajectory.png`` read at a glance: a complete legend outside the panels, whole rocks
in the zoom, numbers that do not overlap, a stretched whole traverse that says so, and
correct plurals (issue 15). The figure is built from a synthetic run on fig13's ground."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from vcan_sim.demo.footprints import rock_outline
from vcan_sim.demo.plots import LABEL_OFFSETS_PT, _zoom_box, trajectory_figure
from vcan_sim.demo.report import Track, plural
from vcan_sim.plant.params import DEFAULT_PARAMS
from vcan_sim.scenarios.reader import load_scenario

FIG13 = load_scenario("fig13")
PIVOT_X_M = DEFAULT_PARAMS.geometry.bogie_pivot_x_m


def straight_run(seconds: int = 1000) -> Track:
    """Along +x at 0.1 m/s from the start, past fig13's rocks (which it ignores)."""
    t = np.arange(seconds, dtype=np.float64)
    xy = np.column_stack([0.1 * t, np.zeros_like(t)])
    return Track(
        cycle=np.arange(seconds),
        time_s=t,
        true_xy=xy,
        true_yaw=np.zeros_like(t),
        est_xy=xy.copy(),
        est_heading=np.zeros_like(t),
        odometer_m=0.1 * t,
        activity=[None] * seconds,
    )


def report_with(manoeuvres: list[dict[str, Any]]) -> dict[str, Any]:
    backups = sum(m["action"] == "backup" for m in manoeuvres)
    return {
        "scenario": "fig13",
        "seed": 13,
        "speed_m_s": 0.1,
        "goal_reached": True,
        "estimator_error_m": 0.5,
        "collisions": 1,
        "stops": 1,
        "avoidance_manoeuvres": len(manoeuvres),
        "backups": backups,
        "distance_m": 99.9,
        "manoeuvres": manoeuvres,
        "collision_list": [],
    }


MANOEUVRES = [  # two backups first, then a two-turn manoeuvre, all close together
    {"action": "backup", "time_s": 30.0, "x_m": 3.0, "y_m": 0.0},
    {"action": "backup", "time_s": 31.0, "x_m": 3.1, "y_m": 0.0},
    {"action": "two_turn", "time_s": 32.0, "x_m": 3.2, "y_m": 0.0},
]


def figure() -> Any:
    return trajectory_figure(
        straight_run(), FIG13, report_with(MANOEUVRES), goal_xy=(100.0, 0.0), goal_tolerance_m=0.5
    )


def test_the_legend_is_complete_and_outside_the_panels() -> None:
    fig = figure()
    (legend,) = fig.legends  # one, for the figure, not inside a panel
    labels = [t.get_text() for t in legend.get_texts()]
    assert "two-turn manoeuvre" in labels  # though the first two were backups
    assert "back up" in labels
    assert len(labels) == len(set(labels))
    assert all(ax.get_legend() is None for ax in fig.axes)


def test_the_whole_traverse_is_stretched_and_says_so_and_the_zoom_numbers_part() -> None:
    whole, zoom = figure().axes
    assert whole.get_title() == "the whole traverse (y stretched 1.8×)"
    assert zoom.get_title() == "the manoeuvres (zoom)"
    offsets = [text.xyann for text in zoom.texts]
    assert [text.get_text() for text in zoom.texts] == ["1", "2", "3"]
    assert len(set(offsets)) == 3  # three manoeuvres within a label's size: three places
    assert set(offsets) <= set(LABEL_OFFSETS_PT)
    assert not whole.texts  # numbers only where there is room for them


def test_the_zoom_frames_every_rock_it_cuts_whole() -> None:
    box = _zoom_box(straight_run(), report_with(MANOEUVRES), FIG13, PIVOT_X_M)
    assert box is not None
    x0, y0, x1, y1 = box
    for rock in FIG13.rocks:
        outline = rock_outline(rock)
        (rx0, ry0), (rx1, ry1) = outline.min(axis=0), outline.max(axis=0)
        if rx0 < x1 and rx1 > x0 and ry0 < y1 and ry1 > y0:  # in view at all: whole
            whole = x0 <= rx0 and rx1 <= x1 and y0 <= ry0 and ry1 <= y1
            assert whole, rock.name


@pytest.mark.parametrize(("count", "text"), [(0, "0 backups"), (1, "1 backup"), (2, "2 backups")])
def test_plurals(count: int, text: str) -> None:
    assert plural(count, "backup") == text


def test_the_headline_counts_in_words() -> None:
    headline = figure().get_suptitle()
    assert "1 collision, 1 stop, 3 manoeuvres (2 backups)" in headline
