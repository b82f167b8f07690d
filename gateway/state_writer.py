"""``StateWriter``: the state files written on a thread of their own.

A write to ``state.dir`` is atomic and durable (``gateway.state_dir``: two ``fsync`` calls),
and an ``fsync`` can take tens of milliseconds on a busy disk or an SD card: longer than a
control cycle. The cycle therefore only hands over the bytes (``submit``, never waits on
the disk); this writer's thread writes them, the newest bytes of each file winning over
older ones not yet written, and keeps the failures for the cycle to report (``failures``).
``close`` writes what is pending before it returns.
"""

from __future__ import annotations

import threading

from gateway.state_dir import StateDir

CLOSE_TIMEOUT_S = 10.0
"""Longest ``close`` waits for the pending writes."""


class StateWriter:
    """Writes ``StateDir`` files in the background (see the module docstring)."""

    def __init__(self, state: StateDir) -> None:
        self.state = state
        self._pending: dict[str, bytes] = {}
        self._failed: list[tuple[str, OSError]] = []
        self._busy = False
        self._closed = False
        self._changed = threading.Condition()
        self._thread: threading.Thread | None = None
        """Started by the first ``submit``."""

    def submit(self, name: str, data: bytes) -> None:
        """Write ``data`` as ``name`` soon (replacing bytes of ``name`` not yet written)."""
        if not self.state.enabled:
            return
        with self._changed:
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, name="state-writer", daemon=True)
                self._thread.start()
            self._pending[name] = data
            self._changed.notify_all()

    def failures(self) -> list[tuple[str, OSError]]:
        """The writes that failed since the last call (the old file is left on each)."""
        with self._changed:
            failed, self._failed = self._failed, []
        return failed

    def flush(self, timeout_s: float = CLOSE_TIMEOUT_S) -> bool:
        """Wait until everything submitted is written; whether it was within ``timeout_s``."""
        with self._changed:
            return self._changed.wait_for(
                lambda: not self._pending and not self._busy, timeout=timeout_s
            )

    def close(self) -> None:
        """Write what is pending, then stop the thread."""
        self.flush()
        with self._changed:
            self._closed = True
            self._changed.notify_all()
            thread = self._thread
        if thread is not None:
            thread.join(timeout=CLOSE_TIMEOUT_S)

    def _run(self) -> None:
        while True:
            with self._changed:
                self._changed.wait_for(lambda: self._pending or self._closed)
                if not self._pending:
                    return
                name = next(iter(self._pending))
                data = self._pending.pop(name)
                self._busy = True
            try:
                self.state.write(name, data)
            except OSError as exc:
                with self._changed:
                    self._failed.append((name, exc))
            finally:
                with self._changed:
                    self._busy = False
                    self._changed.notify_all()


__all__ = ["StateWriter"]
