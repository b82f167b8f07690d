"""A picture of a recording at one instant, laid out as ``docs/foxglove-layout.json``.

Foxglove itself cannot run on the build machines (its web app is not reachable), so this
draws what its panels would show, from the MCAP file alone (read with the official
``mcap`` reader and the protobuf decoder, as any tool reads it): the scene from above
(rocks, the true and estimated paths, the rover's body at both poses, the elevation grid
and its 3×3 cells), the left camera, the event log, and the wheel-speed, steering,
gyro/tilt and FSM-state plots with a cursor at the instant.

    .venv/bin/python scripts/viz_snapshot.py out/fig13/run.mcap --at 32 --out docs/visualization.png

``--at`` is seconds from the start of the recording (sim time in a demo); without it, the
first backup manoeuvre's event, else the middle.
"""

from __future__ import annotations

import argparse
import bisect
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Ellipse, Polygon, Rectangle
from mcap.decoder import DecoderFactory
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

BODY_M = (0.60, 0.40)
WINDOW_M = 3.2
PLOT_BEFORE_S, PLOT_AFTER_S = 30.0, 15.0
"""The plots show this much before and after the instant (s)."""
LEVEL_NAMES = {1: "DEBUG", 2: "INFO", 3: "WARNING", 4: "ERROR", 5: "FATAL"}
LEVEL_COLOURS = {1: "#888888", 2: "#cfcfcf", 3: "#f2b134", 4: "#e8543f", 5: "#ff2d2d"}
WHEELS = ("LF", "LM", "LR", "RF", "RM", "RR")
DARK = "#1e1f24"
PANEL = "#26272d"
TEXT = "#d8d8d8"


class _Json(DecoderFactory):
    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Any:
        return json.loads if message_encoding == "json" else None


Series = dict[str, list[tuple[float, Any]]]
"""topic -> [(seconds from the start, decoded message)] in time order."""


def read(path: Path) -> tuple[Series, dict[str, str]]:
    series: Series = {}
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[ProtobufDecoderFactory(), _Json()])
        meta = next((m.metadata for m in reader.iter_metadata() if m.name == "morca"), {})
        summary = reader.get_summary()
        topics = [c.topic for c in summary.channels.values()] if summary else []
        start: int | None = None
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=[t for t in topics if not t.startswith("/can/")]  # not drawn here
        ):
            start = message.log_time if start is None else start
            series.setdefault(channel.topic, []).append(((message.log_time - start) / 1e9, decoded))
    return series, meta


def latest(series: Series, topic: str, t: float) -> Any:
    """The last message of ``topic`` at or before ``t`` (None if none)."""
    rows = series.get(topic, [])
    i = bisect.bisect_right([r[0] for r in rows], t)
    return rows[i - 1][1] if i else None


def yaw_of(q: Any) -> float:
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def body_outline(x: float, y: float, yaw: float) -> np.ndarray:
    half_l, half_w = BODY_M[0] / 2, BODY_M[1] / 2
    corners = np.array([[half_l, half_w], [half_l, -half_w], [-half_l, -half_w], [-half_l, half_w]])
    c, s = math.cos(yaw), math.sin(yaw)
    out: np.ndarray = corners @ np.array([[c, s], [-s, c]]) + [x, y]
    return out


def odom_to_world(series: Series) -> tuple[float, float, float]:
    static = series.get("/tf_static", [])
    for _t, message in static:
        for tf in message.transforms:
            if tf.child_frame_id == "odom":
                return tf.translation.x, tf.translation.y, yaw_of(tf.rotation)
    return 0.0, 0.0, 0.0


def to_world(frame: tuple[float, float, float], x: float, y: float) -> tuple[float, float]:
    ox, oy, oyaw = frame
    c, s = math.cos(oyaw), math.sin(oyaw)
    return ox + c * x - s * y, oy + s * x + c * y


def style(ax: Axes, title: str) -> None:
    ax.set_facecolor(PANEL)
    ax.set_title(title, color=TEXT, fontsize=9, loc="left")
    ax.tick_params(colors=TEXT, labelsize=7)
    for spine in ax.spines.values():
        spine.set_color("#44454d")


