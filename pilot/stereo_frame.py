"""A rectified stereo pair with its calibration, as the pilot receives it.

The plant renders it, ``gateway`` carries it over Zenoh (binary layout in
``docs/stereo-wire.md``), and ``pilot.elevation`` turns it into the 3×3 obstacle grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the rectified pair (both cameras share them), in pixels."""

    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    width_px: int
    height_px: int


@dataclass(frozen=True, slots=True)
class CameraPose:
    """Pose of the left camera in the rover body frame (x forward, y left, z up).

    Position in m; orientation as roll, pitch, yaw in rad of the camera's *body-aligned*
    frame (x along the optical axis, y left, z up), so a camera looking straight ahead
    and tilted down by 30° has pitch = +0.5236 (pitch positive nose down: a positive
    rotation about body y, which points left). The rotation from the camera's frame to
    the body frame is R = Rz(yaw) · Ry(pitch) · Rx(roll) (yaw applied last). The optical
    frame used by OpenCV (z forward, x right, y down) follows from it.
    """

    x_m: float
    y_m: float
    z_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class StereoFrame:
    """A rectified grey stereo pair taken at SYNC ``cycle`` (extended counter).

    ``left`` and ``right`` are ``height × width`` uint8 arrays; the right camera sits
    ``baseline_m`` to the right of the left one along the optical frame's x axis.
    """

    cycle: int
    stamp_s: float
    left: npt.NDArray[np.uint8]
    right: npt.NDArray[np.uint8]
    intrinsics: CameraIntrinsics
    baseline_m: float
    camera_pose: CameraPose
