"""The rendered hazard stereo pair (vcan_sim/plant/cameras.py) supports stereo matching: OpenCV
SGBM disparities agree with the renderer's true depth, and the frame's calibration is the
one the parameters document."""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt
import pytest

from gateway.stereo_wire import decode, encode
from vcan_sim.plant.params import DEFAULT_PARAMS
from vcan_sim.plant.rover_model import RoverModel
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim

NUM_DISPARITIES = 64
CAMERA = DEFAULT_PARAMS.camera


def sgbm_depth(
    left: npt.NDArray[np.uint8], right: npt.NDArray[np.uint8]
) -> npt.NDArray[np.float64]:
    """Depth along the optical axis from OpenCV SGBM (3-way, block 5, 64 disparities, the
    pilot's settings), on images padded on the left as the pilot does so the left border
    keeps its matches; NaN where SGBM finds no disparity."""
    matcher = cv2.StereoSGBM.create(
        minDisparity=0,
        numDisparities=NUM_DISPARITIES,
        blockSize=5,
        P1=8 * 25,
        P2=32 * 25,
        uniquenessRatio=10,
        speckleWindowSize=50,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    pad = NUM_DISPARITIES
    padded = [cv2.copyMakeBorder(i, 0, 0, pad, 0, cv2.BORDER_REPLICATE) for i in (left, right)]
    raw = np.asarray(matcher.compute(padded[0], padded[1]))[:, pad:]
    disparity = raw.astype(np.float64) / 16.0
    with np.errstate(divide="ignore"):
        depth = np.asarray(CAMERA.fx_px * CAMERA.baseline_m / disparity, dtype=np.float64)
    depth[disparity <= 0] = np.nan
    return depth


def ground_distance_ahead_m(depth: npt.NDArray[np.float32]) -> npt.NDArray[np.float64]:
    """Horizontal distance ahead of the camera of each pixel's true point (level rover)."""
    height, width = depth.shape
    _, v = np.meshgrid(np.arange(width), np.arange(height))
    y_down = (v - CAMERA.cy_px) / CAMERA.fy_px * depth  # optical y (down)
    pitch = CAMERA.pitch_rad
    return np.asarray(depth * math.cos(pitch) - y_down * math.sin(pitch), dtype=np.float64)


def check_against_truth(model: RoverModel) -> float:
    """Fraction of eligible terrain pixels whose SGBM depth is within 5 % of the truth.

    Eligible: the pixel sees the ground within 1.5 m ahead of the camera, and its true
    match lies inside the right image (column >= true disparity): no matcher can find a
    point the other camera does not see.
    """
    truth = model.render_stereo_truth(cycle=7, stamp_s=1.0)
    depth = sgbm_depth(truth.frame.left, truth.frame.right)
    true_disparity = CAMERA.fx_px * CAMERA.baseline_m / truth.depth_m
    columns = np.arange(CAMERA.width_px)[None, :]
    eligible = (
        truth.terrain_mask
        & (ground_distance_ahead_m(truth.depth_m) <= 1.5)
        & (columns >= true_disparity)
    )
    assert eligible.sum() > 0.5 * eligible.size  # the ground fills most of the view
    error = np.abs(depth - truth.depth_m) / truth.depth_m
    good = eligible & (error <= 0.05)
    return float(good.sum() / eligible.sum())


def test_disparities_match_true_depth_on_flat_ground() -> None:
    with RoverModel.create(load_scenario("fig11")) as model:
        assert check_against_truth(model) >= 0.80


def test_disparities_match_true_depth_among_rocks_on_rough_ground() -> None:
    with RoverModel.create(load_scenario("marsyard")) as model:
        for i in range(6):
            model.set_wheel_velocity(i, target_rad_s=0.1 / 0.065, max_torque_nm=6.0)
        for _ in range(150):  # 3 s: rocks of the field in view
            model.step(0.02)
        truth = model.render_stereo_truth(cycle=0, stamp_s=0.0)
        assert truth.rock_mask.sum() > 200  # a rock is in the picture
        assert check_against_truth(model) >= 0.80


def test_frame_carries_the_documented_calibration_and_texture() -> None:
    with RoverModel.create(load_scenario("fig13")) as model:
        frame = model.render_stereo(cycle=41, stamp_s=0.82)
        again = model.render_stereo(cycle=41, stamp_s=0.82)
    assert (frame.cycle, frame.stamp_s) == (41, 0.82)
    k = frame.intrinsics
    assert (k.width_px, k.height_px) == (320, 240)
    assert (k.cx_px, k.cy_px) == (159.5, 119.5)
    assert k.fx_px == pytest.approx(120 / math.tan(math.radians(32)))  # 64° vertical field
    assert frame.baseline_m == CAMERA.baseline_m
    pose = frame.camera_pose
    assert (pose.x_m, pose.y_m, pose.z_m) == (CAMERA.x_m, CAMERA.y_m, CAMERA.z_m)
    assert pose.pitch_rad == pytest.approx(math.radians(36))
    for image in (frame.left, frame.right):
        assert image.shape == (240, 320)
        assert image.dtype == np.uint8
        assert image.std() > 20  # textured, not flat grey
    assert not np.array_equal(frame.left, frame.right)
    np.testing.assert_array_equal(frame.left, again.left)  # rendering is deterministic
    back = decode(encode(frame))  # and it travels over the wire unchanged
    np.testing.assert_array_equal(back.right, frame.right)


def test_only_ground_near_the_view_is_drawn() -> None:
    """Tiles exist only around the view (render cost must not grow with the map)."""
    with RoverModel.create(load_scenario("fig13")) as model:
        terrain = model.terrain
        terrain.prepare_view(1.0, 0.0)
        near_start = terrain.drawn_tiles
        terrain.prepare_view(60.0, 0.0)
        far_along = terrain.drawn_tiles
        frame = model.render_stereo(cycle=0, stamp_s=0.0)  # back at the rover
    assert 0 < len(near_start) <= 25
    assert 0 < len(far_along) <= 25
    assert not near_start & far_along
    assert frame.left.std() > 20
