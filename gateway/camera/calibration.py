"""Stereo calibration of the camera pair: chessboard corners, OpenCV's stereo calibration,
the stored YAML file (``cv2.FileStorage``) and its plausibility checks.

The file holds both cameras' intrinsics and distortion, the rotation ``R`` and
translation ``T`` from the left camera's optical frame to the right one's (OpenCV's
``stereoCalibrate``), the image size and the RMS reprojection error (docs/camera.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

Image = npt.NDArray[np.uint8]
Matrix = npt.NDArray[np.float64]

MAX_RMS_PX = 1.0
"""A calibration whose RMS reprojection error exceeds this is refused (pixels)."""
BASELINE_RANGE_M = (0.02, 1.0)
"""The plausible stereo baselines of a rover's hazard pair."""
MAX_OFF_AXIS_FRACTION = 0.2
"""The right camera's offset across the baseline (y, z) may be at most this share of it."""


class CalibrationError(ValueError):
    """A calibration that cannot be made, read or used; the message says why, on one line."""


@dataclass(frozen=True, slots=True)
class Chessboard:
    """A chessboard target: ``columns`` × ``rows`` inner corners, ``square_m`` apart."""

    columns: int = 9
    rows: int = 6
    square_m: float = 0.025

    @property
    def pattern(self) -> tuple[int, int]:
        return self.columns, self.rows

    def object_points(self) -> npt.NDArray[np.float32]:
        """The inner corners on the board's plane (z = 0), row by row, in metres."""
        grid = np.mgrid[0 : self.columns, 0 : self.rows].T.reshape(-1, 2)
        points = np.zeros((self.columns * self.rows, 3), np.float32)
        points[:, :2] = grid * self.square_m
        return points


@dataclass(frozen=True, slots=True)
class StereoCalibration:
    """The calibration of a stereo pair (OpenCV conventions; ``t`` in metres)."""

    width_px: int
    height_px: int
    k_left: Matrix
    d_left: Matrix
    k_right: Matrix
    d_right: Matrix
    r: Matrix
    t: Matrix
    rms_px: float

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.t))


def find_corners(image: Image, board: Chessboard) -> npt.NDArray[np.float32] | None:
    """The board's inner corners in ``image`` to a tenth of a pixel, or None if not seen."""
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    found, corners = cv2.findChessboardCorners(image, board.pattern, flags=flags)
    if not found:
        return None
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
    return np.asarray(cv2.cornerSubPix(image, corners, (5, 5), (-1, -1), criteria))


def calibrate(
    pairs: Sequence[tuple[Image, Image]],
    board: Chessboard,
    *,
    max_rms_px: float = MAX_RMS_PX,
    min_pairs: int = 8,
) -> StereoCalibration:
    """Calibrate from image pairs of ``board``; CalibrationError if it is implausible.

    Pairs where either camera misses the board are left out; fewer than ``min_pairs``
    usable pairs, unequal image sizes, an RMS error above ``max_rms_px`` or a baseline
    that is not a side-by-side pair refuse the calibration.
    """
    if not pairs:
        raise CalibrationError("no image pairs to calibrate from")
    height, width = pairs[0][0].shape[:2]
    left_points: list[npt.NDArray[np.float32]] = []
    right_points: list[npt.NDArray[np.float32]] = []
    for i, (left, right) in enumerate(pairs):
        for side, image in (("left", left), ("right", right)):
            if image.shape[:2] != (height, width):
                raise CalibrationError(
                    f"pair {i}: {side} image is {image.shape[1]}x{image.shape[0]}, "
                    f"the first is {width}x{height}"
                )
        corners_l, corners_r = find_corners(left, board), find_corners(right, board)
        if corners_l is not None and corners_r is not None:
            left_points.append(corners_l)
            right_points.append(corners_r)
    if len(left_points) < min_pairs:
        raise CalibrationError(
            f"the board ({board.columns}x{board.rows} inner corners) was found in both "
            f"images of {len(left_points)} of {len(pairs)} pairs; at least {min_pairs} needed"
        )
    objects = [board.object_points()] * len(left_points)
    size = (width, height)
    _, k_l, d_l, _, _ = cv2.calibrateCamera(objects, left_points, size, None, None)
    _, k_r, d_r, _, _ = cv2.calibrateCamera(objects, right_points, size, None, None)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-6)
    rms, k_l, d_l, k_r, d_r, r, t, _, _ = cv2.stereoCalibrate(
        objects,
        left_points,
        right_points,
        k_l,
        d_l,
        k_r,
        d_r,
        size,
        criteria=criteria,
        flags=cv2.CALIB_USE_INTRINSIC_GUESS,
    )
    calibration = StereoCalibration(
        width_px=width,
        height_px=height,
        k_left=np.asarray(k_l, np.float64),
        d_left=np.asarray(d_l, np.float64).reshape(1, -1),
        k_right=np.asarray(k_r, np.float64),
        d_right=np.asarray(d_r, np.float64).reshape(1, -1),
        r=np.asarray(r, np.float64),
        t=np.asarray(t, np.float64).reshape(3, 1),
        rms_px=float(rms),
    )
    check(calibration, max_rms_px=max_rms_px)
    return calibration


