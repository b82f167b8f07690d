"""The hazard stereo pair under Rocky 7's solar panel, rendered by pybullet TinyRenderer.

More: ``docs/plant.md`` (vcan_sim.plant.cameras).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
import pybullet as pb

from pilot.stereo_frame import CameraIntrinsics, CameraPose, StereoFrame
from vcan_sim.plant.params import CameraParams

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

_LIGHT_DIRECTION = (0.4, 0.3, 1.0)  # towards the sun, world frame
_VIEW_CENTRE_AHEAD_M = 1.0


@dataclass(frozen=True, slots=True)
class EyeView:
    """Where one camera is and how it looks, in the world frame: what a render needs
    besides the world itself (``StereoCameras.render_eye``)."""

    eye: Vec3
    forward: Vec3
    up: Vec3


@dataclass(frozen=True)
class StereoTruth:
    """A rendered pair with the left camera's ground truth (arrays are height × width).

    ``depth_m`` is the depth along the left optical axis (inf where nothing is seen);
    ``terrain_mask`` marks pixels that see the ground, ``rock_mask`` those that see a
    rock. Without truth they are empty arrays.
    """

    frame: StereoFrame
    depth_m: npt.NDArray[np.float32]
    terrain_mask: npt.NDArray[np.bool_]
    rock_mask: npt.NDArray[np.bool_]


class StereoCameras:
    """The two cameras of one rover in one pybullet client."""

    def __init__(self, client: int, params: CameraParams) -> None:
        self._client = client
        self._params = params
        self.intrinsics = CameraIntrinsics(
            fx_px=params.fx_px,
            fy_px=params.fy_px,
            cx_px=params.cx_px,
            cy_px=params.cy_px,
            width_px=params.width_px,
            height_px=params.height_px,
        )
        self.pose = CameraPose(
            x_m=params.x_m,
            y_m=params.y_m,
            z_m=params.z_m,
            roll_rad=0.0,
            pitch_rad=params.pitch_rad,
            yaw_rad=0.0,
        )
        self._projection = pb.computeProjectionMatrixFOV(
            fov=math.degrees(params.vertical_fov_rad),
            aspect=params.width_px / params.height_px,
            nearVal=params.near_m,
            farVal=params.far_m,
            physicsClientId=client,
        )
        self._cam_in_body = (
            (params.x_m, params.y_m, params.z_m),
            pb.getQuaternionFromEuler((0.0, params.pitch_rad, 0.0)),
        )

    @property
    def baseline_m(self) -> float:
        """Distance between the two optical centres (m)."""
        return self._params.baseline_m

    def camera_world_pose(self, body_position: Vec3, body_orientation: Quat) -> tuple[Vec3, Quat]:
        """World pose of the left camera's body-aligned frame for a body pose."""
        pos, orn = pb.multiplyTransforms(
            body_position, body_orientation, self._cam_in_body[0], self._cam_in_body[1]
        )
        return (float(pos[0]), float(pos[1]), float(pos[2])), (
            float(orn[0]),
            float(orn[1]),
            float(orn[2]),
            float(orn[3]),
        )

    def view_centre(self, body_position: Vec3, body_orientation: Quat) -> tuple[float, float]:
        """World (x, y) the cameras look at, about 1 m ahead: what must be drawn."""
        (x, y, _), orn = self.camera_world_pose(body_position, body_orientation)
        m = pb.getMatrixFromQuaternion(orn)
        fx, fy = m[0], m[3]
        norm = math.hypot(fx, fy) or 1.0
        return x + _VIEW_CENTRE_AHEAD_M * fx / norm, y + _VIEW_CENTRE_AHEAD_M * fy / norm

    def render(
        self,
        body_position: Vec3,
        body_orientation: Quat,
        *,
        cycle: int,
        stamp_s: float,
        with_truth: bool = False,
        terrain_bodies: frozenset[int] = frozenset(),
        rock_bodies: frozenset[int] = frozenset(),
    ) -> StereoTruth:
        """Render the pair for the body pose; truth arrays only when ``with_truth``."""
        left_view, right_view = self.eye_views(body_position, body_orientation)
        left_img, depth, seg = self._render_one(left_view, with_truth=with_truth)
        frame = self.frame(
            cycle=cycle, stamp_s=stamp_s, left=left_img, right=self.render_eye(right_view)
        )
        if not with_truth or depth is None or seg is None:
            empty_f = np.zeros((0, 0), dtype=np.float32)
            empty_b = np.zeros((0, 0), dtype=np.bool_)
            return StereoTruth(frame, empty_f, empty_b, empty_b)
        near, far = self._params.near_m, self._params.far_m
        z = (far * near / (far - (far - near) * depth)).astype(np.float32)
        z[depth >= 1.0] = np.inf
        terrain = np.isin(
            seg, np.fromiter(terrain_bodies, dtype=np.int64, count=len(terrain_bodies))
        )
        rocks = np.isin(seg, np.fromiter(rock_bodies, dtype=np.int64, count=len(rock_bodies)))
        return StereoTruth(frame, z, terrain, rocks)

    def eye_views(self, body_position: Vec3, body_orientation: Quat) -> tuple[EyeView, EyeView]:
        """The left and the right camera's views for a body pose."""
        eye, orn = self.camera_world_pose(body_position, body_orientation)
        m = pb.getMatrixFromQuaternion(orn)
        forward = (m[0], m[3], m[6])
        left = (m[1], m[4], m[7])
        up = (m[2], m[5], m[8])
        b = self._params.baseline_m
        eye_right = (eye[0] - b * left[0], eye[1] - b * left[1], eye[2] - b * left[2])
        return EyeView(eye, forward, up), EyeView(eye_right, forward, up)

    def render_eye(self, view: EyeView) -> npt.NDArray[np.uint8]:
        """One camera's grey image (height × width) of what this client draws now."""
        return self._render_one(view, with_truth=False)[0]

    def frame(
        self,
        *,
        cycle: int,
        stamp_s: float,
        left: npt.NDArray[np.uint8],
        right: npt.NDArray[np.uint8],
    ) -> StereoFrame:
        """The pair as the pilot gets it: images with this rig's calibration."""
        return StereoFrame(
            cycle=cycle,
            stamp_s=stamp_s,
            left=left,
            right=right,
            intrinsics=self.intrinsics,
            baseline_m=self._params.baseline_m,
            camera_pose=self.pose,
        )

    def _render_one(
        self, view: EyeView, *, with_truth: bool
    ) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float64] | None, npt.NDArray[np.int64] | None]:
        p = self._params
        eye, forward, up = view.eye, view.forward, view.up
        target = [eye[0] + forward[0], eye[1] + forward[1], eye[2] + forward[2]]
        view_matrix = pb.computeViewMatrix(
            list(eye), target, list(up), physicsClientId=self._client
        )
        flags = 0 if with_truth else pb.ER_NO_SEGMENTATION_MASK
        _, _, rgba, depth, seg = pb.getCameraImage(
            p.width_px,
            p.height_px,
            viewMatrix=view_matrix,
            projectionMatrix=self._projection,
            lightDirection=list(_LIGHT_DIRECTION),
            lightColor=[1.0, 1.0, 1.0],
            shadow=0,
            lightAmbientCoeff=p.ambient_light,
            lightDiffuseCoeff=p.diffuse_light,
            lightSpecularCoeff=0.0,
            renderer=pb.ER_TINY_RENDERER,
            flags=flags,
            physicsClientId=self._client,
        )
        colour = np.asarray(rgba, dtype=np.uint8).reshape(p.height_px, p.width_px, 4)
        grey = cv2.cvtColor(colour, cv2.COLOR_RGBA2GRAY)
        if not with_truth:
            return np.ascontiguousarray(grey), None, None
        depth_arr = np.asarray(depth, dtype=np.float64).reshape(p.height_px, p.width_px)
        seg_arr = np.asarray(seg, dtype=np.int64).reshape(p.height_px, p.width_px)
        return np.ascontiguousarray(grey), depth_arr, seg_arr
