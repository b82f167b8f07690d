"""``morca camera``'s sources and loop (gateway.camera): every bad input is a clear error
at start or a counted, reported failure, and a pair is never half stale."""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest

from gateway import stereo_wire
from gateway.camera.calibration import CalibrationError, save
from gateway.camera.cli import build_rectifier
from gateway.camera.rectify import Rectifier
from gateway.camera.service import CameraService
from gateway.camera.sources import CameraError, CapturePair, FolderPairs, PairSource, SideBySide
from gateway.config import load_config
from pilot.stereo_frame import CameraPose
from tests.support.stereo_calibrations import ideal_calibration

WIDTH, HEIGHT = 160, 120
HEAD = CameraPose(0.25, 0.035, 0.29, 0.0, 0.6, 0.0)


def image(value: int, width: int = WIDTH, height: int = HEIGHT) -> np.ndarray:
    rng = np.random.default_rng(value)
    return rng.integers(0, 256, (height, width), dtype=np.uint8)


def write_pairs(folder: Path, count: int) -> None:
    folder.mkdir(exist_ok=True)
    for i in range(count):
        cv2.imwrite(str(folder / f"left_{i:04d}.png"), image(2 * i))
        cv2.imwrite(str(folder / f"right_{i:04d}.png"), image(2 * i + 1))


def service(source: PairSource, payloads: list[bytes]) -> CameraService:
    return CameraService(
        source,
        Rectifier(ideal_calibration(), HEAD),
        payloads.append,
        period_s=0.01,
        max_skew_s=0.01,
    )


def drain(camera: CameraService) -> None:
    while camera.step():
        pass


def test_a_folder_of_pairs_is_published_in_order_with_the_calibration(tmp_path: Path) -> None:
    write_pairs(tmp_path, 3)
    payloads: list[bytes] = []
    camera = service(FolderPairs(tmp_path), payloads)
    drain(camera)
    frames = [stereo_wire.decode(p) for p in payloads]
    assert [f.cycle for f in frames] == [0, 1, 2]
    assert np.array_equal(frames[1].left, image(2))  # the ideal calibration is the identity
    assert np.array_equal(frames[1].right, image(3))
    assert frames[0].baseline_m == pytest.approx(0.07)
    assert frames[0].camera_pose == HEAD
    assert camera.stats.published == 3
    assert not camera.stats.failures


def test_a_corrupt_file_drops_its_pair_counted_and_the_next_pair_goes_on(tmp_path: Path) -> None:
    write_pairs(tmp_path, 3)
    (tmp_path / "right_0001.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    payloads: list[bytes] = []
    camera = service(FolderPairs(tmp_path), payloads)
    drain(camera)
    frames = [stereo_wire.decode(p) for p in payloads]
    assert len(frames) == 2
    assert np.array_equal(frames[1].left, image(4))  # pair 2, never left 1 with right 2
    assert np.array_equal(frames[1].right, image(5))
    assert camera.stats.failures == {"capture": 1}
    assert "right_0001.png: not a readable image" in camera.stats.last_error
    assert "dropped: 1 capture" in camera.stats.summary()


def test_unequal_sizes_and_another_resolution_are_counted(tmp_path: Path) -> None:
    write_pairs(tmp_path, 3)
    cv2.imwrite(str(tmp_path / "right_0000.png"), image(1, width=80))
    cv2.imwrite(str(tmp_path / "left_0002.png"), image(4, width=320, height=240))
    cv2.imwrite(str(tmp_path / "right_0002.png"), image(5, width=320, height=240))
    payloads: list[bytes] = []
    camera = service(FolderPairs(tmp_path), payloads)
    drain(camera)
    assert len(payloads) == 1
    assert camera.stats.failures == {"capture": 1, "rectify": 1}
    assert "the calibration is for 160x120" in camera.stats.last_error


def test_a_missing_folder_or_right_image_is_an_error_at_start(tmp_path: Path) -> None:
    with pytest.raises(CameraError, match="no such folder of image pairs"):
        FolderPairs(tmp_path / "nowhere")
    with pytest.raises(CameraError, match="no image pairs"):
        FolderPairs(tmp_path)
    write_pairs(tmp_path, 2)
    (tmp_path / "right_0001.png").unlink()
    with pytest.raises(CameraError, match=r"left_0001.png: its right image right_0001.png is"):
        FolderPairs(tmp_path)


def test_missing_devices_and_video_files_are_errors_at_start(tmp_path: Path) -> None:
    with pytest.raises(CameraError, match=r"left camera: no such device '/dev/video-morca-x'"):
        CapturePair("/dev/video-morca-x", "/dev/video-morca-y", devices=True)
    write_video(tmp_path / "left.avi", 2)
    with pytest.raises(CameraError, match=r"right camera: no such video file"):
        CapturePair(str(tmp_path / "left.avi"), str(tmp_path / "right.avi"), devices=False)
    with pytest.raises(CameraError, match=r"side-by-side camera: no such device"):
        SideBySide("/dev/video-morca-x", device=True)


def write_video(path: Path, frames: int, *, width: int = WIDTH, offset: int = 0) -> None:
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter.fourcc(*"MJPG"), 10.0, (width, HEIGHT), False
    )
    assert writer.isOpened()
    for i in range(frames):
        writer.write(np.full((HEIGHT, width), 40 + 10 * (i + offset), np.uint8))
    writer.release()


