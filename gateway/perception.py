"""The pilot's perception intake: stereo payloads from zenoh to one elevation map a cycle."""

from __future__ import annotations

import queue
import time
from concurrent.futures import Future, ThreadPoolExecutor

from gateway import events as service_events
from gateway import stereo_wire
from gateway.stereo_schedule import frame_taken_at_sync
from gateway.stereo_worker import StereoWorker
from pilot.elevation import ElevationMap, ElevationMapper
from pilot.types import Event


class Perception:
    """Stereo frames from zenoh to elevation maps, off the cycle or in lockstep order.

    wall: the worker processes the newest frame on its own thread; ``for_cycle`` hands
    over the newest finished map and never waits. lockstep: a frame taken at SYNC k is
    applied at cycle k + L; ``for_cycle`` waits (up to ``frame_timeout_s``) for the frame
    the plant's schedule (``gateway.stereo_schedule``) says was taken, so a run is
    deterministic. Every frame is mapped on one mapping thread as soon as a cycle sees it
    arrive, so the mapping overlaps the L cycles in between (the map is a function of the
    frame alone: the same either way).
    """

    def __init__(
        self,
        mapper: ElevationMapper,
        *,
        lockstep: bool,
        latency_cycles: int,
        stereo_period_s: float,
        dt_s: float,
        frame_timeout_s: float = 10.0,
    ) -> None:
        self._mapper = mapper
        self._lockstep = lockstep
        self._latency = latency_cycles
        self._period_s = stereo_period_s
        self._dt_s = dt_s
        self._timeout_s = frame_timeout_s
        self._frames: queue.Queue[bytes] = queue.Queue()
        self._pending: dict[int, Future[ElevationMap]] = {}
        self._mapping: ThreadPoolExecutor | None = None
        self.worker: StereoWorker[ElevationMap] = StereoWorker(self._process)
        self.rejected = 0
        self.missing = 0
        self.last_error = ""

    def _process(self, payload: bytes) -> ElevationMap:
        return self._mapper.process(stereo_wire.decode(payload))

    def start(self) -> None:
        if not self._lockstep:
            self.worker.start()

    def stop(self) -> None:
        self.worker.stop()
        if self._mapping is not None:
            self._mapping.shutdown(wait=True, cancel_futures=True)
            self._mapping = None

    def submit(self, payload: bytes) -> None:
        """A stereo payload from zenoh (zenoh's thread): hand it over, never block."""
        if self._lockstep:
            self._frames.put(payload)
        else:
            self.worker.submit(payload)

    def for_cycle(self, cycle: int, events: list[Event], now_s: float) -> ElevationMap | None:
        if not self._lockstep:
            maps = self.worker.take_results()
            return maps[-1] if maps else None
        if self._period_s <= 0:  # no stereo expected: frames are not kept
            self._drain()
            return None
        while self._receive(0.0, events, now_s, cycle=cycle):  # start mapping what arrived
            pass
        taken = cycle - self._latency
        if taken < 0:  # a frame of SYNC 0 may already be queued: it is applied at cycle L
            return None
        if not frame_taken_at_sync(taken, dt_s=self._dt_s, period_s=self._period_s):
            return None
        deadline = time.monotonic() + self._timeout_s
        while taken not in self._pending:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not self._receive(remaining, events, now_s, cycle=cycle):
                self.missing += 1
                events.append(
                    service_events.FRAME_MISSING.make(
                        now_s, f"no stereo frame from SYNC {taken}", cycle=taken
                    )
                )
                return None
        mapped = self._pending.pop(taken)
        for old in [c for c in self._pending if c < taken]:
            self._pending.pop(old).cancel()
        try:
            return mapped.result(timeout=self._timeout_s)
        except Exception as exc:  # a frame the mapper cannot take is skipped, never fatal
            self._reject(exc, events, now_s)
            return None

    def _drain(self) -> None:
        while True:
            try:
                self._frames.get_nowait()
            except queue.Empty:
                return

    def _receive(self, timeout_s: float, events: list[Event], now_s: float, *, cycle: int) -> bool:
        try:
            payload = (
                self._frames.get(timeout=timeout_s) if timeout_s > 0 else self._frames.get_nowait()
            )
        except queue.Empty:
            return False
        try:
            frame = stereo_wire.decode(payload)
        except stereo_wire.StereoWireError as exc:
            self._reject(exc, events, now_s)
            return True
        if frame.cycle > cycle:  # the plant renders at a SYNC it got: this one is not sent yet
            self._reject(
                ValueError(f"stereo frame from SYNC {frame.cycle}, after this cycle's {cycle}"),
                events,
                now_s,
            )
            return True
        if self._mapping is None:
            self._mapping = ThreadPoolExecutor(max_workers=1, thread_name_prefix="stereo-map")
        self._pending[frame.cycle] = self._mapping.submit(self._mapper.process, frame)
        return True

    def _reject(self, exc: Exception, events: list[Event], now_s: float) -> None:
        self.rejected += 1
        self.last_error = str(exc)
        events.append(service_events.FRAME_REJECTED.make(now_s, str(exc)))


__all__ = ["Perception"]
