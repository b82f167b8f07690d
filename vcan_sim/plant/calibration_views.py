"""Camera views with a known calibration, synthesised by projection (no camera needed).

- ``chessboard_pairs``: a stereo pair of pinhole cameras (known intrinsics, baseline and
  relative rotation) looking at a chessboard in random poses; the board is a plane, so
  each view is the board's texture warped by the homography ``K [r1 r2 t]``.
- ``raw_view``: what a camera turned by a small rotation would have seen of a rectified
  view (the homography ``K Q K⁻¹``), to feed the plant's rendered pairs to ``morca camera``
  as if they came from two imperfectly mounted cameras.

Used by the camera tests and benchmarks (docs/camera.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

Image = npt.NDArray[np.uint8]
Matrix = npt.NDArray[np.float64]

_TEXTURE_PX_PER_SQUARE = 32
_SUPERSAMPLE = 2


@dataclass(frozen=True, slots=True)
class PinholePair:
    """Two identical pinhole cameras; the right one ``baseline_m`` along the left's x axis,
    turned by ``right_rotation`` (left optical frame to right optical frame)."""

    width_px: int = 640
    height_px: int = 480
    fx_px: float = 520.0
    fy_px: float = 520.0
    cx_px: float = 322.5
    cy_px: float = 236.0
    baseline_m: float = 0.12
    right_rotation: Matrix = field(default_factory=lambda: rotation_xyz(0.004, -0.01, 0.003))

    @property
    def k(self) -> Matrix:
        return np.array(
            [[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]]
        )

    @property
    def t(self) -> Matrix:
        """OpenCV's T: a point's right-camera coordinates are R p + T."""
        return np.asarray(self.right_rotation @ np.array([-self.baseline_m, 0.0, 0.0]))


def rotation_xyz(rx_rad: float, ry_rad: float, rz_rad: float) -> Matrix:
    """Rotation of ``rx`` about x, then ``ry`` about y, then ``rz`` about z (Rodrigues-free)."""
    vector = np.array([rx_rad, ry_rad, rz_rad], np.float64)
    rotation, _ = cv2.Rodrigues(vector)
    return np.asarray(rotation, np.float64)


def _board_texture(columns: int, rows: int) -> tuple[Image, float]:
    """The board's image (one white square of margin) and its pixels per square."""
    s = _TEXTURE_PX_PER_SQUARE
    squares_x, squares_y = columns + 1, rows + 1
    texture = np.full(((squares_y + 2) * s, (squares_x + 2) * s), 255, np.uint8)
    for j in range(squares_y):
        for i in range(squares_x):
            if (i + j) % 2 == 0:
                texture[(j + 1) * s : (j + 2) * s, (i + 1) * s : (i + 2) * s] = 0
    return texture, float(s)


def _view(
    texture: Image,
    px_per_square: float,
    square_m: float,
    k: Matrix,
    *,
    rotation: Matrix,
    translation: Matrix,
    size: tuple[int, int],
) -> Image:
    """The board's texture seen by camera ``k`` with the board at (rotation, translation)."""
    # texture pixel (u, v) -> board point: corner (0, 0) is the first inner corner, which
    # is two squares in from the texture's edge (margin + the first square)
    to_board = np.array(
        [
            [square_m / px_per_square, 0.0, -2.0 * square_m],
            [0.0, square_m / px_per_square, -2.0 * square_m],
            [0.0, 0.0, 1.0],
        ]
    )
    board_to_image = k @ np.column_stack((rotation[:, 0], rotation[:, 1], translation))
    # a pixel x of the view is x * S + (S - 1) / 2 of the supersampled one (centres)
    offset = (_SUPERSAMPLE - 1) / 2.0
    scale = np.array([[_SUPERSAMPLE, 0.0, offset], [0.0, _SUPERSAMPLE, offset], [0.0, 0.0, 1.0]])
    # a texture pixel's centre is at integer + 0.5 in warpPerspective's convention
    centre = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])
    homography = scale @ board_to_image @ to_board @ centre
    big = cv2.warpPerspective(
        texture,
        homography,
        (size[0] * _SUPERSAMPLE, size[1] * _SUPERSAMPLE),
        flags=cv2.INTER_LINEAR,
        borderValue=(128,),
    )
    return np.asarray(cv2.resize(big, size, interpolation=cv2.INTER_AREA), np.uint8)


def chessboard_pairs(
    cameras: PinholePair,
    *,
    columns: int = 9,
    rows: int = 6,
    square_m: float = 0.03,
    count: int = 20,
    seed: int = 0,
) -> list[tuple[Image, Image]]:
    """``count`` pairs of the board in random poses 0.5–1.2 m in front of the cameras,
    tilted up to ±35°, whole in both views (a pose that leaves a view is drawn again)."""
    rng = np.random.default_rng(seed)
    texture, px = _board_texture(columns, rows)
    board_w, board_h = (columns - 1) * square_m, (rows - 1) * square_m
    corners = np.array(
        [[0.0, 0.0, 0.0], [board_w, 0.0, 0.0], [0.0, board_h, 0.0], [board_w, board_h, 0.0]]
    )
    size = (cameras.width_px, cameras.height_px)
    k = cameras.k
    pairs: list[tuple[Image, Image]] = []
    while len(pairs) < count:
        tilt_x, tilt_y = (float(a) for a in rng.uniform(-math.radians(35), math.radians(35), 2))
        tilt = rotation_xyz(tilt_x, tilt_y, 0.0)
        spin = rotation_xyz(0.0, 0.0, float(rng.uniform(-0.3, 0.3)))
        rotation = tilt @ spin
        depth = float(rng.uniform(0.5, 1.2))
        centre = np.array(
            [
                rng.uniform(-0.25, 0.25) * depth + cameras.baseline_m / 2,
                rng.uniform(-0.2, 0.2) * depth,
                depth,
            ]
        )
        translation = centre - rotation @ np.array([board_w / 2, board_h / 2, 0.0])
        rotation_r = cameras.right_rotation @ rotation
        translation_r = cameras.right_rotation @ translation + cameras.t
        inside = True
        for rot, trans in ((rotation, translation), (rotation_r, translation_r)):
            points = (rot @ corners.T).T + trans
            uv = (k @ points.T).T
            uv = uv[:, :2] / uv[:, 2:]
            margin = 20.0
            inside &= bool(
                (uv[:, 0] > margin).all()
                and (uv[:, 0] < size[0] - margin).all()
                and (uv[:, 1] > margin).all()
                and (uv[:, 1] < size[1] - margin).all()
            )
        if not inside:
            continue
        left = _view(
            texture, px, square_m, k, rotation=rotation, translation=translation, size=size
        )
        right = _view(
            texture, px, square_m, k, rotation=rotation_r, translation=translation_r, size=size
        )
        pairs.append((left, right))
    return pairs


def raw_view(rectified: Image, k: Matrix, rotation: Matrix) -> Image:
    """The view of a camera ``k`` turned by ``rotation`` (a point's coordinates in the
    turned camera are ``rotation @ p``) of what the rectified camera ``k`` saw."""
    homography = k @ rotation @ np.linalg.inv(k)
    height, width = rectified.shape
    return np.asarray(
        cv2.warpPerspective(rectified, homography, (width, height), flags=cv2.INTER_LINEAR),
        np.uint8,
    )


__all__ = ["PinholePair", "chessboard_pairs", "raw_view", "rotation_xyz"]
