"""A minimal pilot for the plant's HIL tests: ``MiniPilot`` is the pilot's side of the
protocol, as small as it can be. It speaks only through a real python-can bus with the DBC
codec (SYNC, NMT, WHEEL_CMD, STEER_CMD out; every answer decoded), and runs the plant
in-process in lockstep by calling ``plant.poll()`` after each batch it sends, so a test is
single-threaded and repeatable.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import can

from drivers.codec import Codec, Frame, Rejection, SignalValue
from drivers.protocol import STEER_NODES, WHEEL_NODES, NmtCommand
from pilot.stereo_frame import StereoFrame
from vcan_sim.plant.loop import Plant, TruthSample
from vcan_sim.plant.params import DEFAULT_PARAMS, RoverParams
from vcan_sim.scenarios.model import FaultSpec, Scenario
from vcan_sim.scenarios.reader import parse_scenario

_channels = itertools.count()


@dataclass
class Recorder:
    """A plant output that keeps what it is given (truth every cycle, stereo frames)."""

    truths: list[TruthSample] = field(default_factory=list)
    frames: list[StereoFrame] = field(default_factory=list)

    def truth(self, sample: TruthSample) -> None:
        self.truths.append(sample)

    def stereo(self, frame: StereoFrame) -> None:
        self.frames.append(frame)


class MiniPilot:
    """SYNC producer and command sender on ``bus``, driving an in-process lockstep plant."""

    def __init__(self, bus: can.BusABC, plant: Plant, codec: Codec) -> None:
        self.bus = bus
        self.plant = plant
        self.codec = codec
        self.sync_counter = 0
        self._counters: dict[str, int] = {}
        self.received: list[Frame | Rejection] = []

    def send(self, name: str, values: Mapping[str, SignalValue]) -> can.Message:
        """Encode and send ``name`` with the next value of its rolling counter."""
        counter = self._counters.get(name, 0)
        self._counters[name] = (counter + 1) % 16
        msg = self.codec.encode(name, values, sequence=counter)
        self.bus.send(msg)
        return msg

    def send_raw(self, msg: can.Message) -> None:
        self.bus.send(msg)

    def nmt(self, command: NmtCommand, node_id: int = 0) -> list[Frame | Rejection]:
        self.send("NMT", {"command": int(command), "node_id": node_id})
        return self.exchange()

    def exchange(self) -> list[Frame | Rejection]:
        """Let the plant handle what was sent; return what it answered (decoded)."""
        self.plant.poll()
        out: list[Frame | Rejection] = []
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            out.append(self.codec.decode(msg))
        self.received.extend(out)
        return out

    def sync(self) -> list[Frame | Rejection]:
        """One SYNC (the counter runs on modulo 256) and the answers to it."""
        self.bus.send(self.codec.encode("SYNC", {}, sequence=self.sync_counter))
        self.sync_counter = (self.sync_counter + 1) % 256
        return self.exchange()

    def command(
        self, *, wheel_rad_s: float | Sequence[float] = 0.0, steer_rad: float = 0.0, mode: int = 1
    ) -> None:
        speeds = [wheel_rad_s] * 6 if isinstance(wheel_rad_s, int | float) else wheel_rad_s
        for node, speed in zip(WHEEL_NODES, speeds, strict=True):
            self.send(f"WHEEL_CMD_{node[3:]}", {"mode": mode, "velocity_target": speed})
        for node in STEER_NODES:
            self.send(f"STEER_CMD_{node[3:]}", {"mode": 1, "angle_target": steer_rad})
        self.exchange()

    def cycle(
        self, *, wheel_rad_s: float | Sequence[float] = 0.0, steer_rad: float = 0.0
    ) -> list[Frame]:
        """SYNC, answers, then the commands of this cycle (the DESIGN §3 pattern)."""
        answers = [f for f in self.sync() if isinstance(f, Frame)]
        self.command(wheel_rad_s=wheel_rad_s, steer_rad=steer_rad)
        return answers

    def run(
        self, seconds: float, *, wheel_rad_s: float | Sequence[float] = 0.0, steer_rad: float = 0.0
    ) -> list[Frame]:
        """``seconds`` of cycles with the same commands; every answer, in order."""
        frames: list[Frame] = []
        for _ in range(round(seconds / self.plant.period_s)):
            frames += self.cycle(wheel_rad_s=wheel_rad_s, steer_rad=steer_rad)
        return frames

    def start_drives(self) -> None:
        self.nmt(NmtCommand.START)
        self.nmt(NmtCommand.ENABLE_DRIVES)


@dataclass
class PlantBench:
    """The plant, the MiniPilot driving it and what the plant output."""

    plant: Plant
    pilot: MiniPilot
    recorder: Recorder


def open_bench(
    scenario: Scenario,
    *,
    params: RoverParams = DEFAULT_PARAMS,
    faults: Sequence[FaultSpec] = (),
    stereo_period_s: float | None = None,
    encoder_offsets_ticks: Sequence[int] = (0, 0, 0, 0, 0, 0),
    render_workers: bool = False,
) -> PlantBench:
    """The plant of ``scenario`` on a fresh ``virtual`` channel, and a MiniPilot on it."""
    channel = f"plant-test-{next(_channels)}"
    plant_bus = can.Bus(interface="virtual", channel=channel)
    pilot_bus = can.Bus(interface="virtual", channel=channel)
    recorder = Recorder()
    try:
        plant = Plant.create(
            scenario,
            bus=plant_bus,
            params=params,
            extra_faults=faults,
            stereo_period_s=stereo_period_s,
            outputs=[recorder],
            encoder_offsets_ticks=encoder_offsets_ticks,
            owns_bus=True,
            render_workers=render_workers,
        )
    except BaseException:
        plant_bus.shutdown()
        pilot_bus.shutdown()
        raise
    return PlantBench(plant, MiniPilot(pilot_bus, plant, plant.codec), recorder)


def close_bench(bench: PlantBench) -> None:
    bench.plant.close()
    bench.pilot.bus.shutdown()


def scenario_text(text: str, tmp_path: Path | None = None) -> Scenario:
    """A scenario written in the test (``tmp_path`` for relative files)."""
    return parse_scenario(text, source="test", base_dir=tmp_path)


def named(frames: Sequence[Frame | Rejection], name: str) -> list[Frame]:
    return [f for f in frames if isinstance(f, Frame) and f.name == name]
