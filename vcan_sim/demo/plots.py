"""``trajectory.png``: the pictures of the paper's Figs. 11 and 13 from a demo run.

More: ``docs/demo.md`` (vcan_sim.demo.plots).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from vcan_sim.demo.footprints import RoverFootprint, rock_outline
from vcan_sim.demo.report import OBSTACLE_HEIGHT_M, Track
from vcan_sim.plant.params import DEFAULT_PARAMS, GeometryParams
from vcan_sim.scenarios.model import Scenario

FloatArray = npt.NDArray[np.float64]
ZOOM_WHEN_RATIO = 3.0
"""Zoom when the whole path is this many times longer than the manoeuvre region."""
ZOOM_PAD_M = 0.5
ZOOM_CLUSTER_M = 6.0
ZOOM_AFTER_S = 15.0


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
    """Write the PNG (see the module docstring) to ``path`` (``geometry``: the rover's)."""
    zoom = _zoom_box(track, report, geometry.bogie_pivot_x_m)
    panels = 2 if zoom is not None else 1
    fig = Figure(figsize=(7.0 * panels, 6.0), dpi=110, layout="constrained")
    axes = [fig.add_subplot(1, panels, i + 1) for i in range(panels)]
    for i, ax in enumerate(axes):
        _draw(
            ax,
            track,
            scenario,
            report,
            goal_xy=goal_xy,
            goal_tolerance_m=goal_tolerance_m,
            geometry=geometry,
        )
        if i == 1 and zoom is not None:
            x0, y0, x1, y1 = zoom
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
            ax.set_title("the manoeuvres (zoom)")
        else:
            ax.set_title("the whole traverse" if panels == 2 else "")
    _dedupe_legend(axes[0])
    fig.suptitle(_headline(report), fontsize="medium")
    fig.savefig(path)


def _headline(report: dict[str, Any]) -> str:
    goal = (
        "goal reached"
        if report.get("goal_reached")
        else f"goal NOT reached ({report.get('end_reason')})"
    )
    error = report["estimator_error_m"]
    return (
        f"{report['scenario']} (seed {report['seed']}) at {report['speed_m_s']:.2f} m/s: {goal}\n"
        f"{report['collisions']} collisions, {report['stops']} stops, "
        f"{report['avoidance_manoeuvres']} manoeuvres ({report['backups']} backups), "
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
    for n, m in enumerate(report.get("manoeuvres", []), start=1):
        if not len(track):
            break
        x_m, y_m = _reference_at(track, m["time_s"], geometry.bogie_pivot_x_m)
        backup = m.get("action") == "backup"
        ax.plot(
            x_m,
            y_m,
            marker="s" if backup else "^",
            color="tab:red" if backup else "tab:orange",
            markersize=6,
            linestyle="",
            label=("back up" if backup else "two-turn manoeuvre") if n <= 2 else None,
        )
        ax.annotate(str(n), (x_m, y_m), textcoords="offset points", xytext=(4, 4), fontsize=7)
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


def _dedupe_legend(ax: Axes) -> None:
    handles, labels = ax.get_legend_handles_labels()
    seen: dict[str, Any] = {}
    for handle, label in zip(handles, labels, strict=True):
        seen.setdefault(label, handle)
    ax.legend(list(seen.values()), list(seen.keys()), loc="best", fontsize="small")


def _zoom_box(
    track: Track, report: dict[str, Any], pivot_x_m: float
) -> tuple[float, float, float, float] | None:
    """The region of the first manoeuvres — those within ``ZOOM_CLUSTER_M`` of the first
    one — with the path from the start until ``ZOOM_AFTER_S`` after the last of them,
    when the whole traverse dwarfs it."""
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
    return float(x0), float(y0), float(x1), float(y1)


__all__ = ["plot_trajectory"]
