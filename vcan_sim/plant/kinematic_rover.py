"""The plant's emulated electronics (the rocky7 DBC nodes, or the CiA 402 drives with the
DBC IMU) in the real ``vcan_sim.plant.loop.Plant`` loop on a kinematic rover instead of
pybullet: the node side of the drive-profile contract tests and of the CAN benchmarks.

More: ``docs/plant.md`` (vcan_sim.plant.kinematic_rover).
"""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, cast

import can
import numpy as np

from drivers.bus_config import BusConfig, open_bus
from drivers.codec import Codec
from vcan_sim.plant.ecus.cia402_nodes import build_cia402_nodes
from vcan_sim.plant.ecus.rover_nodes import AnyRoverNodes, build_nodes
from vcan_sim.plant.faults import FaultPlan
from vcan_sim.plant.loop import Plant
from vcan_sim.plant.params import DEFAULT_PARAMS
from vcan_sim.plant.rover_model import RoverModel, TruthPose

Profile = Literal["rocky7", "cia402"]
PROFILES: tuple[Profile, ...] = ("rocky7", "cia402")


@dataclass
class KinematicRover:
    """Six wheels and two steering joints that do what their drives ask (see the module)."""

    wheel_angle_rad: list[float] = field(default_factory=lambda: [0.0] * 6)
    wheel_velocity_rad_s: list[float] = field(default_factory=lambda: [0.0] * 6)
    wheel_torque_nm: list[float] = field(default_factory=lambda: [0.0] * 6)
    steer_angle_rad: list[float] = field(default_factory=lambda: [0.0] * 2)
    steer_rate_rad_s: list[float] = field(default_factory=lambda: [0.0] * 2)
    _wheel_target: list[tuple[float, float]] = field(default_factory=lambda: [(0.0, 0.0)] * 6)
    _steer_target: list[tuple[float, float]] = field(default_factory=lambda: [(0.0, 0.0)] * 2)

    def set_wheel_velocity(self, index: int, *, target_rad_s: float, max_torque_nm: float) -> None:
        self._wheel_target[index] = (target_rad_s, max_torque_nm)

    def wheel_state(self, index: int) -> tuple[float, float, float]:
        return (
            self.wheel_angle_rad[index],
            self.wheel_velocity_rad_s[index],
            self.wheel_torque_nm[index],
        )

    def set_steer_position(self, index: int, *, target_rad: float, max_torque_nm: float) -> None:
        self._steer_target[index] = (target_rad, max_torque_nm)

    def steer_state(self, index: int) -> tuple[float, float]:
        return self.steer_angle_rad[index], self.steer_rate_rad_s[index]

    def body_rates_rad_s(self) -> tuple[float, float, float]:
        return (0.0, 0.0, 0.0)

    def gravity_in_body(self) -> tuple[float, float, float]:
        return (0.0, 0.0, -9.80665)

    def step(self, dt_s: float) -> None:
        for i, (target, torque) in enumerate(self._wheel_target):
            if torque > 0:
                self.wheel_velocity_rad_s[i] = target
            self.wheel_angle_rad[i] += self.wheel_velocity_rad_s[i] * dt_s
            self.wheel_torque_nm[i] = 0.1 if torque > 0 else 0.0
        for i, (target, torque) in enumerate(self._steer_target):
            before = self.steer_angle_rad[i]
            if torque > 0:
                self.steer_angle_rad[i] = target
            self.steer_rate_rad_s[i] = (self.steer_angle_rad[i] - before) / dt_s

    def truth_pose(self) -> TruthPose:
        return TruthPose(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def close(self) -> None:
        pass


def build_plant(
    bus: can.BusABC, profile: Profile, *, encoder_offsets_ticks: Sequence[int] = (0,) * 6
) -> tuple[Plant, KinematicRover]:
    """The real plant loop with the ``profile``'s electronics on a ``KinematicRover``."""
    codec = Codec.load()
    rover = KinematicRover()
    build = build_cia402_nodes if profile == "cia402" else build_nodes
    nodes: AnyRoverNodes = build(
        codec=codec,
        hardware=rover,
        params=DEFAULT_PARAMS,
        imu_rng=np.random.default_rng(7),
        encoder_offsets_ticks=encoder_offsets_ticks,
    )
    faults = FaultPlan(
        (),
        codec=codec,
        rng=np.random.default_rng(8),
        owners=nodes.canopen.owners if nodes.canopen is not None else None,
    )
    plant = Plant(
        model=cast(RoverModel, rover),
        bus=bus,
        codec=codec,
        nodes=nodes,
        faults=faults,
        stereo_period_s=None,
    )
    plant.power_on()
    return plant, rover


class PlantThread:
    """``build_plant`` served on a thread of this process until ``stop``."""

    def __init__(self, bus: can.BusABC, profile: Profile, **options: Sequence[int]) -> None:
        self.plant, self.rover = build_plant(bus, profile, **options)
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self.plant.run, args=(self._stop,), name=f"plant-nodes-{profile}"
        )
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        self.plant.close()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--bus", required=True, help="python-can bus, e.g. udp_multicast:GROUP")
    parser.add_argument("--profile", choices=PROFILES, required=True)
    args = parser.parse_args(argv)
    bus = open_bus(BusConfig.parse(args.bus))
    try:
        nodes = PlantThread(bus, args.profile)
        print("ready", flush=True)
        sys.stdin.read()  # the parent closes our standard input to stop us
        nodes.stop()
    finally:
        bus.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
