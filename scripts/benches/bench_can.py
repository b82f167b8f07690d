"""CAN side of one 50 Hz cycle on python-can's ``virtual`` bus.

More: ``docs/benchmarks.md`` (scripts.benches.bench_can).
"""

from __future__ import annotations

import statistics
import time
import uuid
from typing import Any

import can

from drivers.bus_config import BusConfig, open_bus
from drivers.bus_stats import nominal_load
from drivers.codec import Codec, Frame
from drivers.protocol import diag_due
from drivers.rover_bus import RoverBus
from pilot.types import Setpoints
from scripts.benches.figure import Figure
from vcan_sim.harness.responder import Responder, ResponderSpec

CYCLES = 4000
WARMUP = 200
TARGET = "median <= 0.5 ms"


def _percentile(values: list[float], fraction: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(fraction * len(ordered)))]


Measured = tuple[list[float], list[float], list[float], list[float]]
"""ms per worst cycle, per other cycle, of the worst cycle's cantools baseline, and of the
codec's own work in the worst cycle."""


def _measure(codec: Codec) -> Measured:
    channel = f"bench-{uuid.uuid4().hex[:8]}"
    pilot_bus = open_bus(BusConfig("virtual", channel))
    node_bus = open_bus(BusConfig("virtual", channel))
    database = codec.database
    setpoints = Setpoints((1.0, 1.0, 1.0, 1.2, 1.2, 1.2), (0.05, 0.04), drive_enabled=True)
    worst: list[float] = []
    other: list[float] = []
    baseline: list[float] = []
    codec_only: list[float] = []
    try:
        rover = RoverBus(pilot_bus, codec=codec)
        rover.configure()
        rover.activate()
        nodes = Responder(ResponderSpec(start_operational=True, heartbeat_every_syncs=10**9), codec)
        while (msg := node_bus.recv(timeout=0.0)) is not None:  # NMT ENABLE_DRIVES
            nodes.handle(msg)
        for cycle in range(CYCLES):
            k = rover.sync.last + 1 if rover.sync.last is not None else 0
            answers = nodes.handle(codec.encode("SYNC", {}, sequence=k))
            for msg in answers:
                node_bus.send(msg)
            start = time.perf_counter_ns()
            sent_k = rover.send_sync()
            samples = rover.collect(sent_k, timeout_s=0.1)
            rover.send_setpoints(setpoints)
            elapsed_ms = (time.perf_counter_ns() - start) / 1e6
            commands = []
            while (msg := node_bus.recv(timeout=0.0)) is not None:
                commands.append(msg)
            if sent_k != k or not samples.wheels[0].valid or len(commands) != 9:
                raise RuntimeError(f"cycle {cycle}: the benchmark lost frames")
            if cycle < WARMUP:
                continue
            if diag_due(k):
                if len(answers) != 16:
                    raise RuntimeError(f"cycle {cycle}: {len(answers)} answers, expected 16")
                worst.append(elapsed_ms)
                baseline.append(_cantools_cycle_ms(database, answers, commands))
                codec_only.append(_codec_cycle_ms(codec, answers, commands))
            else:
                other.append(elapsed_ms)
        if rover.statistics().rejected:
            raise RuntimeError("frames were rejected during the benchmark")
    finally:
        node_bus.shutdown()
        pilot_bus.shutdown()
    return worst, other, baseline, codec_only


def _cantools_cycle_ms(
    database: Any, answers: list[can.Message], commands: list[can.Message]
) -> float:
    decode = database.decode_message
    encode = database.encode_message
    decoded = [decode(m.arbitration_id, m.data, decode_choices=False) for m in commands]
    ids = [m.arbitration_id for m in commands]
    start = time.perf_counter_ns()
    for msg in answers:
        decode(msg.arbitration_id, msg.data, decode_choices=False)
    for frame_id, values in zip(ids, decoded, strict=True):
        encode(frame_id, values)
    return (time.perf_counter_ns() - start) / 1e6


def _codec_cycle_ms(codec: Codec, answers: list[can.Message], commands: list[can.Message]) -> float:
    frames = [codec.decode(m) for m in commands]
    encodes = [(f.name, f.signals, f.sequence) for f in frames if isinstance(f, Frame)]
    if len(encodes) != len(commands):
        raise RuntimeError("the benchmark's commands do not decode")
    decode, encode = codec.decode, codec.encode
    start = time.perf_counter_ns()
    for msg in answers:
        decode(msg)
    for name, values, sequence in encodes:
        encode(name, values, sequence=sequence)
    return (time.perf_counter_ns() - start) / 1e6


def run() -> list[Figure]:
    codec = Codec.load()
    worst, other, baseline, codec_only = _measure(codec)
    base = statistics.median(baseline)
    return [
        Figure(
            "can_cycle_ms_median",
            statistics.median(worst),
            "ms",
            target=TARGET + " (16 answers + 9 commands)",
            baseline=base,
            baseline_name="raw cantools decode 16 + encode 9",
        ),
        Figure(
            "can_cycle_ms_p99",
            _percentile(worst, 0.99),
            "ms",
            target="16 answers + 9 commands",
            baseline=_percentile(baseline, 0.99),
            baseline_name="raw cantools decode 16 + encode 9, p99",
        ),
        Figure(
            "codec_cycle_ms_median",
            statistics.median(codec_only),
            "ms",
            target="the codec's share of can_cycle_ms_median (16 decodes + 9 encodes)",
            baseline=base,
            baseline_name="raw cantools decode 16 + encode 9",
        ),
        Figure(
            "can_cycle_ms_median_10_answers",
            statistics.median(other),
            "ms",
            target="9 of 10 cycles: 10 answers + 9 commands",
        ),
        Figure(
            "can_nominal_load_50hz_pct",
            100 * nominal_load(codec.messages, cycle_rate_hz=50.0),
            "%",
            target="< 30 % of 1 Mbit/s (worst-case stuffing, from the DBC)",
        ),
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
