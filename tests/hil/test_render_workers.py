"""The render workers (``vcan_sim/plant/render_workers.py``): the stereo pairs a plant hands to
its two render processes are the ones it would have drawn itself, byte for byte, tagged
with the same cycles; a worker that exits is not waited for and no frame is lost to it;
workers that cannot start leave the plant drawing the frames itself.

Real plants on real ``virtual`` buses, real worker processes; ``marsyard`` for its rough
ground and rocks, which the workers' own world must draw exactly as the plant's does."""

from __future__ import annotations

import os
import signal
import sys

import numpy as np
import pytest

from pilot.stereo_frame import StereoFrame
from tests.support.mini_pilot import PlantBench, close_bench, open_bench
from tests.support.waiting import wait_until
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim

STEREO_PERIOD_S = 1.0


def drive(rig: PlantBench, seconds: float) -> None:
    """A curve (the same commands every cycle, so the drive may be cut in two)."""
    rig.pilot.run(seconds, wheel_rad_s=[2.0, 3.0, 4.0, 2.0, 3.0, 4.0], steer_rad=0.3)


def frames_of(
    *, workers: bool, kill_after_s: float | None = None
) -> tuple[list[StereoFrame], str | None]:
    """The frames of 6 s of driving on marsyard (a worker killed after ``kill_after_s``)."""
    rig = open_bench(
        load_scenario("marsyard"), stereo_period_s=STEREO_PERIOD_S, render_workers=workers
    )
    try:
        rig.pilot.start_drives()
        if kill_after_s is None:
            drive(rig, 6.0)
        else:
            drive(rig, kill_after_s)
            pool = rig.plant.render_workers
            assert pool is not None
            # Between two frames: the ones taken so far are back (one in hand would be lost).
            taken = int(kill_after_s / STEREO_PERIOD_S) + 1
            wait_until(lambda: len(rig.recorder.frames) == taken, what="the frames taken so far")
            os.kill(pool.pids[1], signal.SIGKILL)
            killed = pool
            wait_until(lambda: not killed.alive(), what="the killed worker to exit")
            drive(rig, 6.0 - kill_after_s)
        pool = rig.plant.render_workers
        failed = "no workers" if pool is None else pool.failed
    finally:
        close_bench(rig)  # delivers the frames still in flight
    return rig.recorder.frames, failed


@pytest.fixture(scope="module")
def drawn_here() -> list[StereoFrame]:
    frames, _ = frames_of(workers=False)
    return frames


def assert_same_frames(got: list[StereoFrame], expected: list[StereoFrame]) -> None:
    assert [(f.cycle, f.stamp_s) for f in got] == [(f.cycle, f.stamp_s) for f in expected]
    for mine, theirs in zip(got, expected, strict=True):
        assert np.array_equal(mine.left, theirs.left), f"left image of SYNC {mine.cycle}"
        assert np.array_equal(mine.right, theirs.right), f"right image of SYNC {mine.cycle}"
        assert mine.intrinsics == theirs.intrinsics
        assert mine.camera_pose == theirs.camera_pose
        assert mine.baseline_m == theirs.baseline_m


def test_workers_that_cannot_start_leave_the_plant_drawing_the_same_frames(
    drawn_here: list[StereoFrame], monkeypatch: pytest.MonkeyPatch
) -> None:
    # A worker command that exits at once (as a broken install would): no "ready".
    monkeypatch.setattr(sys, "executable", "/bin/false")  # what the workers are started with
    frames, failed = frames_of(workers=True)
    assert failed == "no workers"
    assert_same_frames(frames, drawn_here)


def test_the_workers_draw_the_plants_own_images_byte_for_byte(
    drawn_here: list[StereoFrame],
) -> None:
    frames, failed = frames_of(workers=True)
    assert failed is None
    assert len(frames) == 7  # the first cycle, then every second of the 6
    assert len({f.left.tobytes() for f in frames}) == 7  # the rover moved: all differ
    assert_same_frames(frames, drawn_here)


def test_a_worker_that_exits_is_not_used_again_and_no_frame_is_lost(
    drawn_here: list[StereoFrame],
) -> None:
    frames, failed = frames_of(workers=True, kill_after_s=2.5)
    assert failed is not None
    assert "exited" in failed
    assert_same_frames(frames, drawn_here)
