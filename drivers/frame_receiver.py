"""``FrameReceiver``: the one receive path of a rover bus (frames to a handler, in time)."""

from __future__ import annotations

from collections.abc import Callable

import can


def _never() -> bool:
    return False


class FrameReceiver:
    """Frames from ``bus`` to ``handle``, each wait bounded by the time on ``clock``, not by
    the traffic (a flood cannot keep it running). A receive error never raises: it is
    counted in ``rx_errors``, the last one kept in ``last_rx_error``.
    """

    def __init__(
        self,
        bus: can.BusABC,
        handle: Callable[[can.Message], None],
        *,
        clock: Callable[[], float],
    ) -> None:
        self.bus = bus
        self.rx_errors = 0
        self.last_rx_error = ""
        self.handled = 0
        """Frames given to ``handle`` so far."""
        self._handle = handle
        self._clock = clock

    def _receive(self, timeout_s: float) -> can.Message | None:
        try:
            return self.bus.recv(timeout=timeout_s)
        except Exception as exc:  # the receive path never raises: count it, go on
            self.rx_errors += 1
            self.last_rx_error = repr(exc)
            return None

    def pump(self, timeout_s: float) -> None:
        """Handle at most one frame, waiting up to ``timeout_s`` for it."""
        msg = self._receive(timeout_s)
        if msg is not None:
            self._handle(msg)
            self.handled += 1

    def until(self, done: Callable[[], bool], *, timeout_s: float) -> None:
        """Handle frames until ``done()`` or ``timeout_s`` or a quiet bus."""
        deadline = self._clock() + timeout_s
        while not done() and (remaining := deadline - self._clock()) > 0:
            msg = self._receive(remaining)
            if msg is None:
                break
            self._handle(msg)
            self.handled += 1

    def poll(self, *, timeout_s: float) -> int:
        """Handle frames for up to ``timeout_s`` (or a quiet bus); returns how many."""
        before = self.handled
        self.until(_never, timeout_s=timeout_s)
        return self.handled - before
