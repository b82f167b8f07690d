"""Foxglove messages from Morca's documented ones: pure functions, no I/O.

Inputs are the JSON objects of ``docs/telemetry.md`` (already parsed), the plant's
``sim/truth`` object and decoded stereo frames; times are nanoseconds on the view's time
base (``gateway.viz.view``). Frames are those of ``gateway.viz.frames``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from foxglove.messages import (
    CameraCalibration,
    Color,
    CompressedImage,
    CubePrimitive,
    FrameTransform,
    Grid,
    Log,
    LogLevel,
    PackedElementField,
    PackedElementFieldNumericType,
    Pose,
    PoseInFrame,
    PosesInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector2,
    Vector3,
)

from gateway.viz.frames import (
    BASE_LINK,
    CAMERA_LEFT,
    CAMERA_LEFT_OPTICAL,
    ODOM,
    OPTICAL_IN_CAMERA,
    TRUTH_LINK,
    WORLD,
    quaternion_rpy,
)
from gateway.viz.frames import Quaternion as FrameQuaternion
from pilot.elevation import CELL_LABELS
from pilot.stereo_frame import StereoFrame

JsonObject = Mapping[str, Any]
JPEG_QUALITY = 75
"""Left images are stored as JPEG at this quality (a 320 × 240 view of textured ground
~20 kB: two fifths of fig13's file at the stereo rate)."""

_LOG_LEVELS = {
    0: LogLevel.Fatal,  # EMERGENCY
    1: LogLevel.Fatal,  # ALERT
    2: LogLevel.Fatal,  # CRITICAL
    3: LogLevel.Error,
    4: LogLevel.Warning,
    5: LogLevel.Info,  # NOTICE
    6: LogLevel.Info,
    7: LogLevel.Debug,
}
"""MAV_SEVERITY (``pilot.types.Severity``) to Foxglove's log levels."""

OCCUPIED = Color(r=0.90, g=0.15, b=0.10, a=0.55)
FREE = Color(r=0.15, g=0.75, b=0.25, a=0.25)
LABEL = Color(r=1.0, g=1.0, b=1.0, a=1.0)


def timestamp(stamp_ns: int) -> Timestamp:
    """A Foxglove time stamp (negative times clamp to 0)."""
    stamp_ns = max(0, stamp_ns)
    return Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)


@dataclass(frozen=True, slots=True)
class Placement:
    """A position (m) and rotation (x, y, z, w) in some frame (Foxglove's messages are
    write-only, so the view keeps its own)."""

    x_m: float
    y_m: float
    z_m: float
    rotation: FrameQuaternion

    def pose(self) -> Pose:
        return Pose(position=self.translation(), orientation=self.quaternion())

    def translation(self) -> Vector3:
        return Vector3(x=self.x_m, y=self.y_m, z=self.z_m)

    def quaternion(self) -> Quaternion:
        x, y, z, w = self.rotation
        return Quaternion(x=x, y=y, z=z, w=w)


def placement(
    x_m: float,
    y_m: float,
    z_m: float = 0.0,
    *,
    roll_rad: float = 0.0,
    pitch_rad: float = 0.0,
    yaw_rad: float = 0.0,
) -> Placement:
    return Placement(x_m, y_m, z_m, quaternion_rpy(roll_rad, pitch_rad, yaw_rad))


def pose(
    x_m: float,
    y_m: float,
    z_m: float = 0.0,
    *,
    roll_rad: float = 0.0,
    pitch_rad: float = 0.0,
    yaw_rad: float = 0.0,
) -> Pose:
    body = placement(x_m, y_m, z_m, roll_rad=roll_rad, pitch_rad=pitch_rad, yaw_rad=yaw_rad)
    return body.pose()


def transform(parent: str, child: str, body: Placement, stamp_ns: int) -> FrameTransform:
    """``child`` placed at ``body`` in ``parent``."""
    return FrameTransform(
        timestamp=timestamp(stamp_ns),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=body.translation(),
        rotation=body.quaternion(),
    )


