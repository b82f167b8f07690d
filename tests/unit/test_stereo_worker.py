"""The stereo worker never blocks the caller, keeps the newest frame, survives bad ones."""

from __future__ import annotations

import threading

from gateway.stereo_worker import StereoWorker
from tests.support.waiting import wait_until


def test_results_come_back_and_bad_frames_are_counted() -> None:
    def process(payload: bytes) -> int:
        if payload == b"bad":
            raise ValueError("truncated frame")
        return len(payload)

    worker = StereoWorker(process)
    worker.start()
    try:
        worker.submit(b"abc")
        wait_until(lambda: worker.processed == 1)
        worker.submit(b"bad")
        wait_until(lambda: worker.failures == 1)
        worker.submit(b"abcdef")
        wait_until(lambda: worker.processed == 2)
        assert worker.take_results() == [3, 6]
        assert worker.take_results() == []
        assert worker.last_error == "ValueError: truncated frame"
    finally:
        worker.stop()


def test_while_busy_only_the_newest_payload_is_kept() -> None:
    gate = threading.Event()
    started = threading.Event()

    def process(payload: bytes) -> bytes:
        started.set()
        gate.wait(5.0)
        return payload

    worker = StereoWorker(process)
    worker.start()
    try:
        worker.submit(b"1")
        assert started.wait(5.0)
        for p in (b"2", b"3", b"4"):
            worker.submit(p)  # returns while the worker is busy: else gate is never set
        gate.set()
        wait_until(lambda: worker.processed == 2)
        assert worker.take_results() == [b"1", b"4"]
        assert worker.superseded == 2
        assert worker.received == 4
    finally:
        worker.stop()
