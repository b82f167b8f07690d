"""The electronics of a CiA 402 Rocky 7: six wheel and two steering drives speaking CANopen
(``vcan_sim.plant.ecus.cia402_drive``, from ``dbc/morca_wheel_drive.eds`` and
``dbc/morca_steer_drive.eds``) and the IMU on ``dbc/rocky7.dbc``: a mixed bus.

``Cia402Router`` tells the plant which received frames are CANopen frames for the drives
(handed over raw) and which ids each drive owns (for the fault plan's targets).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import can
import numpy as np

from drivers.cia402.config import DEFAULT_NODE_IDS, IMU_NODE_ID, canopen_ids, packaged_eds
from drivers.codec import Codec
from drivers.protocol import IMU_NODE, STEER_NODES, WHEEL_NODES
from drivers.sync import CIA301_SYNC
from vcan_sim.plant.ecus.cia402_drive import Cia402SteerDrive, Cia402WheelDrive
from vcan_sim.plant.ecus.cia402_ecu import Cia402Ecu
from vcan_sim.plant.ecus.imu import Imu
from vcan_sim.plant.ecus.rover_nodes import RoverHardware, RoverNodes
from vcan_sim.plant.params import RoverParams

WHEEL_EDS = "morca_wheel_drive.eds"
STEER_EDS = "morca_steer_drive.eds"


class Cia402Router:
    """Which frames the plant hands to the CiA 402 drives, and who owns each id."""

    def __init__(self, drives: Sequence[Cia402Ecu]) -> None:
        self.drives = tuple(drives)
        owners: dict[int, tuple[str, str]] = {}
        sent: set[int] = set()
        received: set[int] = set()
        for drive in self.drives:
            for kind, frame_id in canopen_ids(drive.node_id).items():
                owners[frame_id] = (drive.name, f"{kind}_{drive.name}")
                (received if kind.startswith(("RPDO", "SDO_RX")) else sent).add(frame_id)
        self.owners: Mapping[int, tuple[str, str]] = owners
        """Every CANopen id of a drive -> (its node, the frame's name: ``RPDO1_WD_LF``), the
        fault plan's targets."""
        self.sent_ids = frozenset(sent)
        """Ids the drives send (the plant ignores them when it hears them back)."""
        self._received = frozenset(received)

    def claims(self, msg: can.Message) -> bool:
        """A frame for the drives: CiA 301 NMT (2 bytes), an RPDO, an SDO request, or a
        heartbeat of a node that is no drive and not the IMU (the pilot's)."""
        frame_id = msg.arbitration_id
        if msg.is_extended_id:
            return False
        if frame_id == 0:
            return len(msg.data) == 2
        if frame_id in self._received:
            return True
        return (
            0x700 < frame_id <= 0x77F
            and frame_id not in self.sent_ids
            and (frame_id != 0x700 + IMU_NODE_ID)
        )


def build_cia402_nodes(
    *,
    codec: Codec,
    hardware: RoverHardware,
    params: RoverParams,
    imu_rng: np.random.Generator,
    encoder_offsets_ticks: Sequence[int] = (0, 0, 0, 0, 0, 0),
    node_ids: Mapping[str, int] = DEFAULT_NODE_IDS,
    wheel_eds: Path | None = None,
    steer_eds: Path | None = None,
) -> RoverNodes[Cia402WheelDrive, Cia402SteerDrive]:
    """The emulated electronics of a CiA 402 rover on ``hardware``."""
    if len(encoder_offsets_ticks) != len(WHEEL_NODES):
        raise ValueError(f"need {len(WHEEL_NODES)} encoder offsets")
    wheel_path = wheel_eds or packaged_eds(WHEEL_EDS)
    steer_path = steer_eds or packaged_eds(STEER_EDS)
    wheels = tuple(
        Cia402WheelDrive(
            name,
            node_id=node_ids[name],
            eds=wheel_path,
            index=i,
            actuator=hardware,
            params=params.wheel_drive,
            encoder_offset_ticks=encoder_offsets_ticks[i],
        )
        for i, name in enumerate(WHEEL_NODES)
    )
    steering = tuple(
        Cia402SteerDrive(
            name,
            node_id=node_ids[name],
            eds=steer_path,
            index=i,
            actuator=hardware,
            params=params.steer_drive,
            steer_limit_rad=params.geometry.steer_limit_rad,
        )
        for i, name in enumerate(STEER_NODES)
    )
    imu = Imu(IMU_NODE, codec=codec, truth=hardware, params=params.imu, rng=imu_rng)
    return RoverNodes(
        wheels=wheels,
        steering=steering,
        imu=imu,
        canopen=Cia402Router((*wheels, *steering)),
        sync_counter=CIA301_SYNC,
    )
