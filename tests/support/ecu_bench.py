"""The nine emulated nodes on simple hardware, with a pilot's side of the protocol (the
ECU unit tests)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import can
import numpy as np

from drivers.codec import Codec, Frame, SignalValue
from drivers.protocol import NmtCommand, WheelMode
from vcan_sim.plant.ecus.rover_nodes import RoverNodes, build_nodes
from vcan_sim.plant.ecus.steering_drive import SteeringDrive
from vcan_sim.plant.ecus.wheel_drive import WheelDrive
from vcan_sim.plant.params import DEFAULT_PARAMS, RoverParams

PERIOD_S = 0.02


class SimpleHardware:
    """Wheels as inertias behind a torque-limited velocity servo; steering that follows."""

    inertia_kg_m2 = 0.01

    def __init__(self) -> None:
        self.targets = [0.0] * 6
        self.max_torques = [0.0] * 6
        self.angles = [0.0] * 6
        self.velocities = [0.0] * 6
        self.torques = [0.0] * 6
        self.blocked = [False] * 6
        self.steer = [0.0, 0.0]
        self.steer_targets = [0.0, 0.0]
        self.steer_torques = [0.0, 0.0]
        self.rates = (0.0, 0.0, 0.0)
        self.gravity = (0.0, 0.0, -9.80665)

    def set_wheel_velocity(self, index: int, *, target_rad_s: float, max_torque_nm: float) -> None:
        self.targets[index] = target_rad_s
        self.max_torques[index] = max_torque_nm

    def wheel_state(self, index: int) -> tuple[float, float, float]:
        return self.angles[index], self.velocities[index], self.torques[index]

    def set_steer_position(self, index: int, *, target_rad: float, max_torque_nm: float) -> None:
        self.steer_targets[index] = target_rad
        self.steer_torques[index] = max_torque_nm

    def steer_state(self, index: int) -> tuple[float, float]:
        return self.steer[index], 0.0

    def body_rates_rad_s(self) -> tuple[float, float, float]:
        return self.rates

    def gravity_in_body(self) -> tuple[float, float, float]:
        return self.gravity

    def step(self, dt_s: float) -> None:
        for i in range(6):
            limit = self.max_torques[i]
            wanted = self.inertia_kg_m2 * (self.targets[i] - self.velocities[i]) / dt_s
            torque = max(-limit, min(limit, wanted))
            if self.blocked[i]:
                self.velocities[i] = 0.0
                torque = math.copysign(limit, self.targets[i]) if self.targets[i] else 0.0
            else:
                self.velocities[i] += torque / self.inertia_kg_m2 * dt_s
                self.angles[i] += self.velocities[i] * dt_s
            self.torques[i] = torque
        for i in range(2):
            if self.steer_torques[i] > 0:
                self.steer[i] = self.steer_targets[i]


class Bench:
    """The nine nodes on ``SimpleHardware`` with a pilot's side of the protocol."""

    def __init__(self, params: RoverParams = DEFAULT_PARAMS, *, seed: int = 1) -> None:
        self.codec = Codec.load()
        self.hw = SimpleHardware()
        self.nodes: RoverNodes[WheelDrive, SteeringDrive] = build_nodes(
            codec=self.codec, hardware=self.hw, params=params, imu_rng=np.random.default_rng(seed)
        )
        self.now_s = 0.0
        self.sync_counter = 0
        self.counters: dict[str, int] = {}
        self.sent: list[Frame] = []
        for node in self.nodes:
            node.power_on(self.now_s)
        self.collect()

    def collect(self) -> list[Frame]:
        frames = []
        for node in self.nodes:
            for msg in node.take_outbox():
                decoded = self.codec.decode(msg)
                assert isinstance(decoded, Frame), decoded
                frames.append(decoded)
        self.sent.extend(frames)
        return frames

    def deliver(self, msg: can.Message) -> None:
        decoded = self.codec.decode(msg)
        for node in self.nodes:
            node.receive(decoded, now_s=self.now_s)

    def command(self, name: str, values: Mapping[str, SignalValue]) -> can.Message:
        counter = self.counters.get(name, 0)
        self.counters[name] = (counter + 1) % 16
        msg = self.codec.encode(name, values, sequence=counter)
        self.deliver(msg)
        return msg

    def nmt(self, command: NmtCommand, node_id: int = 0) -> None:
        self.command("NMT", {"command": int(command), "node_id": node_id})

    def cycle(self) -> list[Frame]:
        """One lockstep cycle: SYNC → actuate, physics, sample → answers."""
        for node in self.nodes:
            node.actuate(PERIOD_S)
        self.hw.step(PERIOD_S)
        self.now_s += PERIOD_S
        for node in self.nodes:
            node.after_step(self.now_s, PERIOD_S)
            node.answer_sync(self.sync_counter, self.now_s)
        self.sync_counter = (self.sync_counter + 1) % 256
        return self.collect()

    def drive_all(self, velocity_rad_s: float, mode: WheelMode = WheelMode.VELOCITY) -> None:
        for node in self.nodes.wheels:
            self.command(
                f"WHEEL_CMD_{node.name[3:]}", {"mode": int(mode), "velocity_target": velocity_rad_s}
            )

    def start_and_enable(self) -> None:
        self.nmt(NmtCommand.START)
        self.nmt(NmtCommand.ENABLE_DRIVES)


def named(frames: list[Frame], name: str) -> list[Frame]:
    return [f for f in frames if f.name == name]
