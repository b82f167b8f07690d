"""The nine nodes of the Rocky 7 bus, built from the plant's parameters, in node-id order."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Generic, Protocol, TypeVar

import numpy as np

from drivers.codec import Codec
from drivers.protocol import IMU_NODE, STEER_NODES, WHEEL_NODES
from drivers.sync import ROCKY7_SYNC, SyncCounter
from vcan_sim.plant.ecus.cia402_drive import Cia402SteerDrive, Cia402WheelDrive
from vcan_sim.plant.ecus.imu import Imu, InertialTruth
from vcan_sim.plant.ecus.node import EcuNode
from vcan_sim.plant.ecus.steering_drive import SteerActuator, SteeringDrive
from vcan_sim.plant.ecus.wheel_drive import WheelActuator, WheelDrive
from vcan_sim.plant.params import RoverParams

if TYPE_CHECKING:
    from vcan_sim.plant.ecus.cia402_nodes import Cia402Router

BusNode = EcuNode | Cia402WheelDrive | Cia402SteerDrive
"""A node the plant runs: a rocky7 ``EcuNode`` or an emulated CiA 402 drive."""

W = TypeVar("W", WheelDrive, Cia402WheelDrive)
S = TypeVar("S", SteeringDrive, Cia402SteerDrive)


class RoverHardware(WheelActuator, SteerActuator, InertialTruth, Protocol):
    """Everything the electronics touch in the physics model."""


@dataclass(frozen=True, slots=True)
class RoverNodes(Generic[W, S]):
    """Six wheel drives (LF LM LR RF RM RR), two steering drives (LF RF) and the IMU.

    ``canopen`` routes the CANopen frames of CiA 402 drives (None: all nodes speak the
    DBC); ``sync_counter`` is how the SYNC counter runs on this bus.
    """

    wheels: tuple[W, ...]
    steering: tuple[S, ...]
    imu: Imu
    canopen: Cia402Router | None = None
    sync_counter: SyncCounter = ROCKY7_SYNC

    def __iter__(self) -> Iterator[BusNode]:
        """All nodes in node-id order (1..9)."""
        yield from self.wheels
        yield from self.steering
        yield self.imu

    def by_name(self, name: str) -> BusNode:
        """The node called ``name`` (``WD_LF`` … ``IMU``); KeyError if none."""
        for node in self:
            if node.name == name:
                return node
        raise KeyError(name)


def build_nodes(
    *,
    codec: Codec,
    hardware: RoverHardware,
    params: RoverParams,
    imu_rng: np.random.Generator,
    encoder_offsets_ticks: Sequence[int] = (0, 0, 0, 0, 0, 0),
) -> RoverNodes[WheelDrive, SteeringDrive]:
    """The emulated electronics of one rover on ``hardware``.

    ``encoder_offsets_ticks`` are the six counters at wheel angle 0 (incremental encoders
    power up at 0; tests move them next to the 2^32 wrap).
    """
    if len(encoder_offsets_ticks) != len(WHEEL_NODES):
        raise ValueError(f"need {len(WHEEL_NODES)} encoder offsets")
    wheels = tuple(
        WheelDrive(
            name,
            index=i,
            codec=codec,
            actuator=hardware,
            params=params.wheel_drive,
            encoder_offset_ticks=encoder_offsets_ticks[i],
        )
        for i, name in enumerate(WHEEL_NODES)
    )
    steering = tuple(
        SteeringDrive(
            name,
            index=i,
            codec=codec,
            actuator=hardware,
            params=params.steer_drive,
            steer_limit_rad=params.geometry.steer_limit_rad,
        )
        for i, name in enumerate(STEER_NODES)
    )
    imu = Imu(IMU_NODE, codec=codec, truth=hardware, params=params.imu, rng=imu_rng)
    return RoverNodes(wheels=wheels, steering=steering, imu=imu)


AnyRoverNodes = RoverNodes[Any, Any]
"""The plant's nodes, whichever the drive electronics."""