def test_one_camera_dead_is_counted_and_never_paired_with_a_stale_frame(tmp_path: Path) -> None:
    write_video(tmp_path / "left.avi", 5)
    write_video(tmp_path / "right.avi", 2, offset=9)  # the right camera dies after 2
    payloads: list[bytes] = []
    camera = service(
        CapturePair(str(tmp_path / "left.avi"), str(tmp_path / "right.avi"), devices=False),
        payloads,
    )
    drain(camera)
    assert len(payloads) == 2
    assert camera.stats.failures == {"capture": 3}
    assert "right camera" in camera.stats.last_error
    assert "grab failed" in camera.stats.last_error
    levels = [(int(f.left.mean()), int(f.right.mean())) for f in map(stereo_wire.decode, payloads)]
    # frame i of each camera: left 40 + 10 i, right 130 + 10 i (JPEG: within a few levels)
    assert levels == [pytest.approx((40, 130), abs=3), pytest.approx((50, 140), abs=3)]


def test_a_side_by_side_video_is_split_into_left_and_right(tmp_path: Path) -> None:
    path = tmp_path / "both.avi"
    writer = cv2.VideoWriter(
        str(path), cv2.VideoWriter.fourcc(*"MJPG"), 10.0, (2 * WIDTH, HEIGHT), False
    )
    both = np.hstack(
        (np.full((HEIGHT, WIDTH), 60, np.uint8), np.full((HEIGHT, WIDTH), 200, np.uint8))
    )
    writer.write(both)
    writer.release()
    payloads: list[bytes] = []
    drain(service(SideBySide(str(path), device=False), payloads))
    (frame,) = map(stereo_wire.decode, payloads)
    assert abs(float(frame.left[:, :100].mean()) - 60) < 3
    assert abs(float(frame.right[:, 60:].mean()) - 200) < 3


def test_exposures_too_far_apart_drop_the_pair(tmp_path: Path) -> None:
    write_video(tmp_path / "left.avi", 3)
    write_video(tmp_path / "right.avi", 3)
    ticks = itertools.count()
    clock = lambda: next(ticks) * 0.02  # noqa: E731 (each grab returns 20 ms after the last)
    source = CapturePair(
        str(tmp_path / "left.avi"), str(tmp_path / "right.avi"), devices=False, clock=clock
    )
    payloads: list[bytes] = []
    camera = service(source, payloads)
    drain(camera)
    assert payloads == []
    assert camera.stats.failures == {"skew": 3}
    assert "exposures +20.0 ms apart" in camera.stats.last_error
    assert camera.stats.max_skew_s == pytest.approx(0.02)


def test_a_calibration_for_another_resolution_is_refused_at_start(tmp_path: Path) -> None:
    save(ideal_calibration(320, 240), tmp_path / "stereo.yaml")
    config = load_config(
        None, overrides=[f"camera.calibration={tmp_path / 'stereo.yaml'}"], check_files=False
    )
    with pytest.raises(
        CalibrationError, match=r"calibrated for 320x240, camera.width_px/height_px say 640x480"
    ):
        build_rectifier(config)