def estimate_pose(message: JsonObject) -> Placement:
    """The body in ``odom`` from a ``telemetry/pose`` message."""
    return placement(
        float(message["x_m"]),
        float(message["y_m"]),
        roll_rad=float(message["roll_rad"]),
        pitch_rad=float(message["pitch_rad"]),
        yaw_rad=float(message["heading_rad"]),
    )


def truth_pose(message: JsonObject) -> Placement:
    """The body in ``world`` from a ``sim/truth`` message."""
    return placement(
        float(message["x_m"]),
        float(message["y_m"]),
        float(message["z_m"]),
        roll_rad=float(message["roll_rad"]),
        pitch_rad=float(message["pitch_rad"]),
        yaw_rad=float(message["yaw_rad"]),
    )


def pose_in(frame: str, body: Placement, stamp_ns: int) -> PoseInFrame:
    return PoseInFrame(timestamp=timestamp(stamp_ns), frame_id=frame, pose=body.pose())


def estimate_transform(body: Placement, stamp_ns: int) -> FrameTransform:
    return transform(ODOM, BASE_LINK, body, stamp_ns)


def truth_transform(body: Placement, stamp_ns: int) -> FrameTransform:
    return transform(WORLD, TRUTH_LINK, body, stamp_ns)


class Path:
    """The path so far in one frame: a point each ``step_m`` driven (and the first)."""

    def __init__(self, frame: str, *, step_m: float) -> None:
        self.frame = frame
        self.step_m = step_m
        self.points: list[Placement] = []

    def add(self, body: Placement) -> bool:
        """Add ``body`` if it is ``step_m`` from the last point; whether it was added."""
        if self.points:
            last = self.points[-1]
            if math.dist((body.x_m, body.y_m), (last.x_m, last.y_m)) < self.step_m:
                return False
        self.points.append(body)
        return True

    def message(self, stamp_ns: int) -> PosesInFrame:
        return PosesInFrame(
            timestamp=timestamp(stamp_ns),
            frame_id=self.frame,
            poses=[p.pose() for p in self.points],
        )


def event_log(message: JsonObject, stamp_ns: int) -> Log:
    """An ``events`` message as a log line at its severity; ``name`` is the event's kind."""
    severity = message.get("severity")
    level = _LOG_LEVELS.get(severity, LogLevel.Unknown) if isinstance(severity, int) else None
    data = message.get("data") or {}
    text = str(message.get("message", ""))
    if data:
        text += " " + json.dumps(data, separators=(",", ":"), sort_keys=True)
    return Log(
        timestamp=timestamp(stamp_ns),
        level=level or LogLevel.Unknown,
        message=text,
        name=str(message.get("kind", "")),
    )


def problem_log(text: str, stamp_ns: int, *, source: str) -> Log:
    """A payload the view could not use, said as an error line (nothing is dropped)."""
    return Log(timestamp=timestamp(stamp_ns), level=LogLevel.Error, message=text, name=source)


def elevation_grid(message: JsonObject, stamp_ns: int) -> Grid | None:
    """The fine height grid of a ``telemetry/elevation`` message in ``base_link``, one
    float32 ``height_m`` per cell (NaN: no stereo point); None without a grid."""
    grid = message.get("grid")
    if not isinstance(grid, Mapping):
        return None
    rows, columns = int(grid["rows"]), int(grid["columns"])
    heights = np.array(
        [math.nan if h is None else h for h in grid["height_m"]], dtype="<f4"
    ).reshape(rows, columns)
    # Foxglove's grid: cell (0, 0) at the pose, columns along the grid's x, rows along
    # its y. Ours: rows along body x (near to far), columns along body -y (left to
    # right): the grid frame is the body turned by -90° about z, at the near left corner.
    origin = pose(float(grid["near_x_m"]), float(grid["width_m"]) / 2.0, yaw_rad=-math.pi / 2)
    return Grid(
        timestamp=timestamp(stamp_ns),
        frame_id=BASE_LINK,
        pose=origin,
        column_count=columns,
        cell_size=Vector2(x=float(grid["cell_y_m"]), y=float(grid["cell_x_m"])),
        row_stride=4 * columns,
        cell_stride=4,
        fields=[
            PackedElementField(
                name="height_m", offset=0, type=PackedElementFieldNumericType.Float32
            )
        ],
        data=heights.tobytes(),
    )


