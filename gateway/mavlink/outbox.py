"""How the protocol handlers (missions, parameters, commands) answer: through an outbox.

The handlers build pymavlink message objects and hand them to an ``Outbox``; the
endpoint implements it (encode, sign, send). Tests of a handler alone may collect them.
"""

from __future__ import annotations

from typing import Any, Protocol

from gateway.mavlink.transport import Peer
from pilot.types import EventSpec


class Outbox(Protocol):
    def reply(self, msg: Any, peer: Peer) -> None:
        """Send ``msg`` to one peer."""
        ...

    def broadcast(self, msg: Any) -> None:
        """Send ``msg`` to every ground station the telemetry goes to."""
        ...

    def note(self, spec: EventSpec, text: str) -> None:
        """Report an event of the endpoint (``gateway.mavlink.events``): STATUSTEXT to the
        operator, and the runtime."""
        ...
