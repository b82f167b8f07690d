"""From a rectified grey pair to 3-D points in the rover body frame.

Three steps, OpenCV / numpy only:

1. ``prepare``: check the frame, area-average it down to the processing size.
2. ``DisparityMatcher``: OpenCV ``StereoSGBM`` (3-way), optionally on left-padded images so
   that the left border of the left image keeps its matches.
3. ``PixelRays`` + ``points_from_disparity``: depth ``Z = fx · baseline / d`` along each
   pixel's ray ``R_body_from_optical · ((u − cx)/fx, (v − cy)/fy, 1)``, plus the camera
   position.

Camera pose convention (``pilot.stereo_frame.CameraPose``): the camera's body-aligned frame
(x along the optical axis, y left, z up) is rotated from the rover body frame by
R = Rz(yaw) · Ry(pitch) · Rx(roll) (pitch positive nose down); the OpenCV optical frame
(x right, y down, z forward) follows from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from pilot.elevation.params import ElevationParams
from pilot.stereo_frame import CameraIntrinsics, CameraPose, StereoFrame

FloatArray = npt.NDArray[np.float32]
GreyImage = npt.NDArray[np.uint8]

DISPARITY_SCALE = 16
"""StereoSGBM returns fixed-point disparities with 4 fractional bits."""

_ALIGNED_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def body_from_optical(pose: CameraPose) -> npt.NDArray[np.float64]:
    """Rotation matrix taking optical-frame vectors to the rover body frame."""
    cr, sr = math.cos(pose.roll_rad), math.sin(pose.roll_rad)
    cp, sp = math.cos(pose.pitch_rad), math.sin(pose.pitch_rad)
    cy, sy = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    result: npt.NDArray[np.float64] = rz @ ry @ rx @ _ALIGNED_FROM_OPTICAL
    return result


@dataclass(frozen=True, slots=True)
class PreparedPair:
    """The pair at processing resolution, with intrinsics matching it."""

    left: GreyImage
    right: GreyImage
    intrinsics: CameraIntrinsics


def _check_frame(frame: StereoFrame) -> None:
    intr = frame.intrinsics
    for name, image in (("left", frame.left), ("right", frame.right)):
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 2:
            raise ValueError(f"stereo frame {frame.cycle}: {name} image must be a 2-D uint8 array")
        if image.shape != (intr.height_px, intr.width_px):
            raise ValueError(
                f"stereo frame {frame.cycle}: {name} image is {image.shape[1]}×{image.shape[0]}, "
                f"intrinsics say {intr.width_px}×{intr.height_px}"
            )
    numbers = {
        "fx_px": intr.fx_px,
        "fy_px": intr.fy_px,
        "cx_px": intr.cx_px,
        "cy_px": intr.cy_px,
        "baseline_m": frame.baseline_m,
    }
    bad = [k for k, v in numbers.items() if not math.isfinite(v)]
    bad += [k for k in ("fx_px", "fy_px", "baseline_m") if k not in bad and numbers[k] <= 0.0]
    pose = frame.camera_pose
    pose_values = (pose.x_m, pose.y_m, pose.z_m, pose.roll_rad, pose.pitch_rad, pose.yaw_rad)
    if not all(math.isfinite(v) for v in pose_values):
        bad.append("camera_pose")
    if bad:
        raise ValueError(f"stereo frame {frame.cycle}: invalid calibration: {', '.join(bad)}")


def prepare(frame: StereoFrame, params: ElevationParams) -> PreparedPair:
    """Validate ``frame`` (ValueError with the reason) and bring it to processing size."""
    _check_frame(frame)
    intr = frame.intrinsics
    scale = min(
        params.processing_width_px / intr.width_px,
        params.processing_height_px / intr.height_px,
        1.0,
    )
    if scale == 1.0:
        return PreparedPair(frame.left, frame.right, intr)
    width = max(round(intr.width_px * scale), 1)
    height = max(round(intr.height_px * scale), 1)
    sx, sy = width / intr.width_px, height / intr.height_px
    scaled = CameraIntrinsics(
        fx_px=intr.fx_px * sx,
        fy_px=intr.fy_px * sy,
        cx_px=(intr.cx_px + 0.5) * sx - 0.5,
        cy_px=(intr.cy_px + 0.5) * sy - 0.5,
        width_px=width,
        height_px=height,
    )
    size = (width, height)
    left = np.asarray(cv2.resize(frame.left, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)
    right = np.asarray(cv2.resize(frame.right, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)
    return PreparedPair(left, right, scaled)


class DisparityMatcher:
    """OpenCV semi-global block matching with the parameters of ``ElevationParams``."""

    def __init__(self, params: ElevationParams) -> None:
        block = params.block_size_px
        self._pad_px = params.num_disparities_px if params.pad_left else 0
        self._sgbm = cv2.StereoSGBM.create(
            minDisparity=0,
            numDisparities=params.num_disparities_px,
            blockSize=block,
            P1=8 * block * block,
            P2=32 * block * block,
            disp12MaxDiff=params.disp12_max_diff_px,
            uniquenessRatio=params.uniqueness_ratio_pct,
            speckleWindowSize=params.speckle_window_px,
            speckleRange=params.speckle_range_px,
            mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
        )

    def compute(self, left: GreyImage, right: GreyImage) -> npt.NDArray[np.int16]:
        """Fixed-point disparity of the left image (×16); values ≤ 0 mean no match."""
        pad = self._pad_px
        if pad:
            left = np.asarray(cv2.copyMakeBorder(left, 0, 0, pad, 0, cv2.BORDER_REPLICATE))
            right = np.asarray(cv2.copyMakeBorder(right, 0, 0, pad, 0, cv2.BORDER_REPLICATE))
        disparity = np.asarray(self._sgbm.compute(left, right), dtype=np.int16)
        return disparity[:, pad:]


@dataclass(frozen=True, slots=True)
class PixelRays:
    """Per-pixel ray directions in the body frame for unit optical depth, one flat array
    per body axis (pixels in row-major order), and the camera centre, for one calibration."""

    key: tuple[CameraIntrinsics, CameraPose]
    dir_x: FloatArray
    dir_y: FloatArray
    dir_z: FloatArray
    origin_m: tuple[float, float, float]

    @staticmethod
    def build(intrinsics: CameraIntrinsics, pose: CameraPose) -> PixelRays:
        u = (np.arange(intrinsics.width_px) - intrinsics.cx_px) / intrinsics.fx_px
        v = (np.arange(intrinsics.height_px) - intrinsics.cy_px) / intrinsics.fy_px
        uu, vv = np.meshgrid(u, v)
        optical = np.stack([uu, vv, np.ones_like(uu)], axis=-1).reshape(-1, 3)
        directions = (optical @ body_from_optical(pose).T).astype(np.float32)
        return PixelRays(
            (intrinsics, pose),
            np.ascontiguousarray(directions[:, 0]),
            np.ascontiguousarray(directions[:, 1]),
            np.ascontiguousarray(directions[:, 2]),
            (pose.x_m, pose.y_m, pose.z_m),
        )


def points_from_disparity(
    disparity: npt.NDArray[np.int16],
    rays: PixelRays,
    *,
    fx_baseline_px_m: float,
    x_range_m: tuple[float, float],
    y_range_m: tuple[float, float],
) -> FloatArray:
    """Body-frame points (N × 3, float32) of the pixels with a valid disparity whose point
    falls inside ``x_range_m`` × ``y_range_m`` (half-open at the top)."""
    flat = disparity.reshape(-1)
    valid = np.flatnonzero(flat > 0)
    depth = np.float32(fx_baseline_px_m * DISPARITY_SCALE) / flat[valid].astype(np.float32)
    ox, oy, oz = rays.origin_m
    x = rays.dir_x[valid] * depth + np.float32(ox)
    y = rays.dir_y[valid] * depth + np.float32(oy)
    keep = (x >= x_range_m[0]) & (x < x_range_m[1]) & (y >= y_range_m[0]) & (y < y_range_m[1])
    z = rays.dir_z[valid[keep]] * depth[keep] + np.float32(oz)
    points: FloatArray = np.column_stack([x[keep], y[keep], z])
    return points
