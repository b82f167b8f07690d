"""MAVLink command latency: COMMAND_LONG -> COMMAND_ACK on loopback.

More: ``docs/benchmarks.md`` (scripts.benches.bench_mavlink).
"""

from __future__ import annotations

import select
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import LinkSettings, MavlinkVehicle, SigningPolicy
from scripts.benches.figure import Figure
from vcan_sim.harness.memory_vehicle import InMemoryVehicle

ROUND_TRIPS = 400
WARMUP = 40
KEY = bytes(range(32))


def _serve_raw(sock: socket.socket) -> None:
    mav = mavlink.MAVLink(None, 1, 1)
    while _readable(sock):
        data, sender = sock.recvfrom(65_535)
        parser = mavlink.MAVLink(None)
        for msg in parser.parse_buffer(data) or []:
            if msg.get_type() == "COMMAND_LONG":
                ack = mavlink.MAVLink_command_ack_message(msg.command, 0, 0, 0, 255, 0)
                sock.sendto(ack.pack(mav), sender)


def _serve_endpoint(sock: socket.socket, signed: bool, state_dir: Path) -> None:
    host, port = sock.getsockname()
    sock.close()  # the endpoint binds the same port itself
    key_file = state_dir / "mavlink.key"
    key_file.write_text(KEY.hex())
    key_file.chmod(0o600)
    settings = LinkSettings(
        address=f"udpin:{host}:{port}",
        signing=SigningPolicy.REQUIRED if signed else SigningPolicy.OFF,
        key_file=key_file,
        state_file=state_dir / "signing.json",
        stream_rates_hz={name: 0.0 for name in ("SYS_STATUS", "ATTITUDE", "LOCAL_POSITION_NED")}
        | {"NAV_CONTROLLER_OUTPUT": 0.0, "MISSION_CURRENT": 0.0},
    )
    with MavlinkVehicle(InMemoryVehicle(), settings) as vehicle:
        vehicle.poll(time.monotonic())
        print("ready", flush=True)
        while _readable(vehicle):
            vehicle.poll(time.monotonic())


def _readable(source: Any) -> bool:
    """Wait until ``source`` is readable; False once stdin closes (time to stop)."""
    while True:
        ready, _, _ = select.select([source, sys.stdin], [], [], 1.0)
        if sys.stdin in ready and not sys.stdin.readline():
            return False
        if source in ready:
            return True


def serve(kind: str) -> None:
    """The server side (``--serve raw|endpoint|signed``); prints its port, then "ready"."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    print(sock.getsockname()[1], flush=True)
    if kind == "raw":
        print("ready", flush=True)
        _serve_raw(sock)
        return
    with tempfile.TemporaryDirectory() as state_dir:
        _serve_endpoint(sock, kind == "signed", Path(state_dir))


class _Client:
    """A ground station socket talking to one server process of ``kind``."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self.server = subprocess.Popen(
            [sys.executable, "-m", "scripts.benches.bench_mavlink", "--serve", kind],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(2.0)
        self.gcs = mavlink.MAVLink(None, 255, 190)
        if kind == "signed":
            self.gcs.signing.secret_key = KEY
            self.gcs.signing.sign_outgoing = True
            self.gcs.signing.link_id = 1
            self.gcs.signing.timestamp = int((time.time() - 1_420_070_400) * 100_000)
        self.times_ms: list[float] = []

    def start(self) -> None:
        assert self.server.stdout is not None
        self.port = int(self.server.stdout.readline())
        if self.server.stdout.readline().strip() != "ready":
            raise RuntimeError(f"bench server {self.kind} did not start")

    def round_trip(self, i: int) -> None:
        cmd = mavlink.MAVLink_command_long_message(1, 1, 400, 0, i % 2, 0, 0, 0, 0, 0, 0)
        data = cmd.pack(self.gcs)
        self.gcs.seq = (self.gcs.seq + 1) % 256
        start = time.perf_counter()
        self.sock.sendto(data, ("127.0.0.1", self.port))
        while not _is_ack(self.sock.recv(65_535)):
            pass
        if i >= WARMUP:
            self.times_ms.append((time.perf_counter() - start) * 1e3)

    def close(self) -> None:
        self.sock.close()
        if self.server.stdin is not None:
            self.server.stdin.close()
        self.server.wait(timeout=10)


def measure(kinds: tuple[str, ...]) -> dict[str, list[float]]:
    """Round-trip times in ms per server kind, the kinds interleaved one by one so that
    the machine's load affects them alike."""
    clients = [_Client(kind) for kind in kinds]
    try:
        for client in clients:
            client.start()
        for i in range(WARMUP + ROUND_TRIPS):
            for client in clients:
                client.round_trip(i)
        return {client.kind: client.times_ms for client in clients}
    finally:
        for client in clients:
            client.close()


def _is_ack(data: bytes) -> bool:
    parser = mavlink.MAVLink(None)
    return any(m.get_type() == "COMMAND_ACK" for m in parser.parse_buffer(data) or [])


def run() -> list[Figure]:
    times = measure(("raw", "endpoint", "signed"))
    raw, plain, signed = (statistics.median(times[k]) for k in ("raw", "endpoint", "signed"))
    return [
        Figure(
            "mavlink_cmd_ack_ms_median",
            plain,
            "ms",
            target="measured",
            baseline=raw,
            baseline_name="raw pymavlink UDP echo",
        ),
        Figure(
            "mavlink_cmd_ack_signed_ms_median",
            signed,
            "ms",
            target="signing required",
            baseline=raw,
            baseline_name="raw pymavlink UDP echo",
        ),
    ]


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--serve":
        serve(sys.argv[2])
    else:
        for figure in run():
            print(f"{figure.name:36} {figure.value:8.3f} {figure.unit}", end="  ")
            print(f"baseline {figure.baseline:.3f} ({figure.baseline_name})")
