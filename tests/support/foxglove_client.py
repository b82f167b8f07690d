"""A client of the Foxglove WebSocket protocol, as the Foxglove app speaks it, for tests.

Subprotocol ``foxglove.sdk.v1`` (the one foxglove-sdk's server accepts): the server sends
``serverInfo`` and ``advertise`` (JSON text), the client sends ``subscribe``, and each
message arrives as a binary frame: opcode 1, subscription id (u32 LE), log time (u64 LE,
ns), payload. Payloads are decoded by their channel's schema: protobuf from the
advertised FileDescriptorSet (base64), JSON as JSON.
"""

from __future__ import annotations

import base64
import contextlib
import json
import re
import struct
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 1
_HEADER = struct.Struct("<BIQ")


@dataclass(frozen=True, slots=True)
class Received:
    topic: str
    log_time_ns: int
    message: Any
    size_bytes: int


class FoxgloveClient:
    """One connection: ``handshake``, ``subscribe``, then ``receive`` decoded messages."""

    def __init__(self, url: str, *, max_queue: int | None = 64) -> None:
        self._stack = contextlib.ExitStack()
        self.ws: ClientConnection = self._stack.enter_context(
            connect(
                url,
                subprotocols=[SUBPROTOCOL],  # type: ignore[list-item]
                max_size=None,
                max_queue=max_queue,
            )
        )
        self.channels: dict[int, dict[str, Any]] = {}
        self.server_info: dict[str, Any] = {}
        self._subscriptions: dict[int, int] = {}
        self._decoders: dict[int, Any] = {}
        self.statics: dict[str, Received] = {}
        """What a test kept of the static topics it waited for."""

    def handshake(self, *, timeout_s: float = 10.0) -> dict[str, int]:
        """Read ``serverInfo`` and the first ``advertise``; topic -> channel id."""
        deadline = time.monotonic() + timeout_s
        while not self.channels:
            self._text(self.ws.recv(timeout=max(0.0, deadline - time.monotonic())))
        return self.topics

    @property
    def topics(self) -> dict[str, int]:
        return {c["topic"]: cid for cid, c in self.channels.items()}

    def _text(self, frame: str | bytes) -> None:
        if isinstance(frame, bytes):
            return
        message = json.loads(frame)
        if message["op"] == "serverInfo":
            self.server_info = message
        elif message["op"] == "advertise":
            for channel in message["channels"]:
                self.channels[channel["id"]] = channel

    def subscribe(self, channel_ids: list[int]) -> None:
        subscriptions = []
        for channel_id in channel_ids:
            sub_id = len(self._subscriptions) + 1
            self._subscriptions[sub_id] = channel_id
            subscriptions.append({"id": sub_id, "channelId": channel_id})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    def receive(self, *, timeout_s: float) -> Received:
        """The next message of a subscribed channel, decoded (TimeoutError if none)."""
        deadline = time.monotonic() + timeout_s
        while True:
            frame = self.ws.recv(timeout=max(0.0, deadline - time.monotonic()))
            if isinstance(frame, str):
                self._text(frame)
                continue
            opcode, sub_id, log_time = _HEADER.unpack_from(frame)
            if opcode != MESSAGE_DATA:
                continue
            channel_id = self._subscriptions[sub_id]
            payload = frame[_HEADER.size :]
            return Received(
                self.channels[channel_id]["topic"],
                log_time,
                self._decode(channel_id, payload),
                len(payload),
            )

    def _decode(self, channel_id: int, payload: bytes) -> Any:
        channel = self.channels[channel_id]
        if channel["encoding"] == "json":
            return json.loads(payload)
        if channel_id not in self._decoders:
            assert channel["encoding"] == "protobuf"
            assert channel["schemaEncoding"] == "protobuf"
            files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
            pool = descriptor_pool.DescriptorPool()
            for file in files.file:
                pool.Add(file)
            descriptor = pool.FindMessageTypeByName(channel["schemaName"])
            self._decoders[channel_id] = message_factory.GetMessageClass(descriptor)
        return self._decoders[channel_id].FromString(payload)

    def close(self) -> None:
        self._stack.close()


_SERVED = re.compile(r"ws://127\.0\.0\.1:\d+")


def served_url(lines: Iterable[str], who: str) -> str:
    """The ``ws://`` address a process says it serves on (read from its ``lines``, its
    stderr); the lines after it are left unread."""
    for line in lines:
        found = _SERVED.search(line)
        if found:
            return found.group(0)
    raise AssertionError(f"{who} did not say where it serves")
