"""The plant loop's real-time factor: lockstep, the nine ECUs on a python-can ``virtual``
bus, driven by a minimal SYNC/command loop, on ``marsyard``.

More: ``docs/benchmarks.md`` (scripts.benches.bench_plant_loop).
"""

from __future__ import annotations

import itertools
import statistics
import time
from collections.abc import Callable

import can

from drivers.codec import Codec
from drivers.protocol import STEER_NODES, WHEEL_NODES, NmtCommand
from scripts.benches.figure import Figure
from vcan_sim.plant.loop import Plant
from vcan_sim.plant.rover_model import RoverModel
from vcan_sim.scenarios.reader import load_scenario

SCENARIO = "marsyard"
PERIOD_S = 0.02
SIM_S = 20.0
WARMUP_S = 2.0
RUNS = 5
WHEEL_RAD_S = 1.54  # 0.1 m/s, the paper's speed
_channels = itertools.count()


class MinimalPilot:
    """SYNC, receive every answer, send the eight commands: one lockstep cycle.

    The answers are received but not decoded: decoding them is the pilot's work (its own
    process in HIL, measured by its own benchmarks), not the plant's.
    """

    def __init__(self, bus: can.BusABC, plant: Plant, codec: Codec) -> None:
        self.bus = bus
        self.plant = plant
        self.codec = codec
        self.sync_counter = 0
        self.counters: dict[str, int] = {}

    def send(self, name: str, values: dict[str, float]) -> None:
        counter = self.counters.get(name, 0)
        self.counters[name] = (counter + 1) % 16
        self.bus.send(self.codec.encode(name, values, sequence=counter))

    def drain(self) -> int:
        self.plant.poll()
        n = 0
        while self.bus.recv(timeout=0.0) is not None:
            n += 1
        return n

    def cycle(self) -> None:
        self.bus.send(self.codec.encode("SYNC", {}, sequence=self.sync_counter))
        self.sync_counter = (self.sync_counter + 1) % 256
        self.drain()
        for node in WHEEL_NODES:
            self.send(f"WHEEL_CMD_{node[3:]}", {"mode": 1, "velocity_target": WHEEL_RAD_S})
        for node in STEER_NODES:
            self.send(f"STEER_CMD_{node[3:]}", {"mode": 1, "angle_target": 0.0})
        self.drain()


Rtf = tuple[float, float]
"""(wall-clock real-time factor, CPU-time real-time factor)."""


def timed(cycle: Callable[[], object]) -> Rtf:
    """Run ``SIM_S`` of cycles of ``cycle`` and return both real-time factors."""
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(round(SIM_S / PERIOD_S)):
        cycle()
    return SIM_S / (time.perf_counter() - t0), SIM_S / (time.process_time() - c0)


def plant_rtf(*, stereo_period_s: float | None) -> Rtf:
    channel = f"bench-plant-{next(_channels)}"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    plant = Plant.create(
        load_scenario(SCENARIO),
        bus=plant_bus,
        period_s=PERIOD_S,
        stereo_period_s=stereo_period_s,
        owns_bus=True,
    )
    try:
        pilot = MinimalPilot(pilot_bus, plant, plant.codec)
        pilot.drain()
        for command in (NmtCommand.START, NmtCommand.ENABLE_DRIVES):
            pilot.send("NMT", {"command": int(command), "node_id": 0})
        pilot.drain()
        for _ in range(round(WARMUP_S / PERIOD_S)):
            pilot.cycle()
        return timed(pilot.cycle)
    finally:
        plant.close()
        pilot_bus.shutdown()


def physics_rtf() -> Rtf:
    with RoverModel.create(load_scenario(SCENARIO)) as model:
        for i in range(6):
            model.set_wheel_velocity(i, target_rad_s=WHEEL_RAD_S, max_torque_nm=2.4)
        for _ in range(round(WARMUP_S / PERIOD_S)):
            model.step(PERIOD_S)
        return timed(lambda: model.step(PERIOD_S))


def medians(runs: list[Rtf]) -> Rtf:
    return statistics.median(r[0] for r in runs), statistics.median(r[1] for r in runs)


def run() -> list[Figure]:
    physics = medians([physics_rtf() for _ in range(RUNS)])
    no_camera = medians([plant_rtf(stereo_period_s=None) for _ in range(RUNS)])
    stereo = medians([plant_rtf(stereo_period_s=2.0) for _ in range(RUNS)])
    figures = []
    for index, suffix, clock in ((0, "", "wall clock"), (1, "_cpu", "CPU time")):
        figures += [
            Figure(
                f"plant_rtf_no_camera{suffix}",
                no_camera[index],
                "x_real",
                target=">= 20x real time",
                baseline=physics[index],
                baseline_name=f"physics alone (RoverModel.step), same scenario, {clock}",
            ),
            Figure(
                f"plant_rtf_stereo{suffix}",
                stereo[index],
                "x_real",
                target=">= 10x real time",
                baseline=no_camera[index],
                baseline_name=f"plant_rtf_no_camera{suffix}",
            ),
        ]
    return figures
