"""The pilot's Zenoh side (DESIGN §5): one session, JSON telemetry, the stereo subscription
and the ``status`` queryable, all under ``rover/<rover_id>/``.

Default: peer mode on explicit ``tcp/127.0.0.1`` endpoints with multicast scouting off, so
nothing leaves the machine unless configured; ``mode = "client"`` with ``connect`` set to a
zenoh router puts a fleet and its ground segment on one zenoh infrastructure. A zenoh
configuration file (``config_file``) adds user-password authentication and access control
(who may publish stereo frames and telemetry: docs/security.md).

Telemetry is published with congestion control DROP (a slow subscriber must never stall
the control cycle; the next sample supersedes a dropped one); events use BLOCK with
reliable delivery, because an event is not repeated — from a sender thread of their own,
behind a bounded queue, so a congested link delays events but never the cycle (a full
queue is counted in ``events_overflowed``).
"""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Callable, Mapping
from typing import Any

import zenoh

from gateway.config import ZenohSection
from gateway.zenoh_keys import rover_key

JsonObject = Mapping[str, Any]
EVENT_QUEUE_CAPACITY = 1024


class _ReliableSender:
    """Puts payloads with BLOCK congestion control on its own thread, in order."""

    def __init__(self) -> None:
        self._queue: queue.Queue[tuple[zenoh.Publisher, str] | None] = queue.Queue(
            maxsize=EVENT_QUEUE_CAPACITY
        )
        self._thread = threading.Thread(target=self._run, name="morca-events", daemon=True)
        self._thread.start()
        self.overflowed = 0
        self.failed = 0

    def submit(self, publisher: zenoh.Publisher, payload: str) -> None:
        try:
            self._queue.put_nowait((publisher, payload))
        except queue.Full:
            self.overflowed += 1

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            publisher, payload = item
            try:
                publisher.put(payload)
            except zenoh.ZError:
                self.failed += 1

    def close(self, timeout_s: float = 5.0) -> None:
        """Send what is queued (up to ``timeout_s``), then stop (idempotent)."""
        if self._thread.is_alive():
            self._queue.put(None, timeout=timeout_s)
            self._thread.join(timeout_s)


TELEMETRY_TOPICS = ("pose", "wheels", "imu", "state", "elevation")


def session_config(section: ZenohSection) -> zenoh.Config:
    """A zenoh configuration from the ``[zenoh]`` section: explicit endpoints, no scouting.

    With ``config_file`` set, zenoh reads that JSON5 file first (authentication, access
    control: docs/security.md) and the section's mode and endpoints replace whatever the
    file says about them, so endpoints are configured in one place. Raises ``zenoh.ZError``
    when zenoh cannot read the file (``load_config`` reports that before start).
    """
    conf = zenoh.Config.from_file(section.config_file) if section.config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(section.mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(section.listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(section.connect)))
    return conf


class ZenohLink:
    """Publishers, subscribers and the status queryable of one rover on one session."""

    def __init__(self, session: zenoh.Session, rover_id: str) -> None:
        self._session = session
        self._rover_id = rover_id
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._subscribers: list[zenoh.Subscriber[None]] = []
        self._queryables: list[zenoh.Queryable[None]] = []
        self._events = _ReliableSender()
        self.published = 0

    @classmethod
    def open(cls, section: ZenohSection, rover_id: str) -> ZenohLink:
        return cls(zenoh.open(session_config(section)), rover_id)

    @property
    def session(self) -> zenoh.Session:
        """The session (a harness waits on it for a subscriber to match)."""
        return self._session

    def key(self, suffix: str) -> str:
        return rover_key(self._rover_id, suffix)

    def _publisher(self, suffix: str) -> zenoh.Publisher:
        publisher = self._publishers.get(suffix)
        if publisher is None:
            reliable = suffix == "events"
            publisher = self._session.declare_publisher(
                self.key(suffix),
                encoding=zenoh.Encoding.APPLICATION_JSON,
                congestion_control=(
                    zenoh.CongestionControl.BLOCK if reliable else zenoh.CongestionControl.DROP
                ),
                reliability=zenoh.Reliability.RELIABLE if reliable else None,
            )
            self._publishers[suffix] = publisher
        return publisher

    @property
    def events_overflowed(self) -> int:
        """Events not sent because the sender's queue was full (a congested link)."""
        return self._events.overflowed

    def publish_json(self, suffix: str, message: JsonObject) -> None:
        """Publish ``message`` as JSON on ``rover/<id>/<suffix>``; never blocks."""
        payload = json.dumps(message, separators=(",", ":"))
        if suffix == "events":
            self._events.submit(self._publisher(suffix), payload)
        else:
            self._publisher(suffix).put(payload)
        self.published += 1

    def publish_bytes(self, suffix: str, payload: bytes) -> None:
        """Publish a binary payload (the plant's stereo frames) with BLOCK congestion."""
        publisher = self._publishers.get(suffix)
        if publisher is None:
            publisher = self._session.declare_publisher(
                self.key(suffix), congestion_control=zenoh.CongestionControl.BLOCK
            )
            self._publishers[suffix] = publisher
        publisher.put(payload)
        self.published += 1

    def subscribe(self, suffix: str, on_payload: Callable[[bytes], None]) -> None:
        """Call ``on_payload(bytes)`` for every sample on ``rover/<id>/<suffix>``.

        The callback runs on a zenoh thread: it must only hand the payload over (a queue),
        never block.
        """

        def handler(sample: zenoh.Sample) -> None:
            on_payload(sample.payload.to_bytes())

        self._subscribers.append(self._session.declare_subscriber(self.key(suffix), handler))

    def declare_status(self, provider: Callable[[], JsonObject]) -> None:
        """Answer queries on ``rover/<id>/status`` with ``provider()`` as JSON."""
        key = self.key("status")

        def handler(query: zenoh.Query) -> None:
            query.reply(key, json.dumps(provider()), encoding=zenoh.Encoding.APPLICATION_JSON)

        self._queryables.append(self._session.declare_queryable(key, handler))

    def declare_request(self, suffix: str, answer: Callable[[bytes | None], JsonObject]) -> None:
        """Answer queries on ``rover/<id>/<suffix>`` with ``answer(payload)`` as JSON
        (called on zenoh's thread; ``payload`` is the query's, None without one)."""
        key = self.key(suffix)

        def handler(query: zenoh.Query) -> None:
            payload = query.payload.to_bytes() if query.payload is not None else None
            query.reply(key, json.dumps(answer(payload)), encoding=zenoh.Encoding.APPLICATION_JSON)

        self._queryables.append(self._session.declare_queryable(key, handler))

    def close(self) -> None:
        """Send queued events, undeclare everything and close the session (idempotent)."""
        self._events.close()
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._subscribers.clear()
        for queryable in self._queryables:
            queryable.undeclare()
        self._queryables.clear()
        for publisher in self._publishers.values():
            publisher.undeclare()
        self._publishers.clear()
        if not self._session.is_closed():
            self._session.close()

    def __enter__(self) -> ZenohLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["TELEMETRY_TOPICS", "ZenohLink", "rover_key", "session_config"]