def occupancy_scene(message: JsonObject, stamp_ns: int) -> SceneUpdate | None:
    """The 3×3 cells of a ``telemetry/elevation`` message as boxes in ``base_link``, red
    when occupied, green when free, labelled CL..FR with their counts."""
    grid = message.get("grid")
    occupancy = message.get("occupancy")
    if not isinstance(grid, Mapping) or not isinstance(occupancy, Mapping):
        return None
    counts = message.get("counts") or {}
    near_x_m = float(grid["near_x_m"])
    width_m = float(grid["width_m"])
    cell_x_m = float(grid["cell_x_m"]) * int(grid["rows"]) / 3.0
    cell_y_m = width_m / 3.0
    cubes = []
    texts = []
    for row, labels in enumerate(CELL_LABELS):
        for col, label in enumerate(labels):
            x = near_x_m + (row + 0.5) * cell_x_m
            y = width_m / 2.0 - (col + 0.5) * cell_y_m
            cubes.append(
                CubePrimitive(
                    pose=pose(x, y, 0.005),
                    size=Vector3(x=cell_x_m * 0.96, y=cell_y_m * 0.96, z=0.01),
                    color=OCCUPIED if occupancy.get(label) else FREE,
                )
            )
            texts.append(
                TextPrimitive(
                    pose=pose(x, y, 0.05),
                    billboard=True,
                    font_size=14.0,
                    scale_invariant=True,
                    color=LABEL,
                    text=f"{label} {counts.get(label, '?')}",
                )
            )
    entity = SceneEntity(
        timestamp=timestamp(stamp_ns),
        frame_id=BASE_LINK,
        id="occupancy",
        frame_locked=True,
        cubes=cubes,
        texts=texts,
    )
    return SceneUpdate(entities=[entity])


def left_image(frame: StereoFrame, stamp_ns: int) -> CompressedImage:
    """The left image of a stereo pair as JPEG, in the optical frame of the left camera."""
    ok, encoded = cv2.imencode(".jpg", frame.left, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise ValueError("OpenCV could not encode the left image as JPEG")
    return CompressedImage(
        timestamp=timestamp(stamp_ns),
        frame_id=CAMERA_LEFT_OPTICAL,
        data=encoded.tobytes(),
        format="jpeg",
    )


def left_calibration(frame: StereoFrame, stamp_ns: int) -> CameraCalibration:
    """The left camera's intrinsics (rectified: no distortion)."""
    k = frame.intrinsics
    return CameraCalibration(
        timestamp=timestamp(stamp_ns),
        frame_id=CAMERA_LEFT_OPTICAL,
        width=k.width_px,
        height=k.height_px,
        distortion_model="plumb_bob",
        D=[0.0, 0.0, 0.0, 0.0, 0.0],
        K=[k.fx_px, 0.0, k.cx_px, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 1.0],
        R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        P=[k.fx_px, 0.0, k.cx_px, 0.0, 0.0, k.fy_px, k.cy_px, 0.0, 0.0, 0.0, 1.0, 0.0],
    )


def camera_transforms(frame: StereoFrame, stamp_ns: int) -> list[FrameTransform]:
    """``base_link -> camera_left -> camera_left_optical`` from the stereo header."""
    c = frame.camera_pose
    mount = placement(
        c.x_m, c.y_m, c.z_m, roll_rad=c.roll_rad, pitch_rad=c.pitch_rad, yaw_rad=c.yaw_rad
    )
    optical = Placement(0.0, 0.0, 0.0, OPTICAL_IN_CAMERA)
    return [
        transform(BASE_LINK, CAMERA_LEFT, mount, stamp_ns),
        transform(CAMERA_LEFT, CAMERA_LEFT_OPTICAL, optical, stamp_ns),
    ]
