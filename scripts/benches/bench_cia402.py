"""The CiA 402 drive profile beside rocky7's, measured in the same run.

More: ``docs/benchmarks.md`` (scripts.benches.bench_cia402).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import threading
import time
import uuid
from typing import Literal

import can

from drivers.bus_stats import frame_bits_worst_case
from drivers.bus_stats import nominal_load as rocky7_nominal_load
from drivers.cia402.bus_load import nominal_load
from drivers.cia402.config import DrivesConfig
from drivers.cia402.rover_bus import Cia402RoverBus
from drivers.cia402.state_machine import State
from drivers.codec import Codec
from drivers.rover_bus import RoverBus
from drivers.rover_config import RoverBusConfig
from pilot.stereo_frame import StereoFrame
from pilot.types import Setpoints
from scripts.benches.figure import Figure
from vcan_sim.plant.kinematic_rover import PlantThread, build_plant
from vcan_sim.plant.loop import Plant, TruthSample
from vcan_sim.scenarios.reader import load_scenario

CYCLES = 3000
WARMUP = 200
LOAD_CYCLES = 500
RATE_HZ = 50.0
SETPOINTS = Setpoints((1.0, 1.0, 1.0, 1.2, 1.2, 1.2), (0.05, 0.04), drive_enabled=True)
Profile = Literal["rocky7", "cia402"]


def _rover(bus: can.BusABC, profile: Profile, codec: Codec) -> RoverBus | Cia402RoverBus:
    if profile == "cia402":
        return Cia402RoverBus(bus, drives=DrivesConfig.default(), codec=codec)
    return RoverBus(bus, codec=codec)


def measure_cycles(profile: Profile) -> list[float]:
    """ms of pilot-side work per cycle (see the module docstring), after a warm-up."""
    codec = Codec.load()
    channel = f"bench-{uuid.uuid4().hex[:8]}"
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    node_bus = can.Bus(interface="virtual", channel=channel)
    plant, _ = build_plant(node_bus, profile)
    feed = threading.Event()
    times: list[float] = []
    try:
        rover = _rover(pilot_bus, profile, codec)
        if profile == "cia402":  # the SDO set-up needs the drives answering meanwhile
            nodes = threading.Thread(target=lambda: _serve(plant, feed), daemon=True)
            nodes.start()
            rover.configure()
            feed.set()
            nodes.join()
        else:
            rover.configure()
        rover.start_nodes()
        rover.activate()
        sync_id = codec.info("SYNC").frame_id
        for cycle in range(CYCLES):
            _hand_over(plant, node_bus, skip_id=sync_id)
            k = rover.sync.last + 1 if rover.sync.last is not None else 0
            plant.handle(
                can.Message(
                    arbitration_id=sync_id,
                    data=bytes([rover.sync.counter.wire(k)]),
                    is_extended_id=False,
                )
            )
            start = time.perf_counter_ns()
            sent = rover.send_sync()
            samples = rover.collect(sent, timeout_s=0.1)
            rover.send_setpoints(SETPOINTS)
            elapsed_ms = (time.perf_counter_ns() - start) / 1e6
            if sent != k or not samples.wheels[0].valid:
                raise RuntimeError(f"{profile} cycle {cycle}: the benchmark lost frames")
            if cycle >= WARMUP:
                times.append(elapsed_ms)
        if rover.statistics().rejected:
            raise RuntimeError(f"{profile}: frames were rejected during the benchmark")
    finally:
        plant.close()
        node_bus.shutdown()
        pilot_bus.shutdown()
    return times


def _serve(plant: Plant, done: threading.Event) -> None:
    while not done.is_set():
        plant.step_once(timeout_s=0.01)


def _hand_over(plant: Plant, bus: can.BusABC, *, skip_id: int) -> None:
    """Give the plant what the pilot sent (commands, heartbeat), not its SYNC."""
    while (msg := bus.recv(timeout=0.0)) is not None:
        if msg.arbitration_id != skip_id:
            plant.handle(msg)


def measured_load(profile: Profile) -> float:
    """Bus load seen by a sniffer over ``LOAD_CYCLES`` lockstep cycles (per sim second)."""
    channel = f"load-{uuid.uuid4().hex[:8]}"
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    node_bus = can.Bus(interface="virtual", channel=channel)
    sniffer = can.Bus(interface="virtual", channel=channel)
    nodes = PlantThread(node_bus, profile)
    bits = 0
    try:
        rover = _rover(pilot_bus, profile, Codec.load())
        rover.configure()
        rover.start_nodes()
        rover.activate()
        while sniffer.recv(timeout=0.0) is not None:
            pass  # start-up traffic is not the cycle's
        for _ in range(LOAD_CYCLES):
            k = rover.send_sync()
            rover.collect(k, timeout_s=1.0)
            rover.send_setpoints(SETPOINTS)
            while (msg := sniffer.recv(timeout=0.0)) is not None:
                bits += frame_bits_worst_case(len(msg.data))
        time.sleep(0.05)  # the last cycle's answers
        while (msg := sniffer.recv(timeout=0.0)) is not None:
            bits += frame_bits_worst_case(len(msg.data))
    finally:
        nodes.stop()
        sniffer.shutdown()
        node_bus.shutdown()
        pilot_bus.shutdown()
    return bits / (LOAD_CYCLES / RATE_HZ) / 1_000_000


KILL_SPEED_RAD_S = 4.6
REST_RAD_S = 0.05


class _WheelWatch:
    """A plant output: after every physics step, the sim time and the drives' wheel speeds."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self.rows: list[tuple[float, float]] = []

    def truth(self, sample: TruthSample) -> None:
        speeds = [abs(w.velocity_rad_s) for w in self.plant.nodes.wheels]
        self.rows.append((sample.sim_time_s, max(speeds)))

    def stereo(self, frame: StereoFrame) -> None:
        pass


