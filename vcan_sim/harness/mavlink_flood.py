"""A MAVLink flood for the load rig (``vcan_sim.harness.load``): a process of its own
sending UDP datagrams of garbage to a vehicle's port on loopback at a fixed rate.

More: ``docs/harness.md`` (vcan_sim.harness.mavlink_flood).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import select
import socket
import sys
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

POOL_SIZE = 4096
MAX_RANDOM_LEN = 280
FLOOD_SYSTEM = 201
OTHER_SYSTEM = 7
BURST_MAX = 500
"""At most this many datagrams in one go; after a longer stall the schedule skips ahead."""
TICK_S = 0.001


class _Sink:
    def __init__(self) -> None:
        self.data = b""

    def write(self, data: bytes | bytearray) -> None:
        self.data = bytes(data)


def valid_messages(target: int) -> list[Any]:
    """Messages a ground station sends, addressed to system ``target`` component 1."""
    return [
        mavlink.MAVLink_command_long_message(
            target, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        ),
        mavlink.MAVLink_mission_count_message(target, 1, 3, mavlink.MAV_MISSION_TYPE_MISSION),
        mavlink.MAVLink_param_set_message(
            target, 1, b"CRUISE_SPEED", 0.5, mavlink.MAV_PARAM_TYPE_REAL32
        ),
        mavlink.MAVLink_set_position_target_local_ned_message(
            0,
            target,
            1,
            mavlink.MAV_FRAME_LOCAL_NED,
            0b0000111111111000,
            5,
            5,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        ),
        mavlink.MAVLink_mission_item_int_message(
            target,
            1,
            0,
            mavlink.MAV_FRAME_LOCAL_NED,
            16,
            1,
            1,
            0,
            0,
            0,
            0,
            30_000,
            0,
            0,
            mavlink.MAV_MISSION_TYPE_MISSION,
        ),
    ]


def _packer() -> Callable[[Any], bytes]:
    sink = _Sink()
    encoder = mavlink.MAVLink(sink, FLOOD_SYSTEM, 1)
    encoder.robust_parsing = True

    def pack(msg: Any) -> bytes:
        encoder.send(msg)
        return sink.data

    return pack


def build_pool(
    seed: int, *, mutated_fraction: float, size: int = POOL_SIZE
) -> list[tuple[str, bytes]]:
    """``size`` datagrams (kind, bytes): random bytes and mutated valid messages."""
    rng = random.Random(seed)
    pack = _packer()
    ours = [pack(m) for m in valid_messages(1)]
    others = [pack(m) for m in valid_messages(OTHER_SYSTEM)]

    def flipped(data: bytes) -> bytes:
        out = bytearray(data)
        bit = rng.randrange(len(out) * 8)
        out[bit // 8] ^= 1 << (bit % 8)
        return bytes(out)

    def bad_crc(data: bytes) -> bytes:
        return data[:-2] + bytes([data[-2] ^ (1 + rng.randrange(255)), data[-1]])

    def truncated(data: bytes) -> bytes:
        return data[: rng.randrange(1, len(data))]

    def bad_length(data: bytes) -> bytes:
        return data[:1] + bytes([(data[1] + 1 + rng.randrange(254)) % 256]) + data[2:]

    def spliced(data: bytes) -> bytes:  # two messages, each cut short
        other = rng.choice(ours)
        return truncated(data) + truncated(other)

    mutations: dict[str, Callable[[bytes], bytes]] = {
        "bit_flip": flipped,
        "bad_crc": bad_crc,
        "truncated": truncated,
        "bad_length": bad_length,
        "spliced": spliced,
    }
    pool: list[tuple[str, bytes]] = []
    for _ in range(size):
        if rng.random() >= mutated_fraction:
            n = rng.randrange(1, MAX_RANDOM_LEN + 1)
            pool.append(("random", rng.randbytes(n)))
            continue
        kind = rng.choice([*mutations, "other_system"])
        if kind == "other_system":
            pool.append((kind, rng.choice(others)))
        else:
            pool.append((kind, mutations[kind](rng.choice(ours))))
    return pool


def flood(port: int, *, rate_per_s: float, pool: list[tuple[str, bytes]]) -> dict[str, Any]:
    """Send ``pool`` round and round to 127.0.0.1:``port`` until stdin closes."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    target = ("127.0.0.1", port)
    kinds: Counter[str] = Counter()
    sent = errors = 0
    index = 0
    t0 = schedule_s = time.monotonic()
    try:
        while True:
            done = sent + errors
            backlog = int((time.monotonic() - schedule_s) * rate_per_s) - done
            if backlog > BURST_MAX:  # a stall (the machine is busy): skip ahead, never burst
                schedule_s = time.monotonic() - done / rate_per_s
                backlog = BURST_MAX
            for _ in range(backlog):
                kind, data = pool[index]
                index = (index + 1) % len(pool)
                try:
                    sock.sendto(data, target)
                except OSError:  # ENOBUFS and the like: counted, the flood goes on
                    errors += 1
                    continue
                sent += 1
                kinds[kind] += 1
            readable, _, _ = select.select([sys.stdin], [], [], TICK_S)
            if readable and not os.read(sys.stdin.fileno(), 4096):
                break
    finally:
        sock.close()
    elapsed = time.monotonic() - t0
    return {
        "sent": sent,
        "send_errors": errors,
        "elapsed_s": elapsed,
        "rate_per_s": sent / elapsed if elapsed > 0 else 0.0,
        "kinds": dict(kinds),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--rate", type=float, default=10_000.0, help="datagrams a second")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--mutated-fraction", type=float, default=0.2)
    args = parser.parse_args()
    pool = build_pool(args.seed, mutated_fraction=args.mutated_fraction)
    print("ready", flush=True)
    result = flood(args.port, rate_per_s=args.rate, pool=pool)
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
