"""The coordinate frames of the Foxglove view and the rotations between them.

- ``world``: the plant's world frame (truth, rocks), z up.
- ``odom``: the pilot's frame, the world moved to the start pose (``docs/demo.md``); the
  estimated pose lives here. ``world -> odom`` is the start pose (identity when unknown).
- ``base_link``: the rover's body as the pilot estimates it (x forward, y left, z up);
  the footprint, the elevation grid and the cameras hang off it.
- ``truth_link``: the body where the plant says it is.
- ``camera_left``: the left camera's body-aligned frame (x along the optical axis), from
  the stereo header; ``camera_left_optical`` is the same camera in the optical convention
  images use (z forward, x right, y down).

Angles follow ``pilot.geometry``: roll positive right side down, pitch positive nose
down, yaw counter-clockwise about z (the usual roll-pitch-yaw about x, y, z).
"""

from __future__ import annotations

import math

WORLD = "world"
ODOM = "odom"
BASE_LINK = "base_link"
TRUTH_LINK = "truth_link"
CAMERA_LEFT = "camera_left"
CAMERA_LEFT_OPTICAL = "camera_left_optical"

Quaternion = tuple[float, float, float, float]
"""(x, y, z, w)."""


def quaternion_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quaternion:
    """The rotation yaw about z, then pitch about y, then roll about x, as (x, y, z, w).

    >>> [round(v, 6) for v in quaternion_rpy(0.0, 0.0, math.pi / 2)]
    [0.0, 0.0, 0.707107, 0.707107]
    """
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


OPTICAL_IN_CAMERA: Quaternion = quaternion_rpy(-math.pi / 2, 0.0, -math.pi / 2)
"""``camera_left -> camera_left_optical``: z forward (the body-aligned x), x right, y down."""
