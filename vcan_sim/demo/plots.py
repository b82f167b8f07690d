"""``trajectory.png``: the pictures of the paper's Figs. 11 and 13 from a demo run.

More: ``docs/demo.md`` (vcan_sim.demo.plots).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from vcan_sim.demo.footprints import RoverFootprint, rock_outline
from vcan_sim.demo.report import OBSTACLE_HEIGHT_M, Track, plural
from vcan_sim.plant.params import DEFAULT_PARAMS, GeometryParams
from vcan_sim.scenarios.model import Scenario

FloatArray = npt.NDArray[np.float64]
ZOOM_WHEN_RATIO = 3.0
"""Zoom when the whole path is this many times longer than the manoeuvre region."""
ZOOM_PAD_M = 0.5
ZOOM_CLUSTER_M = 6.0
ZOOM_AFTER_S = 15.0
STACK_WHEN_RATIO = 2.5
"""A ground this many times wider than tall: the whole traverse on top, the zoom below."""
MAX_PANEL_RATIO = 5.0
"""The widest the whole traverse is drawn (width / height): a longer ground is drawn with
its y axis stretched, and the title says by how much."""
ROCK_MARKER_BELOW = 0.004
"""Rocks smaller than this share of the panel's width get a marker, so they show."""
LABEL_OFFSETS_PT = (
    (4, 4), (4, -11), (-11, 4), (-11, -11), (8, -3), (-15, -3), (-3, 8), (-3, -15),
    (12, 10), (12, -17), (-19, 10), (-19, -17),
)  # fmt: skip
"""Where a manoeuvre's number goes, in turn, when the first places near it are taken."""
LABEL_NEAR = 0.04
"""Labels of manoeuvres closer than this share of the panel's width would overlap."""


def plot_trajectory(
    track: Track,
    scenario: Scenario,
    report: dict[str, Any],
    path: Path,
    *,
    goal_xy: tuple[float, float] | None,
    goal_tolerance_m: float | None,
    geometry: GeometryParams = DEFAULT_PARAMS.geometry,
) -> None:
    """Write the PNG of ``trajectory_figure`` to ``path`` (``geometry``: the rover's)."""
    trajectory_figure(
        track,
        scenario,
        report,
        goal_xy=goal_xy,
        goal_tolerance_m=goal_tolerance_m,
        geometry=geometry,
    ).savefig(path)


def trajectory_figure(
    track: Track,
    scenario: Scenario,
    report: dict[str, Any],
    *,
    goal_xy: tuple[float, float] | None,
    goal_tolerance_m: float | None,
    geometry: GeometryParams = DEFAULT_PARAMS.geometry,
) -> Figure:
    """The run's figure.

    One panel, or with manoeuvres that the whole traverse dwarfs two: the whole traverse
    and a zoom on them (side by side, or stacked for a long, narrow ground). The legend
    stands outside the panels; each manoeuvre is numbered in the zoom (or the one panel).
    """
    zoom = _zoom_box(track, report, scenario, geometry.bogie_pivot_x_m)
    x0, y0, x1, y1 = scenario.terrain.extent_m
    ratio = (x1 - x0) / max(y1 - y0, 1e-9)
    stacked = zoom is not None and ratio > STACK_WHEN_RATIO
    if zoom is None:
        fig = Figure(figsize=(8.5, 6.0), dpi=110, layout="constrained")
        axes = [fig.add_subplot(1, 1, 1)]
    elif stacked:
        fig = Figure(figsize=(12.0, 9.0), dpi=110, layout="constrained")
        grid = fig.add_gridspec(2, 1, height_ratios=(1, 2))
        axes = [fig.add_subplot(grid[0]), fig.add_subplot(grid[1])]
    else:
        fig = Figure(figsize=(15.0, 6.0), dpi=110, layout="constrained")
        axes = [fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)]
    for i, ax in enumerate(axes):
        if i == 1 and zoom is not None:
            zx0, zy0, zx1, zy1 = zoom
            ax.set_xlim(zx0, zx1)
            ax.set_ylim(zy0, zy1)
            ax.set_title("the manoeuvres (zoom)")
        _draw(
            ax,
            track,
            scenario,
            report,
            goal_xy=goal_xy,
            goal_tolerance_m=goal_tolerance_m,
            numbered=i == len(axes) - 1,
            geometry=geometry,
        )
        if i == 0 and zoom is not None:
            stretch = _stretch(ratio) if stacked else 1.0
            ax.set_aspect(stretch, adjustable="box")
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            note = f" (y stretched {stretch:.1f}×)" if stretch > 1.0 else ""
            ax.set_title(f"the whole traverse{note}")
        _mark_small_rocks(ax, scenario, width_m=(ax.get_xlim()[1] - ax.get_xlim()[0]))
    _legend_outside(fig, axes)
    fig.suptitle(_headline(report), fontsize="medium")
    return fig


