"""Telemetry subscribers for the load rig (``vcan_sim.harness.load``): N real zenoh sessions
in a process of their own, each subscribed to a rover's ``telemetry/*`` and ``events`` keys
(``gateway.zenoh_keys``), counting what arrives.

More: ``docs/harness.md`` (vcan_sim.harness.zenoh_subscribers).
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import zenoh

from gateway.config import ZenohSection
from gateway.zenoh_keys import rover_key
from gateway.zenoh_link import session_config

READY_TIMEOUT_S = 30.0


@dataclass
class TopicCount:
    """What one session received on one key."""

    count: int = 0
    first_cycle: int | None = None
    last_cycle: int | None = None
    steps: Counter[int] = field(default_factory=Counter)
    last: Any = None

    def add(self, message: Any) -> None:
        self.count += 1
        self.last = message
        cycle = message.get("cycle") if isinstance(message, dict) else None
        if not isinstance(cycle, int):
            return
        if self.last_cycle is not None:
            self.steps[cycle - self.last_cycle] += 1
        else:
            self.first_cycle = cycle
        self.last_cycle = cycle

    def as_json(self) -> dict[str, Any]:
        return {
            "count": self.count,
            "first_cycle": self.first_cycle,
            "last_cycle": self.last_cycle,
            "steps": {str(k): v for k, v in sorted(self.steps.items())},
            "last": self.last,
        }


class Subscriber:
    """One zenoh session counting a rover's telemetry and events."""

    def __init__(self, endpoint: str, rover_id: str) -> None:
        self._prefix = rover_key(rover_id, "")
        self._lock = threading.Lock()
        self._topics: dict[str, TopicCount] = {}
        self.bad_json = 0
        self.session = zenoh.open(session_config(ZenohSection(listen=(), connect=(endpoint,))))
        self._subscribers = [
            self.session.declare_subscriber(rover_key(rover_id, key), self._on_sample)
            for key in ("telemetry/*", "events")
        ]
        self._status_key = rover_key(rover_id, "status")

    def _on_sample(self, sample: zenoh.Sample) -> None:
        suffix = str(sample.key_expr).removeprefix(self._prefix)
        try:
            message = json.loads(sample.payload.to_bytes())
        except ValueError:
            with self._lock:
                self.bad_json += 1
            return
        with self._lock:
            self._topics.setdefault(suffix, TopicCount()).add(message)

    def answered(self) -> bool:
        """Whether the pilot answers this session's ``status`` query."""
        replies = self.session.get(self._status_key, timeout=2.0)
        return any(reply.ok is not None for reply in replies)

    def summary(self) -> dict[str, Any]:
        with self._lock:
            topics = {k: t.as_json() for k, t in sorted(self._topics.items())}
            return {"topics": topics, "bad_json": self.bad_json}

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self.session.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--connect", required=True, help="the pilot's zenoh endpoint")
    parser.add_argument("--rover", default="rocky7")
    parser.add_argument("--sessions", type=int, default=10)
    args = parser.parse_args()
    subscribers: list[Subscriber] = []
    try:
        for _ in range(args.sessions):
            subscribers.append(Subscriber(args.connect, args.rover))
        deadline = time.monotonic() + READY_TIMEOUT_S
        waiting = list(subscribers)
        while waiting:
            if time.monotonic() > deadline:
                print(json.dumps({"error": "the pilot's status queryable never answered"}))
                return 1
            waiting = [s for s in waiting if not s.answered()]
        print("ready", flush=True)
        for line in sys.stdin:
            if line.strip() == "report":
                print(json.dumps([s.summary() for s in subscribers]), flush=True)
        print(json.dumps([s.summary() for s in subscribers]), flush=True)
    finally:
        for subscriber in subscribers:
            subscriber.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
