"""Stereo processing off the control cycle (DESIGN §3, wall mode).

Zenoh hands over stereo payloads on its own threads; the worker keeps only the newest
pending payload (a frame superseded before it was processed is counted, not queued: the
pilot wants the freshest view, and a queue would only add latency), processes it on its
own thread, and the cycle collects finished results without ever waiting.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

Result = TypeVar("Result")


class StereoWorker(Generic[Result]):
    """Runs ``process(payload)`` on a thread, newest payload first; never blocks a caller.

    ``process`` may raise: the exception is counted in ``failures`` with its message kept
    in ``last_error`` (a malformed frame must not stop the worker).
    """

    def __init__(self, process: Callable[[bytes], Result], *, name: str = "stereo-worker") -> None:
        self._process = process
        self._lock = threading.Condition()
        self._pending: bytes | None = None
        self._results: list[Result] = []
        self._stopping = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.received = 0
        self.superseded = 0
        self.processed = 0
        self.failures = 0
        self.last_error = ""

    def start(self) -> None:
        self._thread.start()

    def submit(self, payload: bytes) -> None:
        """Hand over a payload (called from zenoh's thread); replaces an unprocessed one."""
        with self._lock:
            self.received += 1
            if self._pending is not None:
                self.superseded += 1
            self._pending = payload
            self._lock.notify()

    def take_results(self) -> list[Result]:
        """Results finished since the last call, oldest first (called by the cycle)."""
        with self._lock:
            results, self._results = self._results, []
        return results

    def stop(self, timeout_s: float = 5.0) -> None:
        with self._lock:
            self._stopping = True
            self._lock.notify()
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            with self._lock:
                while self._pending is None and not self._stopping:
                    self._lock.wait()
                if self._stopping:
                    return
                payload, self._pending = self._pending, None
            assert payload is not None
            try:
                result = self._process(payload)
            except Exception as exc:  # any failure of one frame is counted, never fatal
                with self._lock:
                    self.failures += 1
                    self.last_error = f"{type(exc).__name__}: {exc}"
                continue
            with self._lock:
                self.processed += 1
                self._results.append(result)
