"""``morca camera``: rectification, capture → publish and calibration, on this machine.

- ``camera_rectify_640x480_ms_median``: ``Rectifier.rectify`` of a 640×480 pair (two
  ``cv2.remap`` with tables made once from a calibration of synthetic chessboard pairs).
  Baseline, interleaved: ``cv2.undistort`` of both images (tables recomputed per call).
  ``_min`` is the fastest pair (the machine's noise left out), ``_cpu_ms`` the process
  CPU time per pair (OpenCV's worker threads included).
- ``camera_publish_ms_median``: a pair's time from capture to publication beyond the
  capture itself (skew check, rectify, stereo wire encode, zenoh ``put`` on a real
  session to a subscriber over loopback TCP), the folder source of 640×480 PNGs.
  Baseline: the capture itself (two PNG reads), the same pairs.
- ``camera_calibrate_20_pairs_s``: ``calibrate`` from 20 synthetic pairs. Baseline: the
  corner search alone on the same 40 images.
"""

from __future__ import annotations

import json
import socket
import tempfile
import threading
import time
from pathlib import Path

import cv2
import zenoh

from gateway.camera.calibration import Chessboard, calibrate, find_corners
from gateway.camera.rectify import Rectifier
from gateway.camera.service import CameraService
from gateway.camera.sources import FolderPairs
from pilot.stereo_frame import CameraPose
from scripts.benches.figure import Figure, median_ms
from vcan_sim.plant.calibration_views import PinholePair, chessboard_pairs

BOARD = Chessboard(9, 6, 0.03)
HEAD = CameraPose(0.25, 0.035, 0.29, 0.0, 0.63, 0.0)
RECTIFY_RUNS = 200
PUBLISH_PAIRS = 60


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def _session_config(*, listen: str = "", connect: str = "") -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([listen] if listen else []))
    conf.insert_json5("connect/endpoints", json.dumps([connect] if connect else []))
    return conf


def run() -> list[Figure]:
    pairs = chessboard_pairs(PinholePair(), count=20, seed=5)
    t0 = time.perf_counter()
    calibration = calibrate(pairs, BOARD)
    calibrate_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for left, right in pairs:
        find_corners(left, BOARD)
        find_corners(right, BOARD)
    corners_s = time.perf_counter() - t0

    rectifier = Rectifier(calibration, HEAD)
    c = calibration
    rectify_ms, undistort_ms = [], []
    rectify_cpu_s = 0.0
    for k in range(RECTIFY_RUNS):
        left, right = pairs[k % len(pairs)]
        c0 = time.process_time()
        t0 = time.perf_counter()
        rectifier.rectify(left, right)
        t1 = time.perf_counter()
        rectify_cpu_s += time.process_time() - c0
        cv2.undistort(left, c.k_left, c.d_left)
        cv2.undistort(right, c.k_right, c.d_right)
        t2 = time.perf_counter()
        rectify_ms.append((t1 - t0) * 1e3)
        undistort_ms.append((t2 - t1) * 1e3)

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for i in range(PUBLISH_PAIRS):
            left, right = pairs[i % len(pairs)]
            cv2.imwrite(str(folder / f"left_{i:04d}.png"), left)
            cv2.imwrite(str(folder / f"right_{i:04d}.png"), right)
        endpoint = f"tcp/127.0.0.1:{_free_port()}"
        received: list[int] = []
        with (
            zenoh.open(_session_config(listen=endpoint)) as listener,
            zenoh.open(_session_config(connect=endpoint)) as session,
        ):
            listener.declare_subscriber(
                "rover/bench/stereo", lambda sample: received.append(len(sample.payload))
            )
            publisher = session.declare_publisher(
                "rover/bench/stereo", congestion_control=zenoh.CongestionControl.DROP
            )
            capture_ms: list[float] = []
            capture = FolderPairs(folder)
            for _ in range(PUBLISH_PAIRS):
                t0 = time.perf_counter()
                capture.read()
                capture_ms.append((time.perf_counter() - t0) * 1e3)
            source = FolderPairs(folder)
            camera = CameraService(source, rectifier, publisher.put, period_s=0.0, max_skew_s=0.01)
            camera.run(threading.Event())
    publish_ms = [s * 1e3 for s in camera.stats.process_s]
    return [
        median_ms(
            "camera_rectify_640x480_ms_median",
            rectify_ms,
            target="<= 3 ms",
            baseline_ms=undistort_ms,
            baseline_name="cv2.undistort of both images (tables per call)",
        ),
        Figure(
            name="camera_rectify_640x480_ms_min",
            value=min(rectify_ms),
            unit="ms",
            target="",
            baseline=min(undistort_ms),
            baseline_name="cv2.undistort of both images, fastest",
        ),
        Figure(
            name="camera_rectify_640x480_cpu_ms",
            value=rectify_cpu_s / RECTIFY_RUNS * 1e3,
            unit="ms",
            target="",
        ),
        median_ms(
            "camera_publish_ms_median",
            publish_ms,
            target="<= 10 ms beyond the capture",
            baseline_ms=capture_ms,
            baseline_name="the capture itself: two 640x480 PNG reads",
        ),
        Figure(
            name="camera_calibrate_20_pairs_s",
            value=calibrate_s,
            unit="s",
            target="<= 10 s",
            baseline=corners_s,
            baseline_name="corner search alone on the 40 images",
        ),
    ]
