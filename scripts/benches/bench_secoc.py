"""The authenticated mode's cost (``drivers.secoc``), beside the plain E2E figures of the
same run: bus load, wire time of the cycle's commands, and the CPU of securing and
verifying them.

More: ``docs/benchmarks.md`` (scripts.benches.bench_secoc).
"""

from __future__ import annotations

import secrets
import statistics
import time
import uuid

import can

from drivers.bus_config import BusConfig, open_bus
from drivers.bus_stats import (
    fd_frame_bits_worst_case,
    frame_bits_worst_case,
    nominal_frame_rates,
    nominal_load,
)
from drivers.codec import Codec
from drivers.rover_bus import RoverBus
from drivers.secoc import SECURED, SECURED_LENGTH, SecOcReceiver, SecOcSender
from pilot.types import Setpoints
from scripts.benches.figure import Figure

RATE_HZ = 50.0
BITRATE_BIT_S = 1_000_000
DATA_RATE_RATIO = 2.0
"""CAN FD with bit-rate switch: 2 Mbit/s in the data phase (a common set-up)."""
CYCLES = 3000
COMMANDS = 8
SETPOINTS = Setpoints((1.0, 1.0, 1.0, 1.2, 1.2, 1.2), (0.05, 0.04), drive_enabled=True)


def _load(codec: Codec, *, ratio: float | None) -> float:
    """Nominal load at ``RATE_HZ``: plain (``ratio`` None) or with the command frames
    secured (FD, data phase ``ratio`` times the nominal rate)."""
    if ratio is None:
        return nominal_load(codec.messages, cycle_rate_hz=RATE_HZ, bitrate_bit_s=BITRATE_BIT_S)
    rates = nominal_frame_rates(codec.messages, cycle_rate_hz=RATE_HZ)
    bits_s = 0.0
    for m in codec.messages:
        bits = (
            fd_frame_bits_worst_case(SECURED_LENGTH, data_rate_ratio=ratio)
            if m.name in SECURED
            else frame_bits_worst_case(m.length)
        )
        bits_s += rates[m.name] * bits
    return bits_s / BITRATE_BIT_S


def _send_ms(codec: Codec, sender: SecOcSender | None) -> list[float]:
    """ms of ``send_setpoints`` (8 commands built, secured if ``sender``, sent)."""
    channel = f"bench-secoc-{uuid.uuid4().hex[:8]}"
    bus = open_bus(BusConfig("virtual", channel))
    drain = open_bus(BusConfig("virtual", channel))
    out: list[float] = []
    try:
        rover = RoverBus(bus, codec=codec, secoc=sender)
        rover.configure()
        rover.activate()
        for _ in range(CYCLES):
            start = time.perf_counter_ns()
            rover.send_setpoints(SETPOINTS)
            out.append((time.perf_counter_ns() - start) / 1e6)
            while drain.recv(timeout=0.0) is not None:
                pass
    finally:
        bus.shutdown()
        drain.shutdown()
    return out


def _receive_ms(codec: Codec, key: bytes) -> tuple[list[float], list[float]]:
    """ms for a drive side to take the 8 commands: verified + decoded, and decoded only."""
    sender, receiver = SecOcSender(key), SecOcReceiver(key)
    secured_ms: list[float] = []
    plain_ms: list[float] = []
    names = [n for n in SECURED if n != "NMT"]
    for k in range(CYCLES):
        plain = [
            codec.encode(
                n,
                {"mode": 1, "velocity_target": 1.0}
                if n.startswith("WHEEL")
                else {"mode": 1, "angle_target": 0.05},
                sequence=k,
            )
            for n in names
        ]
        secured = [sender.protect(m) for m in plain]
        start = time.perf_counter_ns()
        for msg in secured:
            verified = receiver.verify(msg)
            if not isinstance(verified, can.Message):
                raise RuntimeError(f"a good secured frame was refused: {verified}")
            codec.decode(verified)
        secured_ms.append((time.perf_counter_ns() - start) / 1e6)
        start = time.perf_counter_ns()
        for msg in plain:
            codec.decode(msg)
        plain_ms.append((time.perf_counter_ns() - start) / 1e6)
    return secured_ms, plain_ms


def run() -> list[Figure]:
    codec = Codec.load()
    key = secrets.token_bytes(32)
    plain_load, fd_load, brs_load = (
        _load(codec, ratio=None),
        _load(codec, ratio=1.0),
        _load(codec, ratio=DATA_RATE_RATIO),
    )
    classic_us = COMMANDS * frame_bits_worst_case(8) / BITRATE_BIT_S * 1e6
    fd_us = COMMANDS * fd_frame_bits_worst_case(SECURED_LENGTH) / BITRATE_BIT_S * 1e6
    brs_us = (
        COMMANDS
        * fd_frame_bits_worst_case(SECURED_LENGTH, data_rate_ratio=DATA_RATE_RATIO)
        / BITRATE_BIT_S
        * 1e6
    )
    plain_send, secured_send = _send_ms(codec, None), _send_ms(codec, SecOcSender(key))
    verified, decoded = _receive_ms(codec, key)
    median = statistics.median
    return [
        Figure("secoc_bus_load_pct", 100 * fd_load, "%", "", 100 * plain_load, "plain E2E"),
        Figure(
            "secoc_bus_load_brs_pct",
            100 * brs_load,
            "%",
            "2 Mbit/s data phase",
            100 * plain_load,
            "plain E2E",
        ),
        Figure("secoc_commands_wire_us", fd_us, "us", "8 commands/cycle", classic_us, "classic"),
        Figure("secoc_commands_wire_brs_us", brs_us, "us", "", classic_us, "classic"),
        Figure(
            "secoc_send_setpoints_ms_median",
            median(secured_send),
            "ms",
            "",
            median(plain_send),
            "plain",
        ),
        Figure(
            "secoc_drive_side_ms_median",
            median(verified),
            "ms",
            "8 commands",
            median(decoded),
            "decode only",
        ),
    ]
