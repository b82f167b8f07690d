"""What the pilot must know of a rover's CiA 402 drives: ids, EDS files, units, limits.

``DrivesConfig`` is built from the ``[drives]`` section of the service configuration
(``docs/configuration.md``); ``docs/drives.md`` explains each number for a team mapping
its own drives. Positions are in the drive's position units (encoder increments at the
motor unless the drive's factor group says otherwise), velocities in position units per
second; ``DriveUnits`` turns them into rad and rad/s at the wheel or steering joint.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from drivers.cia402.objects import MODE_NAMES, Mode
from drivers.protocol import STEER_NODES, WHEEL_NODES
from pilot.geometry import ROCKY7

DEFAULT_NODE_IDS: Mapping[str, int] = {
    name: index + 1 for index, name in enumerate((*WHEEL_NODES, *STEER_NODES))
}
"""WD_LF..WD_RR = 1..6, SD_LF, SD_RF = 7, 8 (the IMU keeps its DBC node, 9)."""

IMU_NODE_ID = 9
"""The IMU speaks ``dbc/rocky7.dbc`` (ids 0x089, 0x189, 0x289, 0x709): no drive may use 9."""


def canopen_ids(node_id: int) -> dict[str, int]:
    """The COB-IDs of the CiA 301 predefined connection set of ``node_id``, by service."""
    ids = {"EMCY": 0x80 + node_id, "SDO_TX": 0x580 + node_id, "SDO_RX": 0x600 + node_id}
    ids["HEARTBEAT"] = 0x700 + node_id
    for n in range(4):
        ids[f"TPDO{n + 1}"] = 0x180 + 0x100 * n + node_id
        ids[f"RPDO{n + 1}"] = 0x200 + 0x100 * n + node_id
    return ids


def frame_names(node_ids: Mapping[str, int] = DEFAULT_NODE_IDS) -> dict[str, int]:
    """CANopen frames by name (``RPDO1_WD_LF`` ...), as fault plans name them."""
    return {
        f"{service}_{name}": frame_id
        for name, node_id in node_ids.items()
        for service, frame_id in canopen_ids(node_id).items()
    }


def packaged_eds(name: str) -> Path:
    """The path of an EDS file shipped in ``dbc/`` (``morca_wheel_drive.eds`` ...)."""
    return Path(str(resources.files("dbc").joinpath(name)))


@dataclass(frozen=True, slots=True)
class DriveUnits:
    """Position units per joint revolution: encoder counts per motor turn x gear ratio."""

    encoder_counts_per_rev: int
    gear_ratio: float

    def __post_init__(self) -> None:
        if self.encoder_counts_per_rev <= 0 or self.gear_ratio <= 0:
            raise ValueError("encoder_counts_per_rev and gear_ratio must be > 0")

    @property
    def units_per_rad(self) -> float:
        return self.encoder_counts_per_rev * self.gear_ratio / (2.0 * math.pi)

    def to_rad(self, units: float) -> float:
        return units / self.units_per_rad

    def from_rad(self, rad: float) -> int:
        """Joint rad (or rad/s, rad/s²) to the nearest drive unit (per s, per s²)."""
        return round(rad * self.units_per_rad)


@dataclass(frozen=True, slots=True)
class DriveSpec:
    """One kind of drive (the six wheels, or the two steering drives)."""

    eds: Path
    mode: Mode
    units: DriveUnits
    max_velocity_rad_s: float
    acceleration_rad_s2: float
    quick_stop_deceleration_rad_s2: float
    max_angle_rad: float = math.inf
    """Steering only: the command saturation (rad either side of straight)."""
    temperature_index: int = 0x2001
    """Where the EDS keeps the winding temperature (INTEGER16, 0.1 °C); 0: none."""

    def __post_init__(self) -> None:
        for name in ("max_velocity_rad_s", "acceleration_rad_s2", "quick_stop_deceleration_rad_s2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0")


@dataclass(frozen=True, slots=True)
class DrivesConfig:
    """The CiA 402 side of a rover: the two drive kinds, the node ids and the timing."""

    wheel: DriveSpec
    steer: DriveSpec
    node_ids: Mapping[str, int] = field(default_factory=lambda: dict(DEFAULT_NODE_IDS))
    pilot_node_id: int = 127
    """The pilot's node id: its heartbeat (0x700 + id) is what the drives consume."""
    heartbeat_consumer_ms: int = 100
    """A drive that hears no pilot heartbeat for this long quick-stops (0x1016, 0x6007)."""
    drive_heartbeat_ms: int = 200
    """Each drive's producer heartbeat (0x1017)."""
    sdo_timeout_s: float = 0.3
    """Longest wait for one SDO answer (the ``canopen`` default)."""
    configure_timeout_s: float = 10.0
    """Longest start-up configuration of all drives together."""
    transition_cycles: int = 5
    """A drive that has not shown the state its controlword asked for after this many
    SYNC cycles is faulty (``drives.transition_failed``)."""

    def __post_init__(self) -> None:
        expected = set(WHEEL_NODES) | set(STEER_NODES)
        if set(self.node_ids) != expected:
            raise ValueError(f"node_ids must name exactly {sorted(expected)}")
        ids = list(self.node_ids.values())
        if len(set(ids)) != len(ids):
            raise ValueError(f"node ids repeat: {sorted(ids)}")
        for name, node_id in self.node_ids.items():
            if not 1 <= node_id <= 127 or node_id == IMU_NODE_ID:
                raise ValueError(
                    f"node id of {name}: {node_id} must be 1..127 and not {IMU_NODE_ID} (the IMU)"
                )
        if self.pilot_node_id in ids or self.pilot_node_id == IMU_NODE_ID:
            raise ValueError(f"pilot_node_id {self.pilot_node_id} is a drive's or the IMU's")
        if not 1 <= self.pilot_node_id <= 127:
            raise ValueError("pilot_node_id must be 1..127")
        if not 10 <= self.heartbeat_consumer_ms <= 65535:
            raise ValueError("heartbeat_consumer_ms must be 10..65535")
        if self.transition_cycles < 1:
            raise ValueError("transition_cycles must be >= 1")

    @staticmethod
    def default() -> DrivesConfig:
        """Morca's emulated drives: ``dbc/morca_wheel_drive.eds``, ``morca_steer_drive.eds``."""
        return DrivesConfig(wheel=default_wheel_spec(), steer=default_steer_spec())


