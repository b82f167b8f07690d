"""``morca camera``: stereo from real cameras to ``rover/<id>/stereo`` (docs/camera.md).

- ``morca camera [--config FILE] [--set KEY=VALUE]``: capture, rectify and publish at
  ``camera.period_s`` until SIGTERM (or a file source's end); the counts at exit.
- ``morca camera calibrate FOLDER --out FILE``: stereo calibration from chessboard pairs.
- ``morca camera check [--config FILE] --out PNG``: one rectified pair with epipolar
  lines, and the occupancy the pilot would compute from it.

Every bad input is one line and exit status 2 (configuration, calibration) or 1 (a
source that cannot be opened).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from types import FrameType

import cv2
import numpy as np
import zenoh

from gateway import stereo_wire
from gateway.camera.calibration import (
    MAX_RMS_PX,
    CalibrationError,
    Chessboard,
    calibrate,
    load,
    save,
)
from gateway.camera.rectify import Rectifier
from gateway.camera.service import CameraService
from gateway.camera.sources import (
    CameraError,
    CapturePair,
    EndOfSource,
    FolderPairs,
    FrameError,
    PairSource,
    SideBySide,
    folder_pairs,
)
from gateway.config import CameraSection, ConfigError, ServiceConfig, ZenohSection, load_config
from gateway.sd_notify import Notifier
from gateway.zenoh_link import session_config
from pilot.elevation import ElevationMapper
from pilot.stereo_frame import CameraPose

log = logging.getLogger(__name__)
_NAME = "morca camera"


def open_source(section: CameraSection) -> PairSource:
    """The configured source; CameraError if it cannot be opened."""
    size = (section.width_px, section.height_px)
    if section.source == "folder":
        return FolderPairs(Path(section.left))
    if section.source == "side_by_side":
        return SideBySide(section.left, device=True, size=size)
    return CapturePair(section.left, section.right, devices=section.source == "v4l2", size=size)


def head_pose(config: ServiceConfig) -> CameraPose:
    """The stereo head's pose in the body frame (``rover.geometry.stereo_*``)."""
    g = config.rover.geometry
    return CameraPose(
        g.stereo_x_m,
        g.stereo_y_m,
        g.stereo_z_m,
        g.stereo_roll_rad,
        g.stereo_pitch_rad,
        g.stereo_yaw_rad,
    )


def build_rectifier(config: ServiceConfig) -> Rectifier:
    """The rectifier of ``camera.calibration``; CalibrationError if it does not fit."""
    section = config.camera
    calibration = load(Path(section.calibration))
    size = (section.width_px, section.height_px)
    if (calibration.width_px, calibration.height_px) != size:
        raise CalibrationError(
            f"{section.calibration}: calibrated for {calibration.width_px}x"
            f"{calibration.height_px}, camera.width_px/height_px say {size[0]}x{size[1]}"
        )
    return Rectifier(calibration, head_pose(config))


def _load(path: Path | None, overrides: list[str]) -> ServiceConfig | None:
    try:
        return load_config(path, overrides=overrides, check_files=False)
    except ConfigError as exc:
        for problem in exc.problems:
            print(f"{_NAME}: {problem}", file=sys.stderr)
        return None


def _run_service(args: argparse.Namespace) -> int:
    config = _load(args.config, args.set)
    if config is None:
        return 2
    try:
        rectifier = build_rectifier(config)
    except CalibrationError as exc:
        print(f"{_NAME}: camera.calibration: {exc}", file=sys.stderr)
        return 2
    try:
        source = open_source(config.camera)
    except CameraError as exc:
        print(f"{_NAME}: cannot start: {exc}", file=sys.stderr)
        return 1
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    zenoh_section = ZenohSection(
        mode="peer",
        listen=(),
        connect=config.camera.connect,
        config_file=config.camera.zenoh_config_file,
    )
    try:
        session = zenoh.open(session_config(zenoh_section))
    except zenoh.ZError as exc:
        source.close()
        print(f"{_NAME}: cannot start: zenoh: {exc}", file=sys.stderr)
        return 1
    notifier = Notifier()
    try:
        publisher = session.declare_publisher(
            stereo_wire.stereo_key(config.rover.id),
            congestion_control=zenoh.CongestionControl.DROP,
        )
        service = CameraService(
            source,
            rectifier,
            publisher.put,
            period_s=config.camera.period_s,
            max_skew_s=config.camera.max_skew_s,
        )
        key = stereo_wire.stereo_key(config.rover.id)
        log.info("publishing %s on %s", source.description, key)
        notifier.ready(f"publishing {source.description}")
        service.run(stop, max_pairs=args.max_pairs, on_step=notifier.watchdog)
        notifier.stopping(service.stats.summary())
        print(f"{_NAME}: {service.stats.summary()}", file=sys.stderr)
    finally:
        source.close()
        session.close()
        notifier.close()
    return 0


