"""``FrameSender``: the one send path of a rover bus (stamp, send, count, tell listeners)."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import can

from drivers.bus_stats import BusStats


class FrameSender:
    """Sends a frame on ``bus``: stamped with the wall time, counted in ``stats`` or in
    ``tx_errors`` when python-can refuses it, then shown to every listener.

    ``protect`` rewrites a frame before it goes out (the SecOC commands); ``lock`` is held
    around the send and the listeners when the bus receives on another thread.
    """

    def __init__(
        self,
        bus: can.BusABC,
        stats: BusStats,
        *,
        clock: Callable[[], float],
        protect: Callable[[can.Message], can.Message] | None = None,
        lock: contextlib.AbstractContextManager[object] | None = None,
    ) -> None:
        self.bus = bus
        self.stats = stats
        self.tx_errors = 0
        self.listeners: list[can.Listener] = []
        self._clock = clock
        self._protect = protect
        self._lock = lock if lock is not None else contextlib.nullcontext()

    def send(self, msg: can.Message) -> bool:
        """Send ``msg``; False when python-can refused it (counted in ``tx_errors``)."""
        msg.timestamp = time.time()
        if self._protect is not None:
            msg = self._protect(msg)
        with self._lock:
            try:
                self.bus.send(msg)
            except can.CanError:
                self.tx_errors += 1
                return False
            self.stats.record_tx(msg, now_s=self._clock())
            for listener in self.listeners:
                listener.on_message_received(msg)
        return True
