"""Live Foxglove clients for the live-view benchmark: N WebSocket connections in a process
of their own, each subscribed to every channel the server advertises, as the Foxglove app
with the shipped layout open would be.

More: ``docs/benchmarks.md`` (scripts.benches.viz_clients).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import struct
import sys
import time
from dataclasses import dataclass, field
from typing import Any

from websockets.asyncio.client import ClientConnection, connect

SUBPROTOCOL = "foxglove.sdk.v1"
HEADER = struct.Struct("<BIQ")
POSE_TOPIC = "/telemetry/pose"


@dataclass
class Client:
    """What one connection received."""

    messages: int = 0
    bytes: int = 0
    pose_receipts: dict[int, float] = field(default_factory=dict)
    first: asyncio.Event = field(default_factory=asyncio.Event)

    def summary(self) -> dict[str, Any]:
        return {"messages": self.messages, "bytes": self.bytes, "poses": self.pose_receipts}


async def subscribe_all(ws: ClientConnection) -> dict[int, str]:
    """Subscription id -> topic for every advertised channel."""
    channels: dict[int, str] = {}
    while not channels:
        frame = await ws.recv()
        if isinstance(frame, str):
            message = json.loads(frame)
            if message["op"] == "advertise":
                channels = {c["id"]: c["topic"] for c in message["channels"]}
    subscriptions = [{"id": i + 1, "channelId": cid} for i, cid in enumerate(channels)]
    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
    return {i + 1: topic for i, topic in enumerate(channels.values())}


async def receive(url: str, client: Client, stop: asyncio.Event) -> None:
    async with connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:  # type: ignore[list-item]
        topics = await subscribe_all(ws)
        while not stop.is_set():
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                continue
            now = time.monotonic()
            opcode, sub_id, _log_time = HEADER.unpack_from(frame)
            if opcode != 1:
                continue
            client.messages += 1
            client.bytes += len(frame)
            client.first.set()
            if topics.get(sub_id) == POSE_TOPIC:
                cycle = json.loads(frame[HEADER.size :])["cycle"]
                client.pose_receipts[int(cycle)] = now


async def main_async(url: str, count: int) -> None:
    clients = [Client() for _ in range(count)]
    stop = asyncio.Event()
    tasks = [asyncio.create_task(receive(url, c, stop)) for c in clients]
    await asyncio.wait_for(asyncio.gather(*(c.first.wait() for c in clients)), timeout=60)
    print("ready", flush=True)
    await asyncio.to_thread(sys.stdin.read)  # until the benchmark closes our input
    stop.set()
    await asyncio.gather(*tasks)
    print(json.dumps([c.summary() for c in clients]), flush=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--url", required=True)
    parser.add_argument("--clients", type=int, default=3)
    args = parser.parse_args()
    asyncio.run(main_async(args.url, args.clients))
    return 0


if __name__ == "__main__":
    sys.exit(main())
