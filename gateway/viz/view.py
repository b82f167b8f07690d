"""``RoverView``: a rover's messages as Foxglove channels, recorded to MCAP or served live.

Sources hand payloads over with ``submit(suffix, payload)`` (the zenoh key suffix under
``rover/<id>/``: ``telemetry/pose``, ``events``, ``stereo``, ``sim/truth`` …) and CAN frames
through ``can_tap()``; both only queue, so a zenoh thread or the pilot's cycle never waits
for the view. One worker thread turns them into messages on the channels of
``docs/visualization.md`` and logs them on the view's ``foxglove.Context``; its sinks are
an MCAP file (``record``) and a WebSocket server (``serve``), each optional.

Time base (``TimeBase``): ``SIM`` stamps every message with the time it carries (the
pilot's cycle time, the plant's sim time, the stereo exposure), so a lockstep run is
recorded on sim time; ``WALL`` stamps each with the wall clock when it arrived (a rover).

Static things (rocks, the rover's body, fixed transforms) are logged once; a live client
that subscribes later gets them again on live-only twins of those channels, so a
recording holds each once.
"""

from __future__ import annotations

import collections
import json
import logging
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from importlib import metadata
from pathlib import Path
from typing import Any

import can
import foxglove
from foxglove.mcap import MCAPWriteOptions
from foxglove.messages import FrameTransforms
from foxglove.websocket import ChannelView, Client, ServerListener, WebSocketServer

from drivers.codec import Codec
from gateway import stereo_wire
from gateway.viz import messages as fm
from gateway.viz.can_frames import CanTap, FrameDecoder
from gateway.viz.channels import JSON_TOPICS, LIVE, RECORDED, Channels, Latched
from gateway.viz.frames import ODOM, WORLD
from gateway.viz.scene import SceneRock, rocks_scene, rover_scene

log = logging.getLogger(__name__)

SUFFIXES = (*JSON_TOPICS, "events", "stereo")
"""Every key suffix the view subscribes to."""
PATH_STEP_M = 0.2
"""The paths so far hold a pose every this many metres driven."""
FLUSH_INTERVAL_S = 1.0
"""The MCAP file's open chunk is finished at least this often (wall time): a recording
cut off by SIGKILL loses at most about this much."""


class TimeBase(Enum):
    """Which clock stamps the messages (module docstring)."""

    SIM = "sim"
    WALL = "wall"


@dataclass(frozen=True, slots=True)
class _Item:
    suffix: str
    payload: Any
    received_ns: int


@dataclass
class ViewStats:
    """What the view received (per key suffix, ``can`` for frames) and logged (per topic)."""

    received: Counter[str] = field(default_factory=Counter)
    logged: Counter[str] = field(default_factory=Counter)
    problems: int = 0
    worker_cpu_s: float = 0.0
    """CPU time of the view's worker thread (set when it ends)."""
    process_cpu_s: float = 0.0
    """CPU time of the view's whole process when it ends, all threads (``offload`` only)."""


def morca_version() -> str:
    try:
        return metadata.version("morca")
    except metadata.PackageNotFoundError:
        return "unknown"