def default_wheel_spec(**changes: object) -> DriveSpec:
    values: dict[str, object] = {
        "eds": packaged_eds("morca_wheel_drive.eds"),
        "mode": Mode.PROFILE_VELOCITY,
        "units": DriveUnits(encoder_counts_per_rev=64, gear_ratio=150.0),
        "max_velocity_rad_s": 10.0,
        "acceleration_rad_s2": 15.0,
        "quick_stop_deceleration_rad_s2": 60.0,
    }
    values.update(changes)
    return DriveSpec(**values)  # type: ignore[arg-type]


def default_steer_spec(**changes: object) -> DriveSpec:
    values: dict[str, object] = {
        "eds": packaged_eds("morca_steer_drive.eds"),
        "mode": Mode.CYCLIC_SYNCHRONOUS_POSITION,
        "units": DriveUnits(encoder_counts_per_rev=4096, gear_ratio=100.0),
        "max_velocity_rad_s": 1.0,
        "acceleration_rad_s2": 20.0,
        "quick_stop_deceleration_rad_s2": 40.0,
        "max_angle_rad": ROCKY7.steer_limit_rad,
    }
    values.update(changes)
    return DriveSpec(**values)  # type: ignore[arg-type]


def mode_named(name: str) -> Mode:
    """The mode of a configuration name (``profile_velocity`` ...); ValueError if none."""
    try:
        return MODE_NAMES[name]
    except KeyError:
        raise ValueError(f"unknown mode {name!r}: one of {', '.join(MODE_NAMES)}") from None
