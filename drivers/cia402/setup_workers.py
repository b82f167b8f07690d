"""The drives' SDO set-ups, each on a worker thread of its own.

The ``canopen`` SDO client blocks until the answer comes; the answers come only while the
bus's thread receives. So the bus starts a worker per drive (``start``), keeps receiving,
and collects the outcomes in its own thread (``finished``): eight drives are configured at
once, and a drive that rebooted is configured again while the cycle goes on.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Outcome:
    """How one drive's set-up ended: ``error`` None when it succeeded, after ``seconds``."""

    node: str
    error: Exception | None
    seconds: float


class SetupWorkers:
    """At most one running set-up per drive; outcomes handed to the caller's thread."""

    def __init__(self, *, join_timeout_s: float) -> None:
        self._join_timeout_s = join_timeout_s
        self._running: dict[str, threading.Thread] = {}
        self._outcomes: dict[str, Outcome] = {}
        self._lock = threading.Lock()

    def __bool__(self) -> bool:
        """Whether any set-up is still running."""
        return bool(self._running)

    def running(self, node: str) -> bool:
        return node in self._running

    def start(self, node: str, setup: Callable[[], None]) -> None:
        """Run ``setup`` (the drive's blocking SDO set-up) on a thread of its own."""
        started = time.monotonic()

        def work() -> None:
            error: Exception | None = None
            try:
                setup()
            except Exception as exc:  # handed to the bus's thread by finished()
                error = exc
            with self._lock:
                self._outcomes[node] = Outcome(node, error, time.monotonic() - started)

        worker = threading.Thread(target=work, name=f"sdo-{node}", daemon=True)
        self._running[node] = worker
        worker.start()

    def finished(self) -> list[Outcome]:
        """The set-ups that ended since the last call (caller's thread)."""
        done = [n for n, w in self._running.items() if not w.is_alive()]
        outcomes = []
        for node in done:
            del self._running[node]
            with self._lock:
                outcome = self._outcomes.pop(node, None)
            outcomes.append(outcome or Outcome(node, TimeoutError("set-up timed out"), 0.0))
        return outcomes

    def abandon(self) -> list[Outcome]:
        """Give the running set-ups their SDO timeout to end (no answers come any more);
        every one still running has timed out."""
        for worker in self._running.values():
            worker.join(timeout=self._join_timeout_s)
        outcomes = self.finished()
        for node in list(self._running):
            del self._running[node]
            outcomes.append(Outcome(node, TimeoutError("set-up timed out"), 0.0))
        return outcomes
