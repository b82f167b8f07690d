"""Stereo calibration (gateway.camera.calibration) on chessboard pairs synthesised by
projection with a known calibration (vcan_sim.plant.calibration_views): what it recovers,
what it refuses, and the YAML file it writes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from gateway.camera.calibration import (
    CalibrationError,
    Chessboard,
    StereoCalibration,
    calibrate,
    check,
    find_corners,
    load,
    save,
)
from gateway.camera.rectify import Rectifier, pose_rotation, rotation_pose
from pilot.stereo_frame import CameraPose
from vcan_sim.plant.calibration_views import PinholePair, chessboard_pairs

CAMERAS = PinholePair()
BOARD = Chessboard(9, 6, 0.03)
HEAD = CameraPose(0.25, 0.035, 0.29, 0.0, 0.6, 0.0)


@pytest.fixture(scope="module")
def pairs() -> list[tuple[np.ndarray, np.ndarray]]:
    return chessboard_pairs(CAMERAS, columns=9, rows=6, square_m=0.03, count=20, seed=3)


@pytest.fixture(scope="module")
def calibration(pairs: list[tuple[np.ndarray, np.ndarray]]) -> StereoCalibration:
    return calibrate(pairs, BOARD)


def test_calibration_recovers_focal_length_baseline_and_principal_point(
    calibration: StereoCalibration,
) -> None:
    for k in (calibration.k_left, calibration.k_right):
        assert k[0, 0] == pytest.approx(CAMERAS.fx_px, rel=0.01)
        assert k[1, 1] == pytest.approx(CAMERAS.fy_px, rel=0.01)
        assert abs(k[0, 2] - CAMERAS.cx_px) < 2.0
        assert abs(k[1, 2] - CAMERAS.cy_px) < 2.0
    assert calibration.baseline_m == pytest.approx(CAMERAS.baseline_m, rel=0.01)
    assert np.allclose(calibration.r, CAMERAS.right_rotation, atol=2e-3)
    assert calibration.rms_px < 0.3


def test_rectified_pair_shares_one_pinhole_and_the_true_baseline(
    calibration: StereoCalibration, pairs: list[tuple[np.ndarray, np.ndarray]]
) -> None:
    rectifier = Rectifier(calibration, HEAD)
    assert rectifier.baseline_m == pytest.approx(CAMERAS.baseline_m, rel=0.01)
    left, right = rectifier.rectify(*pairs[0])
    corners_l, corners_r = find_corners(left, BOARD), find_corners(right, BOARD)
    assert corners_l is not None
    assert corners_r is not None
    # rows are epipolar lines: a corner is on the same row in both images
    rows = corners_l.reshape(-1, 2)[:, 1] - corners_r.reshape(-1, 2)[:, 1]
    assert np.abs(rows).max() < 0.5


def test_the_published_pose_is_the_head_turned_by_the_rectifying_rotation(
    calibration: StereoCalibration,
) -> None:
    pose = Rectifier(calibration, HEAD).camera_pose
    assert (pose.x_m, pose.y_m, pose.z_m) == (HEAD.x_m, HEAD.y_m, HEAD.z_m)
    assert pose.pitch_rad == pytest.approx(HEAD.pitch_rad, abs=0.02)  # R1 is a few mrad
    back = rotation_pose(pose_rotation(HEAD), 0.0, 0.0, 0.0)
    assert (back.roll_rad, back.pitch_rad, back.yaw_rad) == pytest.approx((0.0, 0.6, 0.0))


def test_the_yaml_file_round_trips(calibration: StereoCalibration, tmp_path: Path) -> None:
    path = tmp_path / "stereo.yaml"
    save(calibration, path)
    assert "%YAML" in path.read_text().splitlines()[0]
    again = load(path)
    assert again.rms_px == pytest.approx(calibration.rms_px)
    assert np.allclose(again.k_left, calibration.k_left)
    assert np.allclose(again.t, calibration.t)
    assert (again.width_px, again.height_px) == (640, 480)


def test_too_few_boards_are_refused(pairs: list[tuple[np.ndarray, np.ndarray]]) -> None:
    blank = np.full_like(pairs[0][0], 128)
    with pytest.raises(CalibrationError, match=r"found in both images of 3 of 20 pairs"):
        calibrate([*pairs[:3], *[(blank, blank)] * 17], BOARD)


def test_a_board_of_other_dimensions_gives_an_implausible_baseline(
    pairs: list[tuple[np.ndarray, np.ndarray]],
) -> None:
    with pytest.raises(CalibrationError, match=r"baseline 0\.0120 m is outside"):
        calibrate(pairs, Chessboard(9, 6, 0.003))


def test_swapped_cameras_are_refused(pairs: list[tuple[np.ndarray, np.ndarray]]) -> None:
    with pytest.raises(CalibrationError, match="left and right are swapped"):
        calibrate([(right, left) for left, right in pairs], BOARD)


def test_unequal_sizes_are_refused(pairs: list[tuple[np.ndarray, np.ndarray]]) -> None:
    left, right = pairs[1]
    with pytest.raises(CalibrationError, match=r"pair 1: right image is 320x480"):
        calibrate([pairs[0], (left, right[:, :320])], BOARD)


def test_a_large_reprojection_error_is_refused(calibration: StereoCalibration) -> None:
    with pytest.raises(CalibrationError, match=r"reprojection error 2\.500 px is above 1\.0 px"):
        check(dataclasses.replace(calibration, rms_px=2.5))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("not yaml at all: [", "not an OpenCV calibration file"),
        ("%YAML:1.0\n---\nimage_width: 640\n", "image_height is missing"),
    ],
)
def test_a_corrupt_calibration_file_is_one_clear_error(
    tmp_path: Path, text: str, message: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(CalibrationError, match=message):
        load(path)


def test_a_missing_calibration_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(CalibrationError, match=r"no\.yaml: no such calibration file"):
        load(tmp_path / "no.yaml")
