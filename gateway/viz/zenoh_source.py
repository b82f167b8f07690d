"""The view's zenoh side: a subscriber on every key it shows, like any telemetry tool.

It subscribes with whatever session it is given, so the session's credentials and the
router's access control (``docs/security.md``) apply to it as to ``morca telemetry``.
The callbacks only hand payloads to the view's queue (they run on zenoh's threads).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import zenoh

from gateway.viz.view import SUFFIXES
from gateway.zenoh_keys import rover_key


class Sink(Protocol):
    """A view, in this process or another (``gateway.viz.offload``)."""

    rover_id: str

    def submit(self, suffix: str, payload: bytes) -> None: ...


def subscribe(session: zenoh.Session, view: Sink) -> list[zenoh.Subscriber[None]]:
    """Subscribe ``view`` to ``rover/<view.rover_id>/<suffix>`` for every suffix it shows;
    the caller undeclares the subscribers (or closes the session)."""

    def handler(suffix: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            view.submit(suffix, sample.payload.to_bytes())

        return on_sample

    return [
        session.declare_subscriber(rover_key(view.rover_id, suffix), handler(suffix))
        for suffix in SUFFIXES
    ]


__all__ = ["subscribe"]
