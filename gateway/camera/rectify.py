"""Rectification of a calibrated pair into the pilot's stereo frame (``pilot.stereo_frame``).

``cv2.stereoRectify`` turns both cameras so their image rows are epipolar lines and gives
them one pinhole (``P1``, ``P2``); the remap tables are computed once, so rectifying a pair
is two ``cv2.remap`` calls. The published camera pose is the *rectified* left camera's:
the stereo head's pose turned by the rectifying rotation ``R1``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from gateway.camera.calibration import CalibrationError, Image, Matrix, StereoCalibration
from pilot.stereo_frame import CameraIntrinsics, CameraPose, StereoFrame

_OPTICAL_TO_ALIGNED: Matrix = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
"""Optical axes (x right, y down, z forward) in the camera's body-aligned frame."""


def pose_rotation(pose: CameraPose) -> Matrix:
    """Rotation from the camera's body-aligned frame to the body: Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(pose.roll_rad), math.sin(pose.roll_rad)
    cp, sp = math.cos(pose.pitch_rad), math.sin(pose.pitch_rad)
    cy, sy = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return np.asarray(rz @ ry @ rx, np.float64)


def rotation_pose(rotation: Matrix, x_m: float, y_m: float, z_m: float) -> CameraPose:
    """The pose whose ``pose_rotation`` is ``rotation`` (pitch within ±90°)."""
    pitch = math.asin(max(-1.0, min(1.0, -float(rotation[2, 0]))))
    roll = math.atan2(float(rotation[2, 1]), float(rotation[2, 2]))
    yaw = math.atan2(float(rotation[1, 0]), float(rotation[0, 0]))
    return CameraPose(x_m, y_m, z_m, roll, pitch, yaw)


class Rectifier:
    """Rectifies raw pairs of one calibration into stereo frames for the pilot.

    ``head`` is the left camera's pose in the body frame as mounted (configuration).
    Pairs of another size than the calibration's raise CalibrationError.
    """

    def __init__(self, calibration: StereoCalibration, head: CameraPose) -> None:
        c = calibration
        size = (c.width_px, c.height_px)
        r1, r2, p1, p2, _, _, _ = cv2.stereoRectify(
            c.k_left,
            c.d_left,
            c.k_right,
            c.d_right,
            size,
            c.r,
            c.t,
            flags=cv2.CALIB_ZERO_DISPARITY,
            alpha=0.0,
        )
        self.calibration = c
        self.r1: Matrix = np.asarray(r1, np.float64)
        self.p1: Matrix = np.asarray(p1, np.float64)
        self.p2: Matrix = np.asarray(p2, np.float64)
        self._maps = [
            cv2.initUndistortRectifyMap(k, d, r, p, size, cv2.CV_16SC2)
            for k, d, r, p in ((c.k_left, c.d_left, r1, p1), (c.k_right, c.d_right, r2, p2))
        ]
        self.intrinsics = CameraIntrinsics(
            fx_px=float(p1[0, 0]),
            fy_px=float(p1[1, 1]),
            cx_px=float(p1[0, 2]),
            cy_px=float(p1[1, 2]),
            width_px=c.width_px,
            height_px=c.height_px,
        )
        self.baseline_m = float(-p2[0, 3] / p2[0, 0])
        if not self.baseline_m > 0:
            raise CalibrationError(f"rectified baseline {self.baseline_m:.4f} m is not positive")
        self.camera_pose = self._rectified_pose(head)

    def _rectified_pose(self, head: CameraPose) -> CameraPose:
        # body <- aligned <- optical (raw) <- optical (rectified): p_raw = R1^T p_rect
        optical = pose_rotation(head) @ _OPTICAL_TO_ALIGNED @ self.r1.T
        return rotation_pose(optical @ _OPTICAL_TO_ALIGNED.T, head.x_m, head.y_m, head.z_m)

    def rectify(self, left: Image, right: Image) -> tuple[Image, Image]:
        """The rectified pair of a raw grey pair (each ``height × width`` uint8)."""
        expected = (self.calibration.height_px, self.calibration.width_px)
        for side, image in (("left", left), ("right", right)):
            if image.shape != expected:
                raise CalibrationError(
                    f"the {side} image is {_size(image)}, the calibration is for "
                    f"{expected[1]}x{expected[0]}"
                )
        out = [
            np.asarray(cv2.remap(image, m1, m2, cv2.INTER_LINEAR), np.uint8)
            for image, (m1, m2) in zip((left, right), self._maps, strict=True)
        ]
        return out[0], out[1]

    def frame(self, left: Image, right: Image, *, cycle: int, stamp_s: float) -> StereoFrame:
        """The pilot's stereo frame of a raw pair exposed at ``stamp_s``."""
        rect_left, rect_right = self.rectify(left, right)
        return StereoFrame(
            cycle=cycle,
            stamp_s=stamp_s,
            left=rect_left,
            right=rect_right,
            intrinsics=self.intrinsics,
            baseline_m=self.baseline_m,
            camera_pose=self.camera_pose,
        )


def _size(image: npt.NDArray[np.generic]) -> str:
    shape = image.shape
    text = f"{shape[1]}x{shape[0]}" if len(shape) >= 2 else str(shape)
    return text if len(shape) == 2 else f"{text} with {shape[2:]} channels"


__all__ = ["Rectifier", "pose_rotation", "rotation_pose"]
