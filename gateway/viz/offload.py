"""``ViewProcess``: a ``RoverView`` in a process of its own, fed over a pipe.

Where the view shares a process with the pilot and the plant (``morca demo``), its work
(decoding every CAN frame, encoding, compressing) and even its zenoh callbacks (each
takes the interpreter's lock from the pilot's thread) would slow them. The child runs the
view (worker, MCAP file, live server) with a zenoh session of its own (``zenoh``); the
parent only hands over the CAN frames it hears: ``can_tap`` appends a tuple to a deque
and a sender thread, waking on a timer (never per frame), pipes them in batches (pickled
lists of plain tuples: CAN id, data and time). ``submit`` does the same for payloads the
parent receives itself (a child without a session). A child that dies loses the
recording, never the run: the sender stops and says so once.
"""

from __future__ import annotations

import collections
import logging
import os
import pickle
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import can
import zenoh

from gateway.config import ZenohSection
from gateway.viz.can_frames import CanTap
from gateway.viz.scene import SceneRock
from gateway.viz.view import RoverView, TimeBase, ViewStats
from gateway.viz.zenoh_source import subscribe
from gateway.zenoh_link import session_config

log = logging.getLogger(__name__)

BATCH_MAX = 4096
"""Items per pickled batch at most."""
SEND_INTERVAL_S = 0.02
"""How often the sender pipes what is pending (it adds at most this to the live view's
latency)."""
START_TIMEOUT_S = 60.0


@dataclass(frozen=True, slots=True, kw_only=True)
class ViewSettings:
    """What the child's view is: its time base, scene, and sinks."""

    time_base: TimeBase
    rover_id: str = "rocky7"
    rocks: Sequence[SceneRock] = ()
    start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    record: Path | None = None
    facts: Mapping[str, str] = field(default_factory=dict)
    serve_port: int | None = None
    serve_host: str = "127.0.0.1"
    zenoh: ZenohSection | None = None
    """The child's own zenoh session, subscribed to the rover (None: the parent hands the
    payloads over with ``submit``). Listening on an endpoint of its own, it is reached by
    every peer that knows the one it connects to (zenoh's gossip)."""


_CAN = ""
"""The suffix of a CAN item: ``(_CAN, (arbitration_id, data, stamp_ns))``."""


def _child(conn: Connection, replies: Connection) -> None:
    """The child: run the view on what arrives, report the port, then the stats."""
    settings: ViewSettings = pickle.loads(conn.recv_bytes())
    view = RoverView(
        time_base=settings.time_base,
        rover_id=settings.rover_id,
        rocks=settings.rocks,
        start_pose=settings.start_pose,
    )
    session = None
    try:
        if settings.record is not None:
            view.record(settings.record, settings.facts)
        port = None
        if settings.serve_port is not None:
            port = view.serve(settings.serve_host, settings.serve_port)
        if settings.zenoh is not None:
            session = zenoh.open(session_config(settings.zenoh))
            view.keep(subscribe(session, view))
        replies.send(("ready", port))
        while True:
            try:
                batch = pickle.loads(conn.recv_bytes())
            except EOFError:
                break
            if batch is None:
                break
            for suffix, payload in batch:
                if suffix == _CAN:
                    frame_id, data, stamp_ns = payload
                    msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)
                    view.submit_frame(msg, stamp_ns)
                else:
                    view.submit(suffix, payload)
    finally:
        if session is not None:
            session.close()  # nothing more arrives; then the view takes in what did
        view.wait_idle(600.0)
        view.close()
    view.stats.process_cpu_s = time.process_time()
    replies.send(("stats", view.stats))
    replies.close()


class ViewProcess:
    """A view in a child process (module docstring); ``close()`` finishes it."""

    def __init__(self, settings: ViewSettings) -> None:
        # A process of its own by ``python -m`` on two pipes (not multiprocessing, whose
        # spawn re-imports the parent's main module, and whose fork would copy zenoh's
        # and python-can's threads' locks).
        to_child_r, to_child_w = os.pipe()
        to_parent_r, to_parent_w = os.pipe()
        self._process = subprocess.Popen(
            [sys.executable, "-m", "gateway.viz.offload", str(to_child_r), str(to_parent_w)],
            pass_fds=(to_child_r, to_parent_w),
        )
        os.close(to_child_r)
        os.close(to_parent_w)
        self._conn = Connection(to_child_w, readable=False)
        self._replies = Connection(to_parent_r, writable=False)
        self.rover_id = settings.rover_id
        self._conn.send_bytes(pickle.dumps(settings))
        if not self._replies.poll(START_TIMEOUT_S):
            self._process.kill()
            self._process.wait()
            raise RuntimeError(f"the view's process did not start within {START_TIMEOUT_S:g} s")
        _ready, self.port = self._replies.recv()
        self.stats: ViewStats | None = None
        self._pending: collections.deque[tuple[str, Any]] = collections.deque()
        self._stop = threading.Event()
        self._failed = False
        self._kept: list[object] = []
        self._sender = threading.Thread(target=self._send, name="morca-viz-send", daemon=True)
        self._sender.start()

    def keep(self, subscriptions: object) -> None:
        """Hold ``subscriptions`` (zenoh subscribers) for as long as the view lives."""
        self._kept.append(subscriptions)

    def submit(self, suffix: str, payload: bytes) -> None:
        """Queue a payload of key ``rover/<id>/<suffix>`` (thread-safe; never blocks)."""
        self._pending.append((suffix, payload))

    def can_tap(self, *, clock_ns: Callable[[], int] | None = None) -> CanTap:
        """A python-can listener queueing every frame it hears (see ``RoverView``)."""
        pending = self._pending

        def submit(msg: can.Message, stamp_ns: int) -> None:
            pending.append((_CAN, (msg.arbitration_id, bytes(msg.data), stamp_ns)))

        return CanTap(submit, clock_ns=clock_ns)

    def _send(self) -> None:
        """Every ``SEND_INTERVAL_S``, pipe what is pending in batches: the producers only
        append to a deque (no thread is woken per frame, which cost the pilot's process
        more than the frames themselves)."""
        pending = self._pending
        while True:
            stopping = self._stop.wait(SEND_INTERVAL_S)
            while pending:
                batch: list[tuple[str, Any]] = []
                while pending and len(batch) < BATCH_MAX:
                    batch.append(pending.popleft())
                if not self._failed:
                    try:
                        data = pickle.dumps(batch, protocol=pickle.HIGHEST_PROTOCOL)
                        self._conn.send_bytes(data)
                    except OSError as exc:
                        self._failed = True
                        log.error("the view's process is gone (%s): the recording stops here", exc)
            if stopping:
                return

    def close(self, *, timeout_s: float = 600.0) -> None:
        """Hand over what is queued, let the child finish its file, keep its stats."""
        if not self._sender.is_alive():
            return
        self._stop.set()
        self._sender.join()
        deadline = time.monotonic() + timeout_s
        try:
            if not self._failed:
                self._conn.send_bytes(pickle.dumps(None))
                while self._replies.poll(max(0.0, deadline - time.monotonic())):
                    kind, value = self._replies.recv()
                    if kind == "stats":
                        self.stats = value
                        break
        except (OSError, EOFError) as exc:
            log.error("the view's process ended badly: %s", exc)
        finally:
            self._kept.clear()
            self._conn.close()
            self._replies.close()
            try:
                self._process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()


__all__ = ["ViewProcess", "ViewSettings"]

if __name__ == "__main__":
    _child(
        Connection(int(sys.argv[1]), writable=False),
        Connection(int(sys.argv[2]), readable=False),
    )