def scene(ax: Axes, series: Series, t: float) -> None:
    style(ax, "3D  (from above, world frame, following base_link)")
    frame = odom_to_world(series)
    truth = latest(series, "/pose/truth", t)
    estimate = latest(series, "/pose/estimate", t)
    centre = (truth.pose.position.x, truth.pose.position.y) if truth else (0.0, 0.0)
    rocks = latest(series, "/scene/rocks", math.inf)
    for entity in rocks.entities if rocks else []:
        for sphere in entity.spheres:
            p = sphere.pose.position
            ax.add_patch(
                Ellipse(
                    (p.x, p.y),
                    sphere.size.x,
                    sphere.size.y,
                    angle=math.degrees(yaw_of(sphere.pose.orientation)),
                    color="#8c6b52",
                )
            )
        for cube in entity.cubes:
            p = cube.pose.position
            outline = body_outline(p.x, p.y, yaw_of(cube.pose.orientation))
            scale = np.array([cube.size.x / BODY_M[0], cube.size.y / BODY_M[1]])
            outline = (outline - [p.x, p.y]) * scale + [p.x, p.y]
            ax.add_patch(Polygon(outline, color="#8c6b52"))
    for topic, colour, label in (
        ("/pose/truth", "#bbbbbb", "truth"),
        ("/pose/estimate", "#4e8cff", "estimate"),
    ):
        rows = [(s, m) for s, m in series.get(topic, []) if s <= t]
        xy = [(m.pose.position.x, m.pose.position.y) for _s, m in rows]
        if topic == "/pose/estimate":
            xy = [to_world(frame, x, y) for x, y in xy]
        if xy:
            ax.plot(*zip(*xy, strict=True), color=colour, lw=1.2, label=f"path ({label})")
    grid = latest(series, "/elevation/grid", t)
    if grid is not None and estimate is not None:
        heights = np.frombuffer(grid.data, "<f4").reshape(-1, grid.column_count)
        ex, ey = to_world(frame, estimate.pose.position.x, estimate.pose.position.y)
        eyaw = yaw_of(estimate.pose.orientation) + frame[2]
        gx, gy = grid.pose.position.x, grid.pose.position.y
        cell_y, cell_x = grid.cell_size.x, grid.cell_size.y
        c, s = math.cos(eyaw), math.sin(eyaw)
        cmap = plt.get_cmap("viridis")
        for r in range(heights.shape[0]):
            for col in range(heights.shape[1]):
                h = heights[r, col]
                if not math.isfinite(h):
                    continue
                bx, by = gx + (r + 0.5) * cell_x, gy - (col + 0.5) * cell_y
                wx, wy = ex + c * bx - s * by, ey + s * bx + c * by
                square = body_outline(wx, wy, eyaw)
                square = (square - [wx, wy]) * [cell_x / BODY_M[0], cell_y / BODY_M[1]]
                ax.add_patch(
                    Polygon(
                        np.add(square, (wx, wy)), color=cmap(min(1.0, max(0.0, h / 0.15))), lw=0
                    )
                )
        cells = latest(series, "/elevation/occupancy", t)
        for entity in cells.entities if cells else []:
            for cube, text in zip(entity.cubes, entity.texts, strict=True):
                bx, by = cube.pose.position.x, cube.pose.position.y
                wx, wy = ex + c * bx - s * by, ey + s * bx + c * by
                outline = body_outline(wx, wy, eyaw)
                outline = (outline - [wx, wy]) * [
                    cube.size.x / BODY_M[0],
                    cube.size.y / BODY_M[1],
                ] + [wx, wy]
                occupied = cube.color.r > cube.color.g
                ax.add_patch(
                    Polygon(
                        outline,
                        fill=False,
                        lw=1.4,
                        edgecolor="#ff4b3a" if occupied else "#4cd46a",
                    )
                )
                ax.text(wx, wy, text.text, color="white", fontsize=6, ha="center", va="center")
    for pose, colour in ((truth, "#dddddd"), (estimate, "#4e8cff")):
        if pose is None:
            continue
        x, y, yaw = pose.pose.position.x, pose.pose.position.y, yaw_of(pose.pose.orientation)
        if pose is estimate:
            x, y = to_world(frame, x, y)
            yaw += frame[2]
        ax.add_patch(Polygon(body_outline(x, y, yaw), fill=False, lw=1.5, edgecolor=colour))
        ax.arrow(x, y, 0.35 * math.cos(yaw), 0.35 * math.sin(yaw), color=colour, width=0.01)
    ax.add_patch(
        Rectangle(
            (centre[0] - WINDOW_M, centre[1] - WINDOW_M * 0.6),
            2 * WINDOW_M,
            1.2 * WINDOW_M,
            fill=False,
            lw=0,
        )
    )
    ax.set_xlim(centre[0] - WINDOW_M, centre[0] + WINDOW_M)
    ax.set_ylim(centre[1] - WINDOW_M * 0.6, centre[1] + WINDOW_M * 0.6)
    ax.set_aspect("equal")
    ax.grid(color="#3a3b42", lw=0.5)
    ax.legend(loc="lower left", fontsize=7, facecolor=PANEL, labelcolor=TEXT)


def camera(ax: Axes, series: Series, t: float) -> None:
    image = latest(series, "/camera/left/image", t)
    style(ax, "Image  /camera/left/image")
    ax.set_xticks([])
    ax.set_yticks([])
    if image is None:
        return
    pixels = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_GRAYSCALE)
    if pixels is not None:
        ax.imshow(pixels, cmap="gray", vmin=0, vmax=255)


