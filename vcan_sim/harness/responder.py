"""A small fake of the rover's nodes that honours the CAN contract (``docs/can-protocol.md``).

More: ``docs/harness.md`` (vcan_sim.harness.responder).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
from dataclasses import asdict, dataclass, field

import can

from drivers.bus_config import BusConfig, open_bus
from drivers.bus_stats import BusStats
from drivers.codec import Codec, Frame
from drivers.protocol import (
    ALL_NODES,
    IMU_NODE,
    PILOT_NODE,
    STEER_NODES,
    WHEEL_NODES,
    DriveState,
    EmcyCode,
    NmtCommand,
    NmtState,
    SteerMode,
    WheelMode,
    diag_due,
    emcy_name,
    heartbeat_name,
    steer_cmd_name,
    steer_status_name,
    wheel_cmd_name,
    wheel_diag_name,
    wheel_status_name,
)
from drivers.receive_path import ReceivePath
from drivers.rover_config import RoverBusConfig

ENCODER_MODULUS = 2**32


@dataclass(frozen=True)
class ResponderSpec:
    """How the fake nodes behave (JSON-serialisable, to cross a process boundary)."""

    silent_nodes: tuple[str, ...] = ()
    late_nodes: tuple[str, ...] = ()
    emcy: tuple[tuple[str, str], ...] = ()
    start_operational: bool = False
    initial_ticks: int = 0
    heartbeat_every_syncs: int = 10
    imu_rate_rad_s: tuple[float, float, float] = (0.0125, -0.025, 0.05)
    tilt_rad: tuple[float, float] = (0.05, -0.04)
    diag_current_a: float = 1.25
    diag_temperature_c: float = 31.5
    ticks_per_wheel_rev: int = field(default=RoverBusConfig().encoder_ticks_per_wheel_rev)
    cycle_period_s: float = 1.0 / RoverBusConfig().cycle_rate_hz

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> ResponderSpec:
        raw = json.loads(text)
        raw["silent_nodes"] = tuple(raw["silent_nodes"])
        raw["late_nodes"] = tuple(raw["late_nodes"])
        raw["emcy"] = tuple((node, code) for node, code in raw["emcy"])
        raw["imu_rate_rad_s"] = tuple(raw["imu_rate_rad_s"])
        raw["tilt_rad"] = tuple(raw["tilt_rad"])
        return cls(**raw)


@dataclass
class _Node:
    name: str
    nmt_state: NmtState
    drive_enabled: bool = False
    counter: int = 0
    emcy_pending: str | None = None
    ticks: int = 0
    velocity_rad_s: float = 0.0
    wheel_mode: WheelMode = WheelMode.IDLE
    angle_rad: float = 0.0
    steer_mode: SteerMode = SteerMode.IDLE

    def next_counter(self) -> int:
        value = self.counter
        self.counter = (self.counter + 1) % 16
        return value


class Responder:
    """The fake nodes: ``handle(msg)`` returns the frames to send in answer."""

    def __init__(self, spec: ResponderSpec, codec: Codec) -> None:
        self.spec = spec
        self.codec = codec
        state = NmtState.OPERATIONAL if spec.start_operational else NmtState.PRE_OPERATIONAL
        self.nodes = {n: _Node(n, state, ticks=spec.initial_ticks) for n in ALL_NODES}
        for node, code in spec.emcy:
            self.nodes[node].emcy_pending = code
        own_ids = [m.frame_id for m in codec.messages if m.sender != PILOT_NODE]
        self.receive = ReceivePath(codec, stats=BusStats(), ignore_ids=own_ids)
        self._cmd = {codec.info(wheel_cmd_name(n)).frame_id: n for n in WHEEL_NODES}
        self._steer = {codec.info(steer_cmd_name(n)).frame_id: n for n in STEER_NODES}
        self._deferred: list[can.Message] = []
        self.syncs = 0

    def _heartbeat(self, node: _Node) -> can.Message:
        return self.codec.encode(
            heartbeat_name(node.name),
            {"nmt_state": int(node.nmt_state), "drive_enabled": int(node.drive_enabled)},
            sequence=node.next_counter(),
        )

    def handle(self, msg: can.Message) -> list[can.Message]:
        frame = self.receive.process(msg, now_s=0.0)
        if not isinstance(frame, Frame):
            return []
        if frame.name == "SYNC":
            return self._on_sync(frame.sequence)
        if frame.name == "NMT":
            return self._on_nmt(int(frame.signals["command"]), int(frame.signals["node_id"]))
        if frame.frame_id in self._cmd:
            node = self.nodes[self._cmd[frame.frame_id]]
            node.wheel_mode = WheelMode(int(frame.signals["mode"]))
            node.velocity_rad_s = float(frame.signals["velocity_target"])
        elif frame.frame_id in self._steer:
            node = self.nodes[self._steer[frame.frame_id]]
            node.steer_mode = SteerMode(int(frame.signals["mode"]))
            if node.steer_mode is SteerMode.POSITION and node.drive_enabled:
                node.angle_rad = float(frame.signals["angle_target"])
        return []

    def _on_nmt(self, command: int, node_id: int) -> list[can.Message]:
        out = []
        for index, name in enumerate(ALL_NODES, start=1):
            if node_id not in (0, index):
                continue
            node = self.nodes[name]
            before = (node.nmt_state, node.drive_enabled)
            if command == NmtCommand.START:
                node.nmt_state = NmtState.OPERATIONAL
            elif command == NmtCommand.STOP:
                node.nmt_state = NmtState.STOPPED
                node.drive_enabled = False
            elif command == NmtCommand.ENTER_PRE_OPERATIONAL:
                node.nmt_state = NmtState.PRE_OPERATIONAL
                node.drive_enabled = False
            elif command == NmtCommand.RESET_NODE:
                node.nmt_state = NmtState.PRE_OPERATIONAL
                node.drive_enabled = False
                node.counter = 0
            elif command == NmtCommand.ENABLE_DRIVES:
                node.drive_enabled = node.nmt_state is NmtState.OPERATIONAL
            elif command == NmtCommand.DISABLE_DRIVES:
                node.drive_enabled = False
            if (node.nmt_state, node.drive_enabled) != before:
                out.append(self._heartbeat(node))
        return out

    def _on_sync(self, counter: int) -> list[can.Message]:
        self.syncs += 1
        out, self._deferred = self._deferred, []
        period = self.spec.cycle_period_s
        for name, node in self.nodes.items():
            if self.syncs % self.spec.heartbeat_every_syncs == 0:
                out.append(self._heartbeat(node))
            answering = node.nmt_state in (NmtState.PRE_OPERATIONAL, NmtState.OPERATIONAL)
            if not answering or name in self.spec.silent_nodes:
                continue
            answers = self._answers(node, counter, period)
            if node.emcy_pending is not None:
                code = EmcyCode[node.emcy_pending]
                out.append(
                    self.codec.encode(
                        emcy_name(name),
                        {"error_code": int(code), "error_register": 0x08, "info": 1.5},
                        sequence=node.next_counter(),
                    )
                )
                node.emcy_pending = None
            if name in self.spec.late_nodes:
                self._deferred.extend(answers)
            else:
                out.extend(answers)
        return out

    def _answers(self, node: _Node, counter: int, period_s: float) -> list[can.Message]:
        encode, name = self.codec.encode, node.name
        state = int(DriveState.ENABLED if node.drive_enabled else DriveState.DISABLED)
        if name in WHEEL_NODES:
            moving = node.drive_enabled and node.wheel_mode is WheelMode.VELOCITY
            velocity = max(-10.235, min(10.235, node.velocity_rad_s)) if moving else 0.0
            step = velocity * period_s * self.spec.ticks_per_wheel_rev / (2 * math.pi)
            node.ticks = (node.ticks + round(step)) % ENCODER_MODULUS
            status = {
                "position": node.ticks,
                "velocity": velocity,
                "state": state,
                "current_limited": 0,
                "overtemp_warning": 0,
            }
            answers = [encode(wheel_status_name(name), status, sequence=counter)]
            if diag_due(counter):
                diag = {
                    "current": self.spec.diag_current_a,
                    "temperature": self.spec.diag_temperature_c,
                    "bus_voltage": 24.0,
                    "fault_overcurrent": 0,
                    "fault_overtemp": 0,
                    "fault_encoder": 0,
                    "fault_undervoltage": 0,
                    "fault_cmd_timeout": 0,
                }
                answers.append(encode(wheel_diag_name(name), diag, sequence=counter))
            return answers
        if name in STEER_NODES:
            status = {"angle": node.angle_rad, "rate": 0.0, "state": state, "at_limit": 0}
            return [encode(steer_status_name(name), status, sequence=counter)]
        assert name == IMU_NODE
        rate_x, rate_y, rate_z = self.spec.imu_rate_rad_s
        roll, pitch = self.spec.tilt_rad
        return [
            encode(
                "IMU_RATE", {"rate_x": rate_x, "rate_y": rate_y, "rate_z": rate_z}, sequence=counter
            ),
            encode(
                "IMU_TILT",
                {"roll": roll, "pitch": pitch, "temperature": 20.0, "accel_valid": 1},
                sequence=counter,
            ),
        ]


def serve(bus: can.BusABC, spec: ResponderSpec, stop: threading.Event, *, codec: Codec) -> None:
    """Answer on ``bus`` until ``stop`` is set."""
    responder = Responder(spec, codec)
    while not stop.is_set():
        msg = bus.recv(timeout=0.02)
        if msg is None:
            continue
        for answer in responder.handle(msg):
            bus.send(answer)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="fake Rocky 7 CAN nodes")
    parser.add_argument("--bus", required=True, help="INTERFACE:CHANNEL")
    parser.add_argument("--spec", required=True, help="ResponderSpec as JSON")
    args = parser.parse_args(argv)
    spec = ResponderSpec.from_json(args.spec)
    codec = Codec.load()
    stop = threading.Event()

    def wait_for_eof() -> None:
        sys.stdin.read()
        stop.set()

    bus = open_bus(BusConfig.parse(args.bus))
    try:
        threading.Thread(target=wait_for_eof, name="stdin-eof", daemon=True).start()
        print("ready", flush=True)
        serve(bus, spec, stop, codec=codec)
    finally:
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
