"""The drives' SDO set-ups, on worker threads.

The ``canopen`` SDO client blocks until the answer comes; the answers come only while the
bus's thread receives. So the bus starts the set-ups on a worker (``start``), keeps
receiving, and collects the outcomes in its own thread (``finished``). At start-up one
worker configures the drives one after the other (measured on the VM's ``vcan0``: up to
twice as fast as eight at once, which contend for one interpreter; the same on a host);
a drive that rebooted gets a worker of its own while the cycle goes on.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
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

    def start(self, setups: Sequence[tuple[str, Callable[[], None]]]) -> None:
        """Run the ``(node, setup)`` pairs (each a drive's blocking SDO set-up) one after
        the other on a thread of their own."""

        def work() -> None:
            for node, setup in setups:
                started = time.monotonic()
                error: Exception | None = None
                try:
                    setup()
                except Exception as exc:  # handed to the bus's thread by finished()
                    error = exc
                with self._lock:
                    self._outcomes[node] = Outcome(node, error, time.monotonic() - started)

        worker = threading.Thread(target=work, name="sdo-set-up", daemon=True)
        for node, _ in setups:
            self._running[node] = worker
        worker.start()

    def finished(self) -> list[Outcome]:
        """The set-ups that ended since the last call (caller's thread)."""
        with self._lock:
            done = [n for n in self._running if n in self._outcomes]
            outcomes = [self._outcomes.pop(n) for n in done]
        for node in done:
            del self._running[node]
        return outcomes

    def abandon(self) -> list[Outcome]:
        """Give the running set-ups their SDO timeout to end (no answers come any more);
        every one still running has timed out."""
        for worker in set(self._running.values()):
            worker.join(timeout=self._join_timeout_s)
        outcomes = self.finished()
        for node in list(self._running):
            del self._running[node]
            outcomes.append(Outcome(node, TimeoutError("set-up timed out"), 0.0))
        return outcomes
