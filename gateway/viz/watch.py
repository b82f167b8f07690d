"""``morca telemetry --record FILE.mcap`` / ``--foxglove [HOST:]PORT``: the view as a tool.

``watch_view`` subscribes a ``RoverView`` to a rover over the given zenoh session (and
to a CAN bus, when given one), records and/or serves it, and runs until a message count,
a duration or Ctrl-C; then it finishes the file.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import can
import zenoh

from gateway.viz.view import RoverView, TimeBase
from gateway.viz.zenoh_source import subscribe

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


@dataclass(frozen=True, slots=True)
class Listen:
    """Where the live server listens."""

    host: str
    port: int

    @classmethod
    def parse(cls, text: str) -> Listen:
        """``PORT``, ``HOST:PORT`` or ``[V6HOST]:PORT``; the host defaults to loopback.

        >>> Listen.parse("8765"), Listen.parse("0.0.0.0:9000")
        (Listen(host='127.0.0.1', port=8765), Listen(host='0.0.0.0', port=9000))
        >>> Listen.parse("[::1]:0")
        Listen(host='::1', port=0)
        """
        host, sep, port_text = text.rpartition(":")
        if not sep:
            host = DEFAULT_HOST
        host = host.removeprefix("[").removesuffix("]") or DEFAULT_HOST
        try:
            port = int(port_text)
        except ValueError:
            raise ValueError(f"--foxglove {text!r}: expected [HOST:]PORT") from None
        if not 0 <= port <= 65535:
            raise ValueError(f"--foxglove {text!r}: port {port} is outside 0-65535")
        return cls(host, port)


@dataclass(frozen=True, slots=True, kw_only=True)
class WatchOptions:
    """What to do: record to ``record`` (an MCAP file), serve on ``listen``, or both."""

    rover_id: str
    time_base: TimeBase = TimeBase.WALL
    record: Path | None = None
    listen: Listen | None = None
    bus: can.BusABC | None = None
    count: int | None = None
    duration_s: float | None = None


def watch_view(
    session: zenoh.Session,
    options: WatchOptions,
    *,
    on_ready: Callable[[int | None], None] | None = None,
) -> int:
    """Run the view (module docstring); returns the messages received.

    ``on_ready(port)`` is called once the sinks are open and the subscribers declared,
    with the live server's port (None without one).
    """
    stop = threading.Event()
    with RoverView(time_base=options.time_base, rover_id=options.rover_id) as view:
        if options.record is not None:
            view.record(options.record, {"source": "morca telemetry"})
        port = None
        if options.listen is not None:
            port = view.serve(options.listen.host, options.listen.port)
        subscribers = subscribe(session, view)
        notifier = can.Notifier(options.bus, [view.can_tap()]) if options.bus else None
        if on_ready is not None:
            on_ready(port)
        deadline = None if options.duration_s is None else time.monotonic() + options.duration_s
        try:
            while not stop.wait(0.1):
                seen = sum(view.stats.received.values())
                if options.count is not None and seen >= options.count:
                    break
                if deadline is not None and time.monotonic() >= deadline:
                    break
        except KeyboardInterrupt:
            pass
        finally:
            for subscriber in subscribers:
                subscriber.undeclare()
            if notifier is not None:
                notifier.stop()
        view.wait_idle(10.0)
        seen = sum(view.stats.received.values())
    return seen


__all__ = ["DEFAULT_PORT", "Listen", "WatchOptions", "watch_view"]