def check(calibration: StereoCalibration, *, max_rms_px: float = MAX_RMS_PX) -> None:
    """CalibrationError if ``calibration`` is implausible for a rover's stereo pair."""
    c = calibration
    if not math.isfinite(c.rms_px) or c.rms_px > max_rms_px:
        raise CalibrationError(
            f"reprojection error {c.rms_px:.3f} px is above {max_rms_px} px: blurred or "
            "mis-detected boards, or a board of other dimensions"
        )
    arrays = (c.k_left, c.d_left, c.k_right, c.d_right, c.r, c.t)
    if not all(np.isfinite(a).all() for a in arrays):
        raise CalibrationError("the calibration holds non-finite numbers")
    for side, k in (("left", c.k_left), ("right", c.k_right)):
        if k.shape != (3, 3) or k[0, 0] <= 0 or k[1, 1] <= 0:
            raise CalibrationError(f"the {side} camera matrix is not a camera's")
    lo, hi = BASELINE_RANGE_M
    baseline = c.baseline_m
    if not lo <= baseline <= hi:
        raise CalibrationError(
            f"baseline {baseline:.4f} m is outside {lo}..{hi} m: is the board's square size right?"
        )
    tx, ty, tz = (float(v) for v in c.t.ravel())
    if tx >= 0:
        raise CalibrationError(
            f"the right camera is to the left of the left one (T x = {tx:+.4f} m): "
            "left and right are swapped"
        )
    if math.hypot(ty, tz) > MAX_OFF_AXIS_FRACTION * baseline:
        raise CalibrationError(
            f"the right camera is off the baseline by {math.hypot(ty, tz):.4f} m "
            f"(T = {tx:+.4f}, {ty:+.4f}, {tz:+.4f} m): not a side-by-side pair"
        )


def save(calibration: StereoCalibration, path: Path) -> None:
    """Write ``calibration`` as an OpenCV YAML file."""
    c = calibration
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if not storage.isOpened():
        raise CalibrationError(f"{path}: cannot write the calibration")
    try:
        storage.write("image_width", c.width_px)
        storage.write("image_height", c.height_px)
        for name, value in (
            ("K1", c.k_left),
            ("D1", c.d_left),
            ("K2", c.k_right),
            ("D2", c.d_right),
            ("R", c.r),
            ("T", c.t),
        ):
            storage.write(name, value)
        storage.write("rms_px", c.rms_px)
        storage.write("baseline_m", c.baseline_m)
    finally:
        storage.release()


def load(path: Path, *, max_rms_px: float = MAX_RMS_PX) -> StereoCalibration:
    """The calibration in the OpenCV YAML file at ``path``; CalibrationError if unusable."""
    if not path.is_file():
        raise CalibrationError(f"{path}: no such calibration file")
    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:  # the bindings raise SystemError on a parse error
        raise CalibrationError(
            f"{path}: not an OpenCV calibration file ({_cv_reason(exc)})"
        ) from None
    if not storage.isOpened():
        raise CalibrationError(f"{path}: not an OpenCV calibration file")
    try:

        def matrix(name: str, shape: tuple[int, int] | None) -> Matrix:
            node = storage.getNode(name)
            value = None if node.empty() else node.mat()
            if value is None:
                raise CalibrationError(f"{path}: {name} is missing")
            if shape is not None and value.shape != shape:
                raise CalibrationError(f"{path}: {name} is {value.shape}, expected {shape}")
            return np.asarray(value, np.float64)

        def number(name: str) -> float:
            node = storage.getNode(name)
            if node.empty() or (not node.isReal() and not node.isInt()):
                raise CalibrationError(f"{path}: {name} is missing")
            return float(node.real())

        calibration = StereoCalibration(
            width_px=int(number("image_width")),
            height_px=int(number("image_height")),
            k_left=matrix("K1", (3, 3)),
            d_left=matrix("D1", None).reshape(1, -1),
            k_right=matrix("K2", (3, 3)),
            d_right=matrix("D2", None).reshape(1, -1),
            r=matrix("R", (3, 3)),
            t=matrix("T", (3, 1)),
            rms_px=number("rms_px"),
        )
    finally:
        storage.release()
    try:
        check(calibration, max_rms_px=max_rms_px)
    except CalibrationError as exc:
        raise CalibrationError(f"{path}: {exc}") from None
    return calibration


def _cv_reason(exc: Exception) -> str:
    """OpenCV's error on one line, without its source location."""
    cause = exc.__cause__ or exc
    return " ".join(str(getattr(cause, "err", "") or cause).split())


__all__ = [
    "CalibrationError",
    "Chessboard",
    "StereoCalibration",
    "calibrate",
    "check",
    "find_corners",
    "load",
    "save",
]
