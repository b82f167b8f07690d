"""``morca camera`` as a process: it publishes a folder of pairs on a real zenoh session
with exposure stamps on the pilot's clock (CLOCK_MONOTONIC); ``calibrate`` writes the
YAML file from chessboard pairs; ``check`` draws the epipolar lines and prints the
occupancy; bad inputs are one line and the documented exit status."""

from __future__ import annotations

import itertools
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import zenoh

from gateway import stereo_wire
from gateway.camera.calibration import load, save
from tests.support.stereo_calibrations import ideal_calibration
from tests.support.waiting import wait_until
from vcan_sim.harness.rig import free_zenoh_endpoint
from vcan_sim.plant.calibration_views import PinholePair, chessboard_pairs

MORCA = [sys.executable, "-m", "gateway.cli"]
WIDTH, HEIGHT = 160, 120


def morca(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*MORCA, *args], capture_output=True, text=True, timeout=timeout_s, check=False
    )


def camera_config(tmp_path: Path, endpoint: str, *, pairs: int, period_s: float) -> Path:
    folder = tmp_path / "pairs"
    folder.mkdir()
    rng = np.random.default_rng(0)
    for i in range(pairs):
        for side in ("left", "right"):
            image = rng.integers(0, 256, (HEIGHT, WIDTH), dtype=np.uint8)
            cv2.imwrite(str(folder / f"{side}_{i:03d}.png"), image)
    save(ideal_calibration(), tmp_path / "stereo.yaml")
    config = tmp_path / "pilot.toml"
    config.write_text(
        "[rover]\nid = 'camtest'\n[camera]\nsource = 'folder'\n"
        f"left = '{folder}'\nwidth_px = {WIDTH}\nheight_px = {HEIGHT}\n"
        f"period_s = {period_s}\ncalibration = '{tmp_path / 'stereo.yaml'}'\n"
        f"connect = ['{endpoint}']\n"
    )
    return config


def test_the_camera_publishes_stamped_pairs_on_zenoh(tmp_path: Path) -> None:
    endpoint = free_zenoh_endpoint()
    config = camera_config(tmp_path, endpoint, pairs=40, period_s=0.1)
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", f'["{endpoint}"]')
    payloads: list[bytes] = []
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        with lock:
            payloads.append(bytes(sample.payload.to_bytes()))

    with zenoh.open(conf) as session:
        session.declare_subscriber(stereo_wire.stereo_key("camtest"), on_sample)
        before_s = time.monotonic()
        done = morca("camera", "--config", str(config))
        after_s = time.monotonic()
        wait_until(lambda: len(payloads) > 0, timeout_s=5.0, what="a stereo frame")
    assert done.returncode == 0, done.stderr
    assert "40 pairs captured, 40 published; max skew 0.0 ms" in done.stderr
    with lock:
        frames = [stereo_wire.decode(p) for p in payloads]
    cycles = [f.cycle for f in frames]
    assert cycles == sorted(cycles)
    assert cycles[-1] == 39  # the last pair is the folder's last, numbered from 0
    # the exposure stamps are on this machine's CLOCK_MONOTONIC, the pilot's clock
    assert all(before_s <= f.stamp_s <= after_s for f in frames)
    assert all(b.stamp_s > a.stamp_s for a, b in itertools.pairwise(frames))


def test_check_writes_the_epipolar_png_and_prints_the_occupancy(tmp_path: Path) -> None:
    config = camera_config(tmp_path, free_zenoh_endpoint(), pairs=1, period_s=1.0)
    out = tmp_path / "check.png"
    done = morca("camera", "check", "--config", str(config), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "occupancy (far row first, left to right):" in done.stdout
    png = cv2.imread(str(out))
    assert png is not None
    assert png.shape == (HEIGHT, 2 * WIDTH, 3)
    assert (png[12, :, 1] == 200).all()  # an epipolar line across both images


def test_calibrate_writes_the_yaml_and_refuses_bad_input(tmp_path: Path) -> None:
    folder = tmp_path / "boards"
    folder.mkdir()
    for i, (left, right) in enumerate(chessboard_pairs(PinholePair(), count=12, seed=9)):
        cv2.imwrite(str(folder / f"left_{i:02d}.png"), left)
        cv2.imwrite(str(folder / f"right_{i:02d}.png"), right)
    out = tmp_path / "stereo.yaml"
    done = morca(
        "camera",
        "calibrate",
        str(folder),
        "--out",
        str(out),
        "--board",
        "9x6",
        "--square-m",
        "0.03",
    )
    assert done.returncode == 0, done.stderr
    assert "12 pairs, RMS" in done.stdout
    assert abs(load(out).baseline_m - PinholePair().baseline_m) < 0.01 * PinholePair().baseline_m
    wrong = morca(
        "camera", "calibrate", str(folder), "--out", str(tmp_path / "x.yaml"), "--board", "8x6"
    )
    assert wrong.returncode == 2
    assert wrong.stderr.count("\n") == 1
    assert "the board (8x6 inner corners) was found in both images of 0 of 12 pairs" in wrong.stderr


def test_bad_configuration_and_sources_are_one_line_with_their_exit_status(tmp_path: Path) -> None:
    config = camera_config(tmp_path, free_zenoh_endpoint(), pairs=1, period_s=1.0)
    typo = morca("camera", "--config", str(config), "--set", "camera.perod_s=1")
    assert typo.returncode == 2
    assert "morca camera: camera.perod_s: unknown key (did you mean 'period_s'?)" in typo.stderr
    size = morca("camera", "--config", str(config), "--set", "camera.width_px=640")
    assert size.returncode == 2
    assert (
        f"calibrated for {WIDTH}x{HEIGHT}, camera.width_px/height_px say 640x{HEIGHT}"
        in size.stderr
    )
    device = morca(
        "camera",
        "--config",
        str(config),
        "--set",
        'camera.source="v4l2"',
        "--set",
        'camera.left="/dev/video-morca-none"',
    )
    assert device.returncode == 1
    assert (
        "morca camera: cannot start: left camera: no such device '/dev/video-morca-none'"
        in device.stderr
    )
