"""Stereo elevation map: one 320×240 pair → 3×3 occupancy, on this machine.

Measured: ``pilot.elevation.ElevationMapper.process`` (validation, left-padded StereoSGBM,
3-D points in the body frame, robust ground plane, fine grid, 3×3 cells, nearest obstacle)
on the plant's own pairs (the rover's cameras at the start of fig11, fig13, marsyard and
slope: flat ground, rocks, a rough yard, a ramp), alternating between the frames.

Baseline, in the same run and interleaved with it: the raw OpenCV ``StereoSGBM.compute``
with the same matching parameters on the same unpadded pairs: the matching cost that any
pipeline pays, so the ratio shows what padding, reprojection and gridding add on top.
"""

from __future__ import annotations

import time

import cv2

from pilot.elevation import ElevationMapper, ElevationParams
from pilot.stereo_frame import StereoFrame
from scripts.benches.figure import Figure, median_ms
from vcan_sim.plant.rover_model import RoverModel
from vcan_sim.scenarios.reader import load_scenario

FRAMES = 200
WARMUP = 10


SCENARIOS = ("fig11", "fig13", "marsyard", "slope")


def _frames() -> list[StereoFrame]:
    frames = []
    for name in SCENARIOS:
        with RoverModel.create(load_scenario(name)) as model:
            frames.append(model.render_stereo(cycle=0, stamp_s=0.0))
    return frames


def _raw_sgbm(params: ElevationParams) -> cv2.StereoSGBM:
    block = params.block_size_px
    return cv2.StereoSGBM.create(
        minDisparity=0,
        numDisparities=params.num_disparities_px,
        blockSize=block,
        P1=8 * block * block,
        P2=32 * block * block,
        disp12MaxDiff=params.disp12_max_diff_px,
        uniquenessRatio=params.uniqueness_ratio_pct,
        speckleWindowSize=params.speckle_window_px,
        speckleRange=params.speckle_range_px,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )


def run() -> list[Figure]:
    frames = _frames()
    mapper = ElevationMapper()
    sgbm = _raw_sgbm(mapper.params)
    pipeline_ms: list[float] = []
    sgbm_ms: list[float] = []
    for k in range(WARMUP + FRAMES):
        frame = frames[k % len(frames)]
        t0 = time.perf_counter()
        mapper.process(frame)
        t1 = time.perf_counter()
        sgbm.compute(frame.left, frame.right)
        t2 = time.perf_counter()
        if k >= WARMUP:
            pipeline_ms.append((t1 - t0) * 1e3)
            sgbm_ms.append((t2 - t1) * 1e3)
    ordered = sorted(pipeline_ms)
    return [
        median_ms(
            "stereo_frame_ms_median",
            pipeline_ms,
            target="<= 15 ms",
            baseline_ms=sgbm_ms,
            baseline_name="raw StereoSGBM.compute 320x240, same parameters, unpadded",
        ),
        Figure(
            name="stereo_frame_ms_p95",
            value=ordered[int(0.95 * (len(ordered) - 1))],
            unit="ms",
            target="",
        ),
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
