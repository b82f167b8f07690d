"""The plant's rendered scenes through ``morca camera``: each rectified view of the plant is
turned into what two slightly misaligned cameras would have seen (``raw_view``), written as
image files with the matching calibration, and fed through the camera's folder source,
rectifier and stereo wire; the pilot's mapper must find the same 3×3 occupancy as on the
plant's own frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from gateway import stereo_wire
from gateway.camera.calibration import StereoCalibration
from gateway.camera.rectify import Rectifier, pose_rotation, rotation_pose
from gateway.camera.service import CameraService
from gateway.camera.sources import FolderPairs
from pilot.elevation import ElevationMapper
from pilot.stereo_frame import StereoFrame
from vcan_sim.plant.calibration_views import raw_view, rotation_xyz
from vcan_sim.plant.rover_model import RoverModel
from vcan_sim.scenarios.reader import parse_scenario

pytestmark = pytest.mark.sim

SCENES = {
    "left-near, right-far": [(0.95, 0.35), (1.35, -0.3)],
    "centre": [(1.05, 0.0)],
    "none": [],
}
Q_LEFT = rotation_xyz(0.010, -0.015, 0.005)
Q_RIGHT = rotation_xyz(-0.008, 0.012, -0.006)
OPTICAL_TO_ALIGNED = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def scene_text(rocks: list[tuple[float, float]]) -> str:
    text = 'name = "camera"\nseed = 1\n[start]\nx_m = 0.0\ny_m = 0.0\nheading_deg = 0.0\n'
    for i, (x, y) in enumerate(rocks):
        text += (
            f'[[rocks]]\nname = "r{i}"\nshape = "boulder"\nx_m = {x}\ny_m = {y}\n'
            "size_m = [0.22, 0.22, 0.18]\n"
        )
    return text + '[[mission]]\ncommand = "MOVE_TO"\nx_m = 3.0\ny_m = 0.0\n'


def plant_frame(rocks: list[tuple[float, float]]) -> StereoFrame:
    scenario = parse_scenario(scene_text(rocks))
    with RoverModel.create(scenario) as model:
        return model.render_stereo(cycle=0, stamp_s=0.0)


def raw_rig(frame: StereoFrame) -> tuple[StereoCalibration, np.ndarray, np.ndarray, object]:
    """The calibration, raw images and head pose of two cameras turned by Q_LEFT, Q_RIGHT."""
    k_in = frame.intrinsics
    k = np.array([[k_in.fx_px, 0, k_in.cx_px], [0, k_in.fy_px, k_in.cy_px], [0, 0, 1.0]])
    calibration = StereoCalibration(
        width_px=k_in.width_px,
        height_px=k_in.height_px,
        k_left=k,
        d_left=np.zeros((1, 5)),
        k_right=k.copy(),
        d_right=np.zeros((1, 5)),
        r=Q_RIGHT @ Q_LEFT.T,
        t=(Q_RIGHT @ np.array([-frame.baseline_m, 0.0, 0.0])).reshape(3, 1),
        rms_px=0.1,
    )
    pose = frame.camera_pose
    head = pose_rotation(pose) @ OPTICAL_TO_ALIGNED @ Q_LEFT.T @ OPTICAL_TO_ALIGNED.T
    head_pose = rotation_pose(head, pose.x_m, pose.y_m, pose.z_m)
    return (
        calibration,
        raw_view(frame.left, k, Q_LEFT),
        raw_view(frame.right, k, Q_RIGHT),
        head_pose,
    )


def test_plant_scenes_through_the_camera_give_the_plants_occupancy(tmp_path: Path) -> None:
    mapper = ElevationMapper()
    folder = tmp_path / "pairs"
    folder.mkdir()
    expected = []
    calibration = head = None
    for i, rocks in enumerate(SCENES.values()):
        frame = plant_frame(rocks)
        expected.append(mapper.process(frame).occupied)
        calibration, left, right, head = raw_rig(frame)
        cv2.imwrite(str(folder / f"left_{i:02d}.png"), left)
        cv2.imwrite(str(folder / f"right_{i:02d}.png"), right)
    assert calibration is not None
    payloads: list[bytes] = []
    camera = CameraService(
        FolderPairs(folder),
        Rectifier(calibration, head),  # type: ignore[arg-type]
        payloads.append,
        period_s=0.01,
        max_skew_s=0.01,
    )
    while camera.step():
        pass
    assert camera.stats.published == len(SCENES)
    got = [mapper.process(stereo_wire.decode(p)).occupied for p in payloads]
    for name, want, have in zip(SCENES, expected, got, strict=True):
        assert np.array_equal(have, want), (
            f"{name}: camera {have.tolist()} != plant {want.tolist()}"
        )
    assert expected[0].sum() >= 2
    assert expected[1].any()
    assert not expected[2].any()