def _stretch(ratio: float) -> float:
    """How much the y axis of a ground ``ratio`` times wider than tall is stretched."""
    return max(1.0, ratio / MAX_PANEL_RATIO)


def _headline(report: dict[str, Any]) -> str:
    goal = (
        "goal reached"
        if report.get("goal_reached")
        else f"goal NOT reached ({report.get('end_reason')})"
    )
    error = report["estimator_error_m"]
    return (
        f"{report['scenario']} (seed {report['seed']}) at {report['speed_m_s']:.2f} m/s: {goal}\n"
        f"{plural(report['collisions'], 'collision')}, {plural(report['stops'], 'stop')}, "
        f"{plural(report['avoidance_manoeuvres'], 'manoeuvre')} "
        f"({plural(report['backups'], 'backup')}), "
        f"{report['distance_m']:.1f} m driven, estimator error "
        + ("n/a" if error is None else f"{error:.2f} m")
    )


def _draw(
    ax: Axes,
    track: Track,
    scenario: Scenario,
    report: dict[str, Any],
    *,
    goal_xy: tuple[float, float] | None,
    goal_tolerance_m: float | None,
    numbered: bool,
    geometry: GeometryParams,
) -> None:
    ax.set_aspect("equal", adjustable="box")
    ax.grid(True, linewidth=0.3)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    x0, y0, x1, y1 = scenario.terrain.extent_m
    ax.add_patch(
        Rectangle(
            (x0, y0),
            x1 - x0,
            y1 - y0,
            fill=False,
            edgecolor="0.5",
            linestyle=":",
            label="ground edge",
        )
    )
    for rock in scenario.rocks:
        obstacle = rock.size_m[2] > OBSTACLE_HEIGHT_M
        ax.add_patch(
            Polygon(
                rock_outline(rock),
                closed=True,
                facecolor="0.35" if obstacle else "0.8",
                edgecolor="0.2",
                linewidth=0.5,
            )
        )
    footprint = RoverFootprint.of(geometry)
    if len(track):
        for i, colour in ((0, "tab:green"), (len(track) - 1, "tab:purple")):
            x_m, y_m = (float(v) for v in track.true_xy[i])
            corners = footprint.corners(x_m, y_m, float(track.true_yaw[i]))
            ax.add_patch(Polygon(corners, closed=True, fill=False, edgecolor=colour, linewidth=1))
        true_ref = _reference_points(track.true_xy, track.true_yaw, geometry.bogie_pivot_x_m)
        est_ref = _reference_points(track.est_xy, track.est_heading, geometry.bogie_pivot_x_m)
        ax.plot(*true_ref.T, color="black", linewidth=1.2, label="true path")
        ax.plot(*est_ref.T, color="tab:blue", linewidth=1.0, linestyle="--", label="estimated")
    if goal_xy is not None:
        ax.plot(*goal_xy, marker="*", markersize=12, color="tab:red", linestyle="", label="goal")
        if goal_tolerance_m:
            ax.add_patch(Circle(goal_xy, goal_tolerance_m, fill=False, edgecolor="tab:red"))
    labelled: list[tuple[float, float, tuple[int, int]]] = []
    near_m = LABEL_NEAR * (ax.get_xlim()[1] - ax.get_xlim()[0])
    for n, m in enumerate(report.get("manoeuvres", []), start=1):
        if not len(track):
            break
        x_m, y_m = _reference_at(track, m["time_s"], geometry.bogie_pivot_x_m)
        backup = m.get("action") == "backup"
        ax.plot(  # every marker labelled: the legend keeps one entry per kind
            x_m,
            y_m,
            marker="s" if backup else "^",
            color="tab:red" if backup else "tab:orange",
            markersize=6,
            linestyle="",
            label="back up" if backup else "two-turn manoeuvre",
        )
        if numbered:
            offset = _free_offset(x_m, y_m, labelled, near_m=near_m)
            labelled.append((x_m, y_m, offset))
            ax.annotate(str(n), (x_m, y_m), textcoords="offset points", xytext=offset, fontsize=7)
    for c in report.get("collision_list", []) if len(track) else []:
        x_m, y_m = _reference_at(track, c["start_s"], geometry.bogie_pivot_x_m)
        ax.plot(x_m, y_m, marker="X", color="red", markersize=10, linestyle="", label="collision")


