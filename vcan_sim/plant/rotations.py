"""Quaternion helpers of the rover model (pybullet's ``(x, y, z, w)`` order)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import pybullet as pb

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


def mean_body_rates(before: Quat, after: Quat, dt_s: float) -> Vec3:
    """The constant body-frame angular velocity that turns ``before`` into ``after`` in
    ``dt_s``: the rotation vector of ``conj(before) ⊗ after`` (pybullet's x, y, z, w)."""
    _, relative = pb.multiplyTransforms(
        (0.0, 0.0, 0.0), pb.invertTransform((0, 0, 0), before)[1], (0.0, 0.0, 0.0), after
    )
    x, y, z, w = relative
    if w < 0.0:  # the same rotation, the short way round
        x, y, z, w = -x, -y, -z, -w
    sin_half = math.sqrt(x * x + y * y + z * z)
    if sin_half < 1e-12:
        return (2.0 * x / dt_s, 2.0 * y / dt_s, 2.0 * z / dt_s)
    scale = 2.0 * math.atan2(sin_half, w) / sin_half / dt_s
    return (x * scale, y * scale, z * scale)


def rotate_to_body(orientation: Quat, vector: Sequence[float]) -> Vec3:
    """World vector expressed in the body frame whose world orientation is given."""
    m = pb.getMatrixFromQuaternion(orientation)  # row-major R (body → world)
    vx, vy, vz = vector
    return (
        m[0] * vx + m[3] * vy + m[6] * vz,
        m[1] * vx + m[4] * vy + m[7] * vz,
        m[2] * vx + m[5] * vy + m[8] * vz,
    )


def orientation_on_ground(normal: Vec3, heading_rad: float) -> Quat:
    """Quaternion whose z axis is ``normal`` and whose x axis points along ``heading``."""
    nx, ny, nz = normal
    hx, hy = math.cos(heading_rad), math.sin(heading_rad)
    # x axis: heading projected onto the ground plane.
    dot = hx * nx + hy * ny
    xx, xy, xz = hx - dot * nx, hy - dot * ny, -dot * nz
    norm = math.sqrt(xx * xx + xy * xy + xz * xz)
    xx, xy, xz = xx / norm, xy / norm, xz / norm
    # y = z × x
    yx, yy, yz = ny * xz - nz * xy, nz * xx - nx * xz, nx * xy - ny * xx
    return quat_from_matrix(((xx, yx, nx), (xy, yy, ny), (xz, yz, nz)))


def quat_from_matrix(r: tuple[Vec3, Vec3, Vec3]) -> Quat:
    """(x, y, z, w) quaternion of a rotation matrix given by rows."""
    trace = r[0][0] + r[1][1] + r[2][2]
    if trace > 0.0:
        s = 0.5 / math.sqrt(trace + 1.0)
        return (
            (r[2][1] - r[1][2]) * s,
            (r[0][2] - r[2][0]) * s,
            (r[1][0] - r[0][1]) * s,
            0.25 / s,
        )
    if r[0][0] > r[1][1] and r[0][0] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[0][0] - r[1][1] - r[2][2])
        return (0.25 * s, (r[0][1] + r[1][0]) / s, (r[0][2] + r[2][0]) / s, (r[2][1] - r[1][2]) / s)
    if r[1][1] > r[2][2]:
        s = 2.0 * math.sqrt(1.0 + r[1][1] - r[0][0] - r[2][2])
        return ((r[0][1] + r[1][0]) / s, 0.25 * s, (r[1][2] + r[2][1]) / s, (r[0][2] - r[2][0]) / s)
    s = 2.0 * math.sqrt(1.0 + r[2][2] - r[0][0] - r[1][1])
    return ((r[0][2] + r[2][0]) / s, (r[1][2] + r[2][1]) / s, 0.25 * s, (r[1][0] - r[0][1]) / s)