def _run_calibrate(args: argparse.Namespace) -> int:
    try:
        columns, rows = (int(v) for v in args.board.lower().split("x"))
    except ValueError:
        print(
            f"{_NAME} calibrate: --board {args.board!r}: expected COLUMNSxROWS, e.g. 9x6",
            file=sys.stderr,
        )
        return 2
    try:
        paths = folder_pairs(args.folder)
        pairs = []
        for left, right in paths:
            images = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in (left, right)]
            if images[0] is None or images[1] is None:
                raise CalibrationError(f"{left.name} + {right.name}: not readable images")
            pairs.append((np.asarray(images[0], np.uint8), np.asarray(images[1], np.uint8)))
        board = Chessboard(columns, rows, args.square_m)
        calibration = calibrate(pairs, board, max_rms_px=args.max_rms_px)
        save(calibration, args.out)
    except (CameraError, CalibrationError) as exc:
        print(f"{_NAME} calibrate: {exc}", file=sys.stderr)
        return 2
    k = calibration.k_left
    print(
        f"{_NAME} calibrate: {args.out}: {len(pairs)} pairs, RMS {calibration.rms_px:.3f} px, "
        f"fx {k[0, 0]:.1f} px, baseline {calibration.baseline_m * 1000:.1f} mm"
    )
    return 0


def epipolar_png(left: np.ndarray, right: np.ndarray, *, every_px: int = 24) -> np.ndarray:
    """The rectified pair side by side with horizontal epipolar lines every ``every_px``."""
    both = cv2.cvtColor(np.hstack((left, right)), cv2.COLOR_GRAY2BGR)
    for y in range(every_px // 2, both.shape[0], every_px):
        cv2.line(both, (0, y), (both.shape[1] - 1, y), (0, 200, 0), 1)
    return np.asarray(both)


def _run_check(args: argparse.Namespace) -> int:
    config = _load(args.config, args.set)
    if config is None:
        return 2
    try:
        rectifier = build_rectifier(config)
        source = open_source(config.camera)
    except CalibrationError as exc:
        print(f"{_NAME} check: camera.calibration: {exc}", file=sys.stderr)
        return 2
    except CameraError as exc:
        print(f"{_NAME} check: {exc}", file=sys.stderr)
        return 1
    try:
        pair = source.read()
        frame = rectifier.frame(pair.left, pair.right, cycle=0, stamp_s=pair.stamp_s)
    except (FrameError, EndOfSource, CalibrationError) as exc:
        print(f"{_NAME} check: no pair: {exc or 'the source is empty'}", file=sys.stderr)
        return 1
    finally:
        source.close()
    cv2.imwrite(str(args.out), epipolar_png(frame.left, frame.right))
    elevation = ElevationMapper().process(frame)
    print(f"{_NAME} check: {args.out}: rectified pair, skew {pair.skew_s * 1000:.1f} ms")
    print(
        f"valid disparity {elevation.valid_disparity_fraction:.0%}; occupancy "
        "(far row first, left to right):"
    )
    for row in elevation.occupied[::-1]:
        print("  " + " ".join("X" if cell else "." for cell in row))
    return 0


def configure(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """Publish rectified stereo pairs from real cameras; calibrate and check them."""

    def config_args(p: argparse.ArgumentParser) -> None:
        p.add_argument("--config", type=Path, metavar="FILE", help="the rover's TOML configuration")
        p.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="KEY=VALUE",
            help="override a key, e.g. --set camera.source=folder",
        )

    config_args(parser)
    parser.add_argument("--max-pairs", type=int, help="stop after this many captures (tests)")
    sub = parser.add_subparsers(dest="camera_command", metavar="ACTION")
    cal = sub.add_parser("calibrate", help="stereo calibration from chessboard image pairs")
    cal.add_argument("folder", type=Path, help="folder of left_*.png / right_*.png pairs")
    cal.add_argument("--out", type=Path, required=True, help="the OpenCV YAML file to write")
    cal.add_argument("--board", default="9x6", help="inner corners, COLUMNSxROWS (9x6)")
    cal.add_argument("--square-m", type=float, default=0.025, help="square size in m (0.025)")
    cal.add_argument(
        "--max-rms-px",
        type=float,
        default=MAX_RMS_PX,
        help=f"refuse a calibration above this error ({MAX_RMS_PX} px)",
    )
    check = sub.add_parser("check", help="a rectified pair with epipolar lines, and its occupancy")
    config_args(check)
    check.add_argument("--out", type=Path, required=True, help="the PNG to write")

    def run(args: argparse.Namespace) -> int:
        if args.camera_command == "calibrate":
            return _run_calibrate(args)
        if args.camera_command == "check":
            return _run_check(args)
        return _run_service(args)

    return run


__all__ = ["build_rectifier", "configure", "epipolar_png", "head_pose", "open_source"]
