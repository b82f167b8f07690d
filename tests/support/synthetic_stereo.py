"""Synthetic rectified stereo pairs by ray casting, for the elevation-map tests.

This is honest geometry, not a picture of the expected answer: every pixel of each camera
casts a ray from that camera's own centre through its own pinhole, the first surface it
hits (a tilted ground plane, half-buried ellipsoid rocks, boxes) is found analytically,
and the grey value is a texture *fixed to the surface* (triplanar mapping of one random
multi-scale texture) times Lambertian shading. Both cameras therefore see the same
surface texture from two viewpoints, so OpenCV stereo matching recovers the depth exactly
as it would on a real rectified pair. Each image is rendered at twice the resolution and
area-averaged (anti-aliasing), and gets independent sensor noise.

Frames: the body frame of ``pilot.geometry`` (x forward, y left, z up, origin on the
ground under the centre of the footprint); the camera pose convention of
``pilot.stereo_frame.CameraPose`` (body-aligned camera frame, roll-pitch-yaw applied as
R = Rz(yaw)·Ry(pitch)·Rx(roll), pitch positive nose down). The default rig is the plant's
hazard pair (``vcan_sim.plant.params.CameraParams``: 320×240, 7 cm baseline, left camera at
(0.25, 0.035, 0.29)) except for its aim: 64° vertical field of view tilted 36° down
instead of 60° and 40°, because with the plant's aim the top image row looks 10° below the
horizon and cuts off everything higher than 6 cm at the far edge of the grid (x = 1.55 m);
here the view spans 4°–68° below the horizon (ground from x = 0.37 m outwards, a 15 cm rock
top still visible at x = 1.8 m). The numbers are copied so that these tests do not depend
on the plant.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from pilot.stereo_frame import CameraIntrinsics, CameraPose, StereoFrame

FloatArray = npt.NDArray[np.float64]

TEXEL_M = 0.0025
"""Size of one texel of the surface texture (2.5 mm, finer than the 3–9 mm pixel
footprint on the ground between 0.3 and 1.8 m)."""
TEXTURE_PX = 2048
"""The texture tile is 2048² texels (5.12 m); it wraps beyond that."""
SKY_GREY = 180.0
"""Grey value of rays that hit nothing (above the horizon)."""


@dataclass(frozen=True, slots=True)
class Rock:
    """A half-buried ellipsoid: centre on the ground at body ``(x_m, y_m)``, horizontal
    semi-axis ``radius_m``, sticking out ``height_m`` above the ground."""

    x_m: float
    y_m: float
    radius_m: float
    height_m: float


@dataclass(frozen=True, slots=True)
class Box:
    """A box standing on the ground: centre ``(x_m, y_m)``, footprint ``length_m`` along
    x by ``width_m`` along y (rotated by ``yaw_rad`` about z), ``height_m`` tall."""

    x_m: float
    y_m: float
    length_m: float
    width_m: float
    height_m: float
    yaw_rad: float = 0.0


@dataclass(frozen=True, slots=True)
class Scene:
    """Ground plane ``z = slope_x · x + slope_y · y + z0_m`` (body frame) and obstacles
    standing on it."""

    rocks: tuple[Rock, ...] = ()
    boxes: tuple[Box, ...] = ()
    slope_x: float = 0.0
    slope_y: float = 0.0
    z0_m: float = 0.0

    def ground_z_m(self, x_m: float, y_m: float) -> float:
        """Height of the ground plane at body ``(x_m, y_m)``."""
        return self.slope_x * x_m + self.slope_y * y_m + self.z0_m


@dataclass(frozen=True, slots=True)
class RayCastRig:
    """Calibration of a rectified pair (left camera pose; right camera ``baseline_m`` to
    its right along the optical x axis)."""

    intrinsics: CameraIntrinsics = field(
        default_factory=lambda: rig_intrinsics(
            width_px=320, height_px=240, vertical_fov_rad=math.radians(64.0)
        )
    )
    baseline_m: float = 0.07
    pose: CameraPose = field(
        default_factory=lambda: CameraPose(
            x_m=0.25, y_m=0.035, z_m=0.29, roll_rad=0.0, pitch_rad=math.radians(36.0), yaw_rad=0.0
        )
    )


def rig_intrinsics(
    *, width_px: int, height_px: int, vertical_fov_rad: float = math.radians(60.0)
) -> CameraIntrinsics:
    """Square-pixel pinhole intrinsics from the vertical field of view (principal point at
    the image centre, OpenCV convention: pixel centres at integer coordinates)."""
    f_px = (height_px / 2.0) / math.tan(vertical_fov_rad / 2.0)
    return CameraIntrinsics(
        fx_px=f_px,
        fy_px=f_px,
        cx_px=(width_px - 1) / 2.0,
        cy_px=(height_px - 1) / 2.0,
        width_px=width_px,
        height_px=height_px,
    )


def body_from_optical(pose: CameraPose) -> FloatArray:
    """Rotation taking optical-frame vectors (x right, y down, z forward) to the body frame."""
    cr, sr = math.cos(pose.roll_rad), math.sin(pose.roll_rad)
    cp, sp = math.cos(pose.pitch_rad), math.sin(pose.pitch_rad)
    cy, sy = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    # optical (right, down, forward) -> camera body-aligned (forward, left, up)
    aligned_from_optical = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    result: FloatArray = rz @ ry @ rx @ aligned_from_optical
    return result


@functools.lru_cache(maxsize=4)
def surface_texture(seed: int) -> npt.NDArray[np.float32]:
    """A wrapping multi-scale random texture in [0, 1]: octaves from 1 cm to 32 cm."""
    rng = np.random.default_rng(seed)
    total = np.zeros((TEXTURE_PX, TEXTURE_PX), np.float32)
    weight_sum = 0.0
    for period_texels, weight in ((4, 1.0), (8, 1.0), (16, 0.8), (32, 0.6), (64, 0.5), (128, 0.4)):
        n = TEXTURE_PX // period_texels
        coarse = rng.random((n, n), dtype=np.float32)
        # Wrap by tiling before the cubic upsampling, then cut the middle tile.
        tiled = np.tile(coarse, (3, 3))
        fine = cv2.resize(tiled, (3 * TEXTURE_PX, 3 * TEXTURE_PX), interpolation=cv2.INTER_CUBIC)
        total += weight * fine[TEXTURE_PX : 2 * TEXTURE_PX, TEXTURE_PX : 2 * TEXTURE_PX]
        weight_sum += weight
    total /= weight_sum
    lo, hi = np.percentile(total, [1.0, 99.0])
    result: npt.NDArray[np.float32] = np.clip((total - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)
    return result


def _ground_hits(
    scene: Scene, origin: FloatArray, dirs: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Ray parameter of the ground hit (inf if none) and the ground normal."""
    a, b, c = scene.slope_x, scene.slope_y, scene.z0_m
    denom = dirs[:, 2] - a * dirs[:, 0] - b * dirs[:, 1]
    num = a * origin[0] + b * origin[1] + c - origin[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / denom
    t = np.where((t > 1e-6) & np.isfinite(t), t, np.inf)
    normal = np.array([-a, -b, 1.0])
    normal /= np.linalg.norm(normal)
    return t, np.broadcast_to(normal, dirs.shape).copy()


def _rock_hits(
    scene: Scene, rock: Rock, origin: FloatArray, dirs: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Ray parameter of the hit on the rock's ellipsoid (inf if none) and its normal."""
    centre = np.array([rock.x_m, rock.y_m, scene.ground_z_m(rock.x_m, rock.y_m)])
    axes = np.array([rock.radius_m, rock.radius_m, rock.height_m])
    q = (origin - centre) / axes
    e = dirs / axes
    qa = np.einsum("ij,ij->i", e, e)
    qb = 2.0 * (e @ q)
    qc = float(q @ q) - 1.0
    disc = qb * qb - 4.0 * qa * qc
    hit = disc >= 0.0
    sqrt_disc = np.sqrt(np.where(hit, disc, 0.0))
    t = (-qb - sqrt_disc) / (2.0 * qa)
    t = np.where(hit & (t > 1e-6), t, np.inf)
    points = origin + dirs * np.where(np.isfinite(t), t, 0.0)[:, None]
    normal = (points - centre) / (axes * axes)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    return t, normal


def _box_hits(
    scene: Scene, box: Box, origin: FloatArray, dirs: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Ray parameter of the hit on the box (slab method, inf if none) and its normal."""
    base_z = scene.ground_z_m(box.x_m, box.y_m)
    cy, sy = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    world_from_box = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    # The box reaches 5 cm below the ground so a tilted plane leaves no gap under it.
    sunk_m = 0.05
    centre = np.array([box.x_m, box.y_m, base_z + (box.height_m - sunk_m) / 2.0])
    half = np.array([box.length_m / 2.0, box.width_m / 2.0, (box.height_m + sunk_m) / 2.0])
    o = (origin - centre) @ world_from_box
    d = dirs @ world_from_box
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - o) / d
        t2 = (half - o) / d
    t_near = np.minimum(t1, t2)
    t_far = np.maximum(t1, t2)
    t_enter = np.nanmax(t_near, axis=1)
    t_exit = np.nanmin(t_far, axis=1)
    hit = (t_enter <= t_exit) & (t_enter > 1e-6)
    t = np.where(hit, t_enter, np.inf)
    axis = np.nanargmax(t_near, axis=1)
    local_normal = np.zeros_like(d)
    rows = np.arange(len(d))
    local_normal[rows, axis] = -np.sign(d[rows, axis])
    return t, local_normal @ world_from_box.T


def _render_view(
    scene: Scene,
    origin: FloatArray,
    rot: FloatArray,
    intrinsics: CameraIntrinsics,
    *,
    texture: npt.NDArray[np.float32],
    supersample: int,
) -> FloatArray:
    """Grey image (float, 0..255) of one camera, supersampled then area-averaged."""
    w, h = intrinsics.width_px * supersample, intrinsics.height_px * supersample
    u = (np.arange(w) + 0.5) / supersample - 0.5
    v = (np.arange(h) + 0.5) / supersample - 0.5
    uu, vv = np.meshgrid(u, v)
    optical = np.stack(
        [
            (uu - intrinsics.cx_px) / intrinsics.fx_px,
            (vv - intrinsics.cy_px) / intrinsics.fy_px,
            np.ones_like(uu),
        ],
        axis=-1,
    ).reshape(-1, 3)
    dirs = optical @ rot.T
    best_t, best_n = _ground_hits(scene, origin, dirs)
    for rock in scene.rocks:
        t, n = _rock_hits(scene, rock, origin, dirs)
        closer = t < best_t
        best_t = np.where(closer, t, best_t)
        best_n[closer] = n[closer]
    for box in scene.boxes:
        t, n = _box_hits(scene, box, origin, dirs)
        closer = t < best_t
        best_t = np.where(closer, t, best_t)
        best_n[closer] = n[closer]
    hit = np.isfinite(best_t)
    points = origin + dirs * np.where(hit, best_t, 0.0)[:, None]
    # Triplanar texture fixed to the surface: blend the (y,z), (x,z), (x,y) projections.
    weights = np.abs(best_n) ** 4
    weights /= np.maximum(weights.sum(axis=1, keepdims=True), 1e-12)
    grey = np.zeros(len(dirs))
    for axis, (i, j) in enumerate(((1, 2), (0, 2), (0, 1))):
        map_x = (points[:, i] / TEXEL_M + 17.0 * axis).astype(np.float32).reshape(h, w)
        map_y = (points[:, j] / TEXEL_M + 31.0 * axis).astype(np.float32).reshape(h, w)
        sample = cv2.remap(texture, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        grey += weights[:, axis] * sample.reshape(-1)
    light = np.array([0.4, 0.3, 0.866])
    shade = 0.55 + 0.45 * np.clip(best_n @ light, 0.0, 1.0)
    image = np.where(hit, 25.0 + 210.0 * grey * shade, SKY_GREY).reshape(h, w)
    small = np.asarray(
        cv2.resize(
            image, (intrinsics.width_px, intrinsics.height_px), interpolation=cv2.INTER_AREA
        ),
        dtype=np.float64,
    )
    return small


def render_pair(
    scene: Scene,
    *,
    rig: RayCastRig | None = None,
    seed: int = 0,
    noise_grey: float = 1.5,
    cycle: int = 0,
    stamp_s: float = 0.0,
    supersample: int = 2,
) -> StereoFrame:
    """Ray-cast the left and right views of ``scene`` and return them as a StereoFrame.

    ``seed`` picks the surface texture and the sensor noise (independent per camera,
    standard deviation ``noise_grey`` grey levels).
    """
    rig = rig or RayCastRig()
    rot = body_from_optical(rig.pose)
    left_origin = np.array([rig.pose.x_m, rig.pose.y_m, rig.pose.z_m])
    right_origin = left_origin + rot @ np.array([rig.baseline_m, 0.0, 0.0])
    texture = surface_texture(seed)
    rng = np.random.default_rng(seed + 1)
    images = []
    for origin in (left_origin, right_origin):
        grey = _render_view(
            scene, origin, rot, rig.intrinsics, texture=texture, supersample=supersample
        )
        grey = grey + rng.normal(0.0, noise_grey, grey.shape)
        images.append(np.clip(np.rint(grey), 0, 255).astype(np.uint8))
    return StereoFrame(
        cycle=cycle,
        stamp_s=stamp_s,
        left=images[0],
        right=images[1],
        intrinsics=rig.intrinsics,
        baseline_m=rig.baseline_m,
        camera_pose=rig.pose,
    )