def stop_after_kill(profile: Profile) -> tuple[float, float | None]:
    """(ms from the pilot's last frame to all wheels at rest, ms to the last EMCY 0x8130)."""
    channel = f"kill-{uuid.uuid4().hex[:8]}"
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    plant_bus = can.Bus(interface="virtual", channel=channel)
    sniffer = can.Bus(interface="virtual", channel=channel)
    plant = Plant.create(
        load_scenario("fig11"), bus=plant_bus, clock="wall", stereo_period_s=None, drives=profile
    )
    watch = _WheelWatch(plant)
    plant.outputs.append(watch)
    stop = threading.Event()
    thread = threading.Thread(target=plant.run, args=(stop,), daemon=True)
    thread.start()
    try:
        rover = _rover(pilot_bus, profile, Codec.load())
        rover.configure()
        rover.start_nodes()
        rover.activate()
        drive = Setpoints((KILL_SPEED_RAD_S,) * 6, (0.0, 0.0), drive_enabled=True)
        next_s = time.monotonic()
        for cycle in range(int(2.0 * RATE_HZ)):
            if cycle:
                next_s += 1 / RATE_HZ
                time.sleep(max(0.0, next_s - time.monotonic()))
            k = rover.send_sync()
            rover.collect(k, timeout_s=0.01)
            rover.send_setpoints(drive)
        with plant._lock:  # the pilot's last frames (its RPDOs) have just been handled
            killed_sim_s = plant.sim_time_s
        killed_wall_s = time.time()
        time.sleep(1.0)
        rows = [r for r in watch.rows if r[0] >= killed_sim_s]
        if rows[0][1] < KILL_SPEED_RAD_S * 0.9:
            raise RuntimeError(f"{profile}: the wheels were not turning when killed")
        rest = next(t for t, v in rows if v < REST_RAD_S)
        emcy = []
        while (msg := sniffer.recv(timeout=0.0)) is not None:
            if 0x081 <= msg.arbitration_id <= 0x088 and msg.timestamp > killed_wall_s - 0.05:
                emcy.append(msg.timestamp)
        emcy_ms = (max(emcy) - killed_wall_s) * 1000 if emcy else None
        return (rest - killed_sim_s) * 1000, emcy_ms
    finally:
        stop.set()
        thread.join(10)
        plant.close()
        sniffer.shutdown()
        plant_bus.shutdown()
        pilot_bus.shutdown()


def startup_s(
    pilot_bus: can.BusABC, node_bus: can.BusABC, *, sdo_timeout_s: float = 0.3
) -> tuple[float, float]:
    """(s from configure to all 8 drives OPERATION ENABLED, s of it in the SDO set-up)."""
    nodes = PlantThread(node_bus, "cia402")
    try:
        config = dataclasses.replace(
            DrivesConfig.default(), sdo_timeout_s=sdo_timeout_s, configure_timeout_s=120.0
        )
        rover = Cia402RoverBus(
            pilot_bus,
            drives=config,
            config=RoverBusConfig(cycle_rate_hz=RATE_HZ),
        )
        start = time.monotonic()
        rover.configure()
        rover.start_nodes()
        rover.activate()
        zero = Setpoints((0.0,) * 6, (0.0,) * 2, drive_enabled=True)
        for _ in range(200):
            k = rover.send_sync()
            rover.collect(k, timeout_s=2.0)
            if all(d.state402 is State.OPERATION_ENABLED for d in rover.all_drives):
                break
            rover.send_setpoints(zero)
        else:
            raise RuntimeError("the drives did not reach OPERATION ENABLED")
        total = time.monotonic() - start
        rover.finalize()
        return total, rover.configure_time_s
    finally:
        nodes.stop()