class RoverView:
    """The channels of one rover (module docstring); ``close()`` ends the worker and sinks."""

    def __init__(
        self,
        *,
        time_base: TimeBase,
        rover_id: str = "rocky7",
        rocks: Sequence[SceneRock] = (),
        start_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
        codec: Codec | None = None,
    ) -> None:
        self.time_base = time_base
        self.rover_id = rover_id
        self.stats = ViewStats()
        self.context = foxglove.Context()
        self._codec = codec or Codec.load()
        self._decode_frame = FrameDecoder(self._codec)
        self._inbox: _Inbox = _Inbox()
        self._writer: foxglove.mcap.MCAPWriter | None = None
        self._server: WebSocketServer | None = None
        self._last_flush_s = time.monotonic()
        self._last_ns = 0
        self._camera_key: object = None
        self._kept: list[object] = []
        self._paths = {
            "estimate": fm.Path(ODOM, step_m=PATH_STEP_M),
            "truth": fm.Path(WORLD, step_m=PATH_STEP_M),
        }
        self._ch = Channels(self.context, self._codec)
        self._statics(rocks, start_pose)
        self._thread = threading.Thread(target=self._run, name="morca-viz", daemon=True)
        self._thread.start()

    def _statics(self, rocks: Sequence[SceneRock], start_pose: tuple[float, float, float]) -> None:
        stamp = 0 if self.time_base is TimeBase.SIM else time.time_ns()
        self._last_ns = stamp
        x, y, heading = start_pose
        self._static_transforms = {
            "odom": fm.transform(WORLD, ODOM, fm.placement(x, y, yaw_rad=heading), stamp),
        }
        self._log_latched(self._ch.rocks, rocks_scene(rocks, stamp), stamp)
        self._log_latched(self._ch.rover, rover_scene(stamp), stamp)
        self._log_static_transforms(stamp)

    def _log_latched(self, latched: Latched, message: Any, stamp_ns: int) -> None:
        """Keep ``message`` as the topic's last and log it to the sinks open now."""
        latched.last, latched.last_ns = message, stamp_ns
        latched.recorded.log(message, log_time=stamp_ns)
        latched.live.log(message, log_time=stamp_ns)

    def _log_static_transforms(self, stamp_ns: int) -> None:
        message = FrameTransforms(transforms=list(self._static_transforms.values()))
        self._log_latched(self._ch.tf_static, message, stamp_ns)

    @property
    def topics(self) -> list[str]:
        """Every topic the view declares (each once, live twins aside)."""
        return self._ch.topics

    # -- sinks -----------------------------------------------------------------------

    def record(self, path: Path, facts: Mapping[str, str] | None = None) -> None:
        """Record every channel to the MCAP file ``path`` (replaced if it exists), zstd
        chunks; ``facts`` join the file's ``morca`` metadata (scenario, seed, speed …).

        Chunks are indexed, messages inside them are not: a message index costs 16
        uncompressed bytes a message, a third of fig13's file for its million CAN frames,
        and readers find a chunk's messages by reading the chunk."""
        if self._writer is not None:
            raise RuntimeError("this view already records")
        writer = foxglove.open_mcap(
            path,
            allow_overwrite=True,
            context=self.context,
            channel_filter=lambda channel: channel.metadata != LIVE,
            writer_options=MCAPWriteOptions(emit_message_indexes=False),
        )
        writer.write_metadata(
            "morca",
            {
                "morca_version": morca_version(),
                "rover_id": self.rover_id,
                "time_base": self.time_base.value,
                **(facts or {}),
            },
        )
        self._writer = writer
        self._inbox.put(_Item("resend", _TO_RECORDING, time.time_ns()))

    def serve(self, host: str = "127.0.0.1", port: int = 8765) -> int:
        """Serve every channel live over the Foxglove WebSocket protocol; the port."""
        if self._server is not None:
            raise RuntimeError("this view already serves")
        self._server = foxglove.start_server(
            name=f"morca {self.rover_id}",
            host=host,
            port=port,
            capabilities=[],  # read-only: no client publishing, services or parameters
            server_listener=_Resender(self._inbox),
            context=self.context,
            channel_filter=lambda channel: channel.metadata != RECORDED,
        )
        return self._server.port

    # -- sources ---------------------------------------------------------------------

    def submit(self, suffix: str, payload: bytes) -> None:
        """Queue a payload of key ``rover/<id>/<suffix>`` (thread-safe; never blocks)."""
        self._inbox.put(_Item(suffix, payload, time.time_ns()))

    def submit_frame(self, msg: can.Message, stamp_ns: int) -> None:
        """Queue a CAN frame heard at ``stamp_ns`` (thread-safe; never blocks)."""
        self._inbox.put(_Item("can", msg, stamp_ns))

    def can_tap(self, *, clock_ns: Callable[[], int] | None = None) -> CanTap:
        """A python-can listener queueing every frame it hears (``clock_ns``: see
        ``CanTap``; in ``SIM`` pass the sim clock)."""
        return CanTap(self.submit_frame, clock_ns=clock_ns)

    def keep(self, subscriptions: object) -> None:
        """Hold ``subscriptions`` (zenoh subscribers) for as long as the view lives."""
        self._kept.append(subscriptions)

    def wait_idle(self, timeout_s: float) -> bool:
        """Whether everything queued before this call was handled within ``timeout_s``."""
        done = threading.Event()
        self._inbox.urgent(done)
        return done.wait(timeout_s)

    def close(self) -> None:
        """Handle what is queued, stop the worker, finish the MCAP file, stop the server
        (idempotent)."""
        if self._thread.is_alive():
            self._inbox.urgent(None)
            self._thread.join()
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._server is not None:
            self._server.stop()
            self._server = None
        self._kept.clear()

    def __enter__(self) -> RoverView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the worker ------------------------------------------------------------------

    def _run(self) -> None:
        try:
            self._work()
        finally:
            self.stats.worker_cpu_s = time.thread_time()

    def _work(self) -> None:
        while True:
            for item in self._inbox.take(FLUSH_INTERVAL_S):
                if item is None:
                    return
                if isinstance(item, threading.Event):
                    item.set()
                    continue
                try:
                    self._handle(item)
                except Exception as exc:  # a bad payload must not end the recording
                    self._problem(f"{item.suffix}: {type(exc).__name__}: {exc}", item)
            self._maybe_flush()

    def _maybe_flush(self) -> None:
        now = time.monotonic()
        if self._writer is not None and now - self._last_flush_s >= FLUSH_INTERVAL_S:
            self._writer.flush()
            self._last_flush_s = now

    def _stamp(self, item: _Item, sim_s: object) -> int:
        """The message's time on the view's time base (ns)."""
        if self.time_base is TimeBase.WALL:
            stamp = item.received_ns
        elif isinstance(sim_s, int | float) and not isinstance(sim_s, bool):
            stamp = round(float(sim_s) * 1e9)
        else:
            stamp = self._last_ns
        self._last_ns = max(self._last_ns, stamp)
        return stamp

    def _problem(self, text: str, item: _Item) -> None:
        self.stats.problems += 1
        stamp = self._last_ns if self.time_base is TimeBase.SIM else item.received_ns
        self._ch.problems.log(fm.problem_log(text, stamp, source=item.suffix), log_time=stamp)
        self.stats.logged["/morca/problems"] += 1
        log.warning("morca viz: %s", text)

    def _handle(self, item: _Item) -> None:
        suffix = item.suffix
        if suffix == "resend":
            self._on_resend(item.payload)
            return
        self.stats.received[suffix] += 1
        if suffix == "can":
            self._on_can(item)
        elif suffix == "stereo":
            self._on_stereo(item)
        else:
            message = _parse(item.payload)
            if isinstance(message, str):
                raw = bytes(item.payload[:200]).decode("utf-8", "replace")
                self._problem(f"rover/{self.rover_id}/{suffix}: {message}: {raw!r}", item)
                return
            self._on_json(suffix, message, item)

    def _on_json(self, suffix: str, message: dict[str, Any], item: _Item) -> None:
        sim_s = message.get("sim_time_s" if suffix == "sim/truth" else "stamp_s")
        stamp = self._stamp(item, sim_s)
        if suffix == "events":
            self._ch.events.log(fm.event_log(message, stamp), log_time=stamp)
            self.stats.logged["/events"] += 1
            return
        channel = self._ch.json.get(suffix)
        if channel is None:
            raise ValueError(f"no channel for {suffix}")
        channel.log(item.payload, log_time=stamp)
        self.stats.logged[f"/{suffix}"] += 1
        if suffix == "telemetry/pose":
            body = fm.estimate_pose(message)
            self._pose_and_path("estimate", body, fm.estimate_transform(body, stamp), stamp)
        elif suffix == "sim/truth":
            body = fm.truth_pose(message)
            self._pose_and_path("truth", body, fm.truth_transform(body, stamp), stamp)
        elif suffix == "telemetry/elevation":
            grid = fm.elevation_grid(message, stamp)
            if grid is not None:
                self._ch.grid.log(grid, log_time=stamp)
                self.stats.logged["/elevation/grid"] += 1
            cells = fm.occupancy_scene(message, stamp)
            if cells is not None:
                self._ch.occupancy.log(cells, log_time=stamp)
                self.stats.logged["/elevation/occupancy"] += 1

    def _pose_and_path(self, which: str, body: Any, tf: Any, stamp: int) -> None:
        frame = ODOM if which == "estimate" else WORLD
        self._ch.pose[which].log(fm.pose_in(frame, body, stamp), log_time=stamp)
        self._ch.tf.log(tf, log_time=stamp)
        self.stats.logged[f"/pose/{which}"] += 1
        self.stats.logged["/tf"] += 1
        path = self._paths[which]
        if path.add(body):
            self._ch.path[which].log(path.message(stamp), log_time=stamp)
            self.stats.logged[f"/path/{which}"] += 1

    def _on_stereo(self, item: _Item) -> None:
        try:
            frame = stereo_wire.decode(item.payload)
        except stereo_wire.StereoWireError as exc:
            self._problem(f"rover/{self.rover_id}/stereo: {exc}", item)
            return
        stamp = self._stamp(item, frame.stamp_s)
        self._ch.image.log(fm.left_image(frame, stamp), log_time=stamp)
        self._ch.calibration.log(fm.left_calibration(frame, stamp), log_time=stamp)
        self.stats.logged["/camera/left/image"] += 1
        self.stats.logged["/camera/left/calibration"] += 1
        key = (frame.camera_pose, frame.intrinsics)
        if key != self._camera_key:  # the cameras are fixed: log their mount when it changes
            self._camera_key = key
            mount, optical = fm.camera_transforms(frame, stamp)
            self._static_transforms["camera"] = mount
            self._static_transforms["optical"] = optical
            self._log_static_transforms(stamp)

    def _on_can(self, item: _Item) -> None:
        topic, payload = self._decode_frame(item.payload)
        stamp = item.received_ns  # the tap's clock: sim time in SIM, the frame's in WALL
        channel = self._ch.can_topics.get(topic, self._ch.can_rejected)
        channel.log(payload, log_time=stamp)
        self.stats.logged[topic] += 1

    def _on_resend(self, channel_id: int) -> None:
        """Log the static topics' last messages again: all of them to a recording just
        opened (``_TO_RECORDING``), or one to the live clients (a live channel's id)."""
        if channel_id == _TO_RECORDING:
            for static in self._ch.latched.values():
                if static.last is not None:
                    static.recorded.log(static.last, log_time=static.last_ns)
                    self.stats.logged[static.topic] += 1
            return
        latched = self._ch.latched.get(channel_id)
        if latched is not None and latched.last is not None:
            latched.live.log(latched.last, log_time=latched.last_ns)


