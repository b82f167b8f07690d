"""The nominal bus load of a CiA 402 rover, computed from its PDO mapping and the DBC.

Per SYNC period: the SYNC and the pilot's heartbeat (one byte each), one RPDO per drive
(controlword + target), the transmit PDOs the pilot maps (``Cia402Drive.pdo_plan``, their
sizes from the EDS, each every n-th SYNC for transmission type n); the drives' heartbeats
at their period; the IMU's DBC frames at their DBC rates. Bits per frame with worst-case
stuffing (``drivers.bus_stats.frame_bits_worst_case``).
"""

from __future__ import annotations

from dataclasses import dataclass

import canopen
from canopen.objectdictionary import ObjectDictionary, ODVariable

from drivers.bus_stats import frame_bits_worst_case, nominal_frame_rates
from drivers.cia402 import objects as co
from drivers.cia402.config import DrivesConfig
from drivers.cia402.drive import Cia402Drive, Cia402Steer, Cia402Wheel
from drivers.codec import Codec
from drivers.protocol import IMU_NODE, STEER_NODES, WHEEL_NODES


@dataclass(frozen=True, slots=True)
class FrameLoad:
    """One kind of frame: its name, payload bytes and frames per second."""

    name: str
    data_bytes: int
    per_s: float

    @property
    def bits_s(self) -> float:
        return self.per_s * frame_bits_worst_case(self.data_bytes)


def _bytes(od: ObjectDictionary, indices: tuple[int, ...]) -> int:
    bits = 0
    for index in indices:
        if index in od:
            entry = od[index]
            assert isinstance(entry, ODVariable)
            bits += len(entry)
    return (bits + 7) // 8


def frame_loads(drives: DrivesConfig, *, codec: Codec, cycle_rate_hz: float) -> list[FrameLoad]:
    """Every frame of the rover's cycle with its size and rate."""
    loads = [
        FrameLoad("SYNC", 1, cycle_rate_hz),
        FrameLoad("pilot heartbeat", 1, cycle_rate_hz),
    ]
    kinds: tuple[tuple[tuple[str, ...], type[Cia402Drive], str], ...] = (
        (WHEEL_NODES, Cia402Wheel, str(drives.wheel.eds)),
        (STEER_NODES, Cia402Steer, str(drives.steer.eds)),
    )
    for names, cls, eds in kinds:
        od = canopen.import_od(eds, drives.node_ids[names[0]])
        spec = drives.wheel if cls is Cia402Wheel else drives.steer
        drive = cls(
            names[0],
            node_id=drives.node_ids[names[0]],
            spec=spec,
            config=drives,
            object_dictionary=od,
            network=canopen.Network(),
        )
        rpdo = _bytes(od, (co.CONTROLWORD, cls.target_index))
        for name in names:
            loads.append(FrameLoad(f"{name} RPDO1", rpdo, cycle_rate_hz))
            for plan in drive.pdo_plan():
                size = _bytes(od, plan.objects)
                if size:
                    rate = cycle_rate_hz / plan.transmission_type
                    loads.append(FrameLoad(f"{name} TPDO{plan.number}", size, rate))
            loads.append(FrameLoad(f"{name} heartbeat", 1, 1000.0 / drives.drive_heartbeat_ms))
    imu = [m for m in codec.messages if m.node == IMU_NODE and m.sender == IMU_NODE]
    sync = [m for m in codec.messages if m.name == "SYNC"]
    rates = nominal_frame_rates([*sync, *imu], cycle_rate_hz=cycle_rate_hz)
    loads += [FrameLoad(m.name, m.length, rates[m.name]) for m in imu]
    return loads


def nominal_load(
    drives: DrivesConfig,
    *,
    codec: Codec,
    cycle_rate_hz: float = 50.0,
    bitrate_bit_s: int = 1_000_000,
) -> float:
    """Nominal load (fraction of ``bitrate_bit_s``) of the CiA 402 rover at ``cycle_rate_hz``."""
    loads = frame_loads(drives, codec=codec, cycle_rate_hz=cycle_rate_hz)
    return sum(f.bits_s for f in loads) / bitrate_bit_s
