"""``morca camera``'s loop: capture a raw pair, rectify it, publish it on
``rover/<id>/stereo`` (the stereo wire format), once a period.

A pair that cannot be captured whole, whose two exposures are further apart than
``max_skew_s``, or that cannot be rectified is dropped whole and counted by reason in
``CameraStats`` (the last reason kept), so a frame of one camera is never paired with a
stale one of the other. Publishing never blocks (zenoh's DROP congestion control): a slow
subscriber gets the newest frame, never a queue of old ones.

The frame's ``stamp_s`` is the exposure's ``CLOCK_MONOTONIC`` time (``sources``); its
``cycle`` is the camera's own frame number (a real camera knows no SYNC; the pilot reads
``cycle`` only in lockstep with the plant). docs/camera.md.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

from gateway import stereo_wire
from gateway.camera.calibration import CalibrationError
from gateway.camera.rectify import Rectifier
from gateway.camera.sources import EndOfSource, FrameError, PairSource


@dataclass
class CameraStats:
    """What the loop did: pairs captured and published, failures by reason."""

    captured: int = 0
    published: int = 0
    failures: Counter[str] = field(default_factory=Counter)
    last_error: str = ""
    last_skew_s: float = 0.0
    max_skew_s: float = 0.0
    process_s: list[float] = field(default_factory=list)
    """Seconds from a pair's capture to its publication (rectify + encode + put), kept
    for the last ``keep`` pairs."""
    keep: int = 1000

    def fail(self, reason: str, message: str) -> None:
        self.failures[reason] += 1
        self.last_error = message

    def summary(self) -> str:
        failed = ", ".join(f"{n} {reason}" for reason, n in sorted(self.failures.items()))
        return (
            f"{self.captured} pairs captured, {self.published} published"
            + (f"; dropped: {failed} (last: {self.last_error})" if failed else "")
            + f"; max skew {self.max_skew_s * 1000:.1f} ms"
        )


class CameraService:
    """Captures, rectifies and publishes stereo pairs at ``period_s``."""

    def __init__(
        self,
        source: PairSource,
        rectifier: Rectifier,
        publish: Callable[[bytes], None],
        *,
        period_s: float,
        max_skew_s: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.source = source
        self.rectifier = rectifier
        self._publish = publish
        self.period_s = period_s
        self.max_skew_s = max_skew_s
        self._clock = clock
        self.stats = CameraStats()
        self._cycle = 0

    def step(self) -> bool:
        """Capture and publish one pair (or count why not); False at the source's end."""
        try:
            pair = self.source.read()
        except EndOfSource:
            return False
        except FrameError as exc:
            self.stats.fail("capture", str(exc))
            return True
        self.stats.captured += 1
        start_s = self._clock()
        self.stats.last_skew_s = pair.skew_s
        self.stats.max_skew_s = max(self.stats.max_skew_s, abs(pair.skew_s))
        if abs(pair.skew_s) > self.max_skew_s:
            self.stats.fail(
                "skew",
                f"exposures {pair.skew_s * 1000:+.1f} ms apart (more than "
                f"{self.max_skew_s * 1000:.1f} ms): pair dropped",
            )
            return True
        try:
            frame = self.rectifier.frame(
                pair.left, pair.right, cycle=self._cycle, stamp_s=pair.stamp_s
            )
            payload = stereo_wire.encode(frame)
        except (CalibrationError, stereo_wire.StereoWireError) as exc:
            self.stats.fail("rectify", str(exc))
            return True
        self._publish(payload)
        self._cycle += 1
        self.stats.published += 1
        times = self.stats.process_s
        times.append(self._clock() - start_s)
        if len(times) > self.stats.keep:
            del times[: len(times) - self.stats.keep]
        return True

    def run(
        self,
        stop: threading.Event,
        *,
        max_pairs: int | None = None,
        on_step: Callable[[], object] = lambda: None,
    ) -> None:
        """Step once a period until ``stop``, the source's end or ``max_pairs`` captures;
        ``on_step`` after each step (the systemd watchdog)."""
        next_s = self._clock()
        while not stop.is_set():
            if max_pairs is not None and self.stats.captured >= max_pairs:
                return
            if not self.step():
                return
            on_step()
            next_s += self.period_s
            delay_s = next_s - self._clock()
            if delay_s < 0:  # behind: start the next period now, no burst of catch-ups
                next_s = self._clock()
            elif stop.wait(delay_s):
                return


__all__ = ["CameraService", "CameraStats"]