_TO_RECORDING = -1
"""A ``resend`` target: the recorded twins of every static topic."""
WAKE_INTERVAL_S = 0.02
"""The worker takes what arrived this often (and at once for a marker or the end)."""


class _Inbox:
    """Items for the worker: ``put`` appends to a deque and wakes no one (a thread woken
    per CAN frame cost the process that hands them over more than the frames); the
    worker ``take``s everything every ``WAKE_INTERVAL_S``, or at once after ``urgent``."""

    def __init__(self) -> None:
        self._items: collections.deque[_Item | threading.Event | None] = collections.deque()
        self._urgent = threading.Event()

    def put(self, item: _Item | threading.Event | None) -> None:
        self._items.append(item)

    def urgent(self, item: threading.Event | None) -> None:
        self._items.append(item)
        self._urgent.set()

    def take(self, timeout_s: float) -> Iterator[_Item | threading.Event | None]:
        """Wait for at most ``timeout_s`` (less when urgent), then yield what is there."""
        deadline = time.monotonic() + timeout_s
        while not self._items and time.monotonic() < deadline:
            if self._urgent.wait(min(WAKE_INTERVAL_S, max(0.0, deadline - time.monotonic()))):
                break
        self._urgent.clear()
        items = self._items
        while items:
            yield items.popleft()


def _parse(payload: bytes) -> dict[str, Any] | str:
    """The JSON object in ``payload``, or why it is not one."""
    try:
        message = json.loads(payload)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        return f"not JSON ({exc})"
    if not isinstance(message, dict):
        return "not a JSON object"
    return message


class _Resender(ServerListener):
    """The server's listener: a live client subscribing to a static topic gets its last
    message again (through the worker, never on the server's thread)."""

    def __init__(self, inbox: _Inbox) -> None:
        self._inbox = inbox

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._inbox.put(_Item("resend", channel.id, time.time_ns()))


__all__ = ["SUFFIXES", "RoverView", "TimeBase", "ViewStats"]