def _reference_points(xy: FloatArray, heading: FloatArray, pivot_x_m: float) -> FloatArray:
    """The pilot's reference point (the point its controllers steer to the goal) for each
    body pose."""
    offset = pivot_x_m
    points: FloatArray = xy + offset * np.column_stack([np.cos(heading), np.sin(heading)])
    return points


def _reference_at(track: Track, time_s: float, pivot_x_m: float) -> tuple[float, float]:
    i = track.index_at(time_s)
    point = _reference_points(track.true_xy[i : i + 1], track.true_yaw[i : i + 1], pivot_x_m)[0]
    return float(point[0]), float(point[1])


def _free_offset(
    x_m: float, y_m: float, labelled: list[tuple[float, float, tuple[int, int]]], *, near_m: float
) -> tuple[int, int]:
    """The first offset in ``LABEL_OFFSETS_PT`` no nearby label already took."""
    taken = {offset for lx, ly, offset in labelled if math.hypot(lx - x_m, ly - y_m) < near_m}
    return next((o for o in LABEL_OFFSETS_PT if o not in taken), LABEL_OFFSETS_PT[0])


def _mark_small_rocks(ax: Axes, scenario: Scenario, *, width_m: float) -> None:
    """A marker on each rock too small to see at this panel's scale."""
    small = [r for r in scenario.rocks if 2.0 * r.radius_m < ROCK_MARKER_BELOW * width_m]
    if small:
        ax.scatter(
            [r.x_m for r in small],
            [r.y_m for r in small],
            s=14,
            color="0.35",
            marker="o",
            zorder=1,
            label="rock (marker, not to scale)",
        )


def _legend_outside(fig: Figure, axes: list[Axes]) -> None:
    """One legend for the figure, outside the panels, one entry per label."""
    seen: dict[str, Any] = {}
    for ax in axes:
        handles, labels = ax.get_legend_handles_labels()
        for handle, label in zip(handles, labels, strict=True):
            seen.setdefault(label, handle)
    fig.legend(
        list(seen.values()),
        list(seen.keys()),
        loc="outside lower center",
        ncols=min(len(seen), 4),
        fontsize="small",
    )


def _zoom_box(
    track: Track, report: dict[str, Any], scenario: Scenario, pivot_x_m: float
) -> tuple[float, float, float, float] | None:
    """The region of the first manoeuvres — those within ``ZOOM_CLUSTER_M`` of the first
    one — with the path from the start until ``ZOOM_AFTER_S`` after the last of them,
    and every rock it cuts drawn whole, when the whole traverse dwarfs it."""
    found = [m for m in report.get("manoeuvres", []) if "x_m" in m]
    if not found or not len(track):
        return None
    first = np.array([found[0]["x_m"], found[0]["y_m"]])
    near = [
        m for m in found if np.hypot(m["x_m"] - first[0], m["y_m"] - first[1]) <= ZOOM_CLUSTER_M
    ]
    until = track.index_at(near[-1]["time_s"] + ZOOM_AFTER_S)
    path = _reference_points(track.true_xy[: until + 1], track.true_yaw[: until + 1], pivot_x_m)
    x0, y0 = path.min(axis=0) - ZOOM_PAD_M
    x1, y1 = path.max(axis=0) + ZOOM_PAD_M
    span = max(x1 - x0, y1 - y0)
    extent = np.ptp(track.true_xy, axis=0).max()
    if extent < ZOOM_WHEN_RATIO * span:
        return None
    for rock in scenario.rocks:  # a rock the box cuts: the box grows to hold it whole
        outline = rock_outline(rock)
        (rx0, ry0), (rx1, ry1) = outline.min(axis=0), outline.max(axis=0)
        if rx0 < x1 and rx1 > x0 and ry0 < y1 and ry1 > y0:
            pad = 0.1 * ZOOM_PAD_M
            x0, y0 = min(x0, rx0 - pad), min(y0, ry0 - pad)
            x1, y1 = max(x1, rx1 + pad), max(y1, ry1 + pad)
    return float(x0), float(y0), float(x1), float(y1)


__all__ = ["plot_trajectory", "trajectory_figure"]