def events(ax: Axes, series: Series, t: float) -> None:
    style(ax, "Log  /events")
    ax.set_xticks([])
    ax.set_yticks([])
    rows = [(s, m) for s, m in series.get("/events", []) if s <= t][-14:]
    for i, (s, log) in enumerate(rows):
        ax.text(
            0.01,
            0.95 - i * 0.068,
            f"{s:7.2f}  {LEVEL_NAMES.get(log.level, '?'):7} {log.name}: {log.message}"[:88],
            color=LEVEL_COLOURS.get(log.level, TEXT),
            fontsize=6.5,
            family="monospace",
            transform=ax.transAxes,
            va="top",
        )


def plot(
    ax: Axes, title: str, lines: Sequence[tuple[list[float], list[float], str]], t: float
) -> None:
    style(ax, title)
    for xs, ys, label in lines:
        ax.plot(xs, ys, lw=0.9, label=label)
    ax.axvline(t, color="#ff66cc", lw=1.0)
    ax.set_xlim(t - PLOT_BEFORE_S, t + PLOT_AFTER_S)
    ax.legend(fontsize=6, facecolor=PANEL, labelcolor=TEXT, ncol=2, loc="upper right")
    ax.grid(color="#3a3b42", lw=0.5)


def plots(axes: Sequence[Axes], series: Series, t: float) -> None:
    wheels = series.get("/telemetry/wheels", [])
    times = [s for s, _m in wheels]
    lines = [
        (times, [m["wheels"][i]["velocity_rad_s"] for _s, m in wheels], name)
        for i, name in enumerate(WHEELS)
    ]
    lines.append((times, [m["wheels"][0]["velocity_cmd_rad_s"] for _s, m in wheels], "LF cmd"))
    plot(axes[0], "Plot  wheel speeds (rad/s)", lines, t)
    plot(
        axes[1],
        "Plot  steering (rad)",
        [
            (times, [m["steering"][0]["angle_rad"] for _s, m in wheels], "LF"),
            (times, [m["steering"][1]["angle_rad"] for _s, m in wheels], "RF"),
        ],
        t,
    )
    imu = series.get("/telemetry/imu", [])
    itimes = [s for s, _m in imu]
    plot(
        axes[2],
        "Plot  gyro z (rad/s), roll, pitch (rad)",
        [
            (itimes, [m["rate_z_rad_s"] for _s, m in imu], "gyro z"),
            (itimes, [m["roll_rad"] for _s, m in imu], "roll"),
            (itimes, [m["pitch_rad"] for _s, m in imu], "pitch"),
        ],
        t,
    )
    ax = axes[3]
    style(ax, "State transitions  /telemetry/state.fsm_state")
    states = series.get("/telemetry/state", [])
    names = sorted({m["fsm_state"] for _s, m in states})
    palette = plt.get_cmap("tab10")
    start = None
    for s, m in [*states, (math.inf, {"fsm_state": None})]:
        if start is None or m["fsm_state"] != start[1]:
            if start is not None:
                end = s if math.isfinite(s) else states[-1][0]
                row = names.index(start[1])
                ax.barh(row, end - start[0], left=start[0], color=palette(row % 10), height=0.6)
            start = (s, m["fsm_state"])
    ax.set_yticks(range(len(names)), names)
    ax.axvline(t, color="#ff66cc", lw=1.0)
    ax.set_xlim(t - PLOT_BEFORE_S, t + PLOT_AFTER_S)


def default_instant(series: Series) -> float:
    for s, log in series.get("/events", []):
        if "backup" in log.message.lower() or "back" in log.name:
            return s + 1.0
    rows = series.get("/pose/truth", [])
    return rows[len(rows) // 2][0] if rows else 0.0


def render(path: Path, out: Path, at_s: float | None) -> float:
    series, meta = read(path)
    t = default_instant(series) if at_s is None else at_s
    fig = plt.figure(figsize=(16, 9), dpi=110, facecolor=DARK)
    grid = fig.add_gridspec(3, 4, height_ratios=[1.6, 1.4, 1.6], hspace=0.35, wspace=0.18)
    scene(fig.add_subplot(grid[0:2, 0:2]), series, t)
    camera(fig.add_subplot(grid[0, 2:4]), series, t)
    events(fig.add_subplot(grid[1, 2:4]), series, t)
    plots([fig.add_subplot(grid[2, i]) for i in range(4)], series, t)
    fig.suptitle(
        f"{path.name}: {meta.get('scenario', '?')} seed {meta.get('seed', '?')} at "
        f"{meta.get('speed_m_s', '?')} m/s, t = {t:.1f} s ({meta.get('time_base', '?')} time)"
        "  —  drawn from the recording by scripts/viz_snapshot.py in the layout of "
        "docs/foxglove-layout.json",
        color=TEXT,
        fontsize=10,
        x=0.01,
        ha="left",
    )
    fig.savefig(out, facecolor=DARK, bbox_inches="tight")
    plt.close(fig)
    return t


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("mcap", type=Path)
    parser.add_argument("--at", type=float, help="seconds from the start of the recording")
    parser.add_argument("--out", type=Path, default=Path("snapshot.png"))
    args = parser.parse_args()
    t = render(args.mcap, args.out, args.at)
    print(f"{args.out}: {args.mcap} at t = {t:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
