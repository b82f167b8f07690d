"""``[camera]``: ``morca camera``'s source, calibration and period."""

from __future__ import annotations

from dataclasses import dataclass

from gateway.config.key import config_key


@dataclass(frozen=True)
class CameraSection:
    """``morca camera``: the stereo source, its calibration and period (docs/camera.md)."""

    source: str = config_key(
        "v4l2",
        "v4l2 (two devices), side_by_side (one device), video (two files), folder (image pairs)",
        choices=("v4l2", "side_by_side", "video", "folder"),
    )
    left: str = config_key(
        "/dev/video0", "left device or video file; the device (side_by_side) or folder (folder)"
    )
    right: str = config_key("/dev/video2", "right device or video file (v4l2, video)")
    width_px: int = config_key(
        640, "image width of one camera (devices are set to it)", min_value=16, max_value=4096
    )
    height_px: int = config_key(480, "image height of one camera", min_value=16, max_value=4096)
    period_s: float = config_key(
        2.0, "publish one pair this often", min_value=0.01, max_value=600.0
    )
    max_skew_s: float = config_key(
        0.01, "drop a pair whose two exposures are further apart", min_value=0.0, max_value=1.0
    )
    calibration: str = config_key(
        "/etc/morca/stereo.yaml", "the stereo calibration (morca camera calibrate)"
    )
    connect: tuple[str, ...] = config_key(
        ("tcp/127.0.0.1:7447",), "zenoh endpoints to connect to (the pilot listens there)"
    )
    zenoh_config_file: str = config_key(
        "",
        "zenoh JSON5 file of the camera's session: its `camera` user (docs/security.md); "
        "empty: none",
    )