def run() -> list[Figure]:
    cia402 = measure_cycles("cia402")
    rocky7 = measure_cycles("rocky7")
    codec = Codec.load()
    load = nominal_load(DrivesConfig.default(), codec=codec, cycle_rate_hz=RATE_HZ)
    rocky7_load = rocky7_nominal_load(codec.messages, cycle_rate_hz=RATE_HZ)
    channel = f"startup-{uuid.uuid4().hex[:8]}"
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    node_bus = can.Bus(interface="virtual", channel=channel)
    try:
        start_s, sdo_s = startup_s(pilot_bus, node_bus)
    finally:
        node_bus.shutdown()
        pilot_bus.shutdown()
    kill_ms, emcy_ms = stop_after_kill("cia402")
    rocky7_kill_ms, rocky7_emcy_ms = stop_after_kill("rocky7")
    return [
        Figure(
            "cia402_stop_after_kill_ms",
            kill_ms,
            "ms",
            target="<= 250 ms from the pilot's last frame to the wheels at rest (4.6 rad/s)",
            baseline=rocky7_kill_ms,
            baseline_name="rocky7 drives (200 ms command timeout)",
        ),
        Figure(
            "cia402_emcy_after_kill_ms",
            emcy_ms if emcy_ms is not None else float("nan"),
            "ms",
            target="the last drive's EMCY 0x8130 (heartbeat consumer 100 ms)",
            baseline=rocky7_emcy_ms,
            baseline_name="rocky7 EMCY COMMAND_TIMEOUT",
        ),
        Figure(
            "cia402_cycle_ms_median",
            statistics.median(cia402),
            "ms",
            target="<= 0.5 ms (14 TPDOs + 2 IMU frames in, heartbeat + SYNC + 8 RPDOs out)",
            baseline=statistics.median(rocky7),
            baseline_name="rocky7 RoverBus, same node side, same run",
        ),
        Figure(
            "cia402_cycle_ms_p99",
            sorted(cia402)[int(0.99 * len(cia402))],
            "ms",
            target="the same cycles, 99th percentile",
            baseline=sorted(rocky7)[int(0.99 * len(rocky7))],
            baseline_name="rocky7, p99",
        ),
        Figure(
            "cia402_load_50hz_pct",
            100 * load,
            "%",
            target="< 40 % of 1 Mbit/s, computed from the PDO mapping (worst-case stuffing)",
            baseline=100 * rocky7_load,
            baseline_name="rocky7 nominal (DBC)",
        ),
        Figure(
            "cia402_load_50hz_measured_pct",
            100 * measured_load("cia402"),
            "%",
            target="< 40 %: every frame on the bus over 10 s of lockstep cycles",
            baseline=100 * measured_load("rocky7"),
            baseline_name="rocky7 measured the same way",
        ),
        Figure(
            "cia402_startup_s",
            start_s,
            "s",
            target="<= 2 s on vcan0 (here: virtual bus, in process): SDO + NMT + 402 to "
            "OPERATION ENABLED, 8 drives",
            baseline=sdo_s,
            baseline_name="of which the SDO set-up",
        ),
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--startup-only", action="store_true")
    parser.add_argument("--socketcan", action="store_true", help="on vcan0 (scripts/vcan-vm)")
    parser.add_argument(
        "--sdo-timeout-s", type=float, default=0.3, help="wait for an SDO answer (the VM: 2)"
    )
    args = parser.parse_args()
    if not args.startup_only:
        for figure in run():
            print(figure)
        return 0
    channel = f"startup-{uuid.uuid4().hex[:8]}"
    opened = [
        can.Bus(interface="socketcan", channel="vcan0")
        if args.socketcan
        else can.Bus(interface="virtual", channel=channel)
        for _ in range(2)
    ]
    try:
        for attempt in range(3):
            total, sdo = startup_s(opened[0], opened[1], sdo_timeout_s=args.sdo_timeout_s)
            print(f"start-up {attempt + 1}: {total:.3f} s to OPERATION ENABLED, {sdo:.3f} s SDO")
    finally:
        for bus in opened:
            bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
