"""Stereo calibrations the camera tests know exactly."""

from __future__ import annotations

import numpy as np

from gateway.camera.calibration import StereoCalibration


def ideal_calibration(width: int = 160, height: int = 120) -> StereoCalibration:
    """Two parallel, distortion-free cameras 7 cm apart (the plant's kind)."""
    k = np.array([[150.0, 0.0, (width - 1) / 2], [0.0, 150.0, (height - 1) / 2], [0.0, 0.0, 1.0]])
    return StereoCalibration(
        width_px=width,
        height_px=height,
        k_left=k,
        d_left=np.zeros((1, 5)),
        k_right=k.copy(),
        d_right=np.zeros((1, 5)),
        r=np.eye(3),
        t=np.array([[-0.07], [0.0], [0.0]]),
        rms_px=0.1,
    )
