"""``[drives]``: the drive protocol and, for cia402, the drives."""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from gateway.config.key import config_key

_MODES = (
    "profile_velocity",
    "cyclic_synchronous_velocity",
    "profile_position",
    "cyclic_synchronous_position",
)


@dataclass(frozen=True)
class DrivesSection:
    """The drive protocol, and for cia402 the drives (docs/drives.md)."""

    profile: str = config_key(
        "rocky7",
        "drive protocol: rocky7 (dbc/rocky7.dbc) or cia402 (CANopen CiA 402, docs/drives.md)",
        choices=("rocky7", "cia402"),
    )
    node_ids: Mapping[str, Any] = config_key(
        types.MappingProxyType({}),
        "cia402: node ids by drive (WD_LF .. SD_RF), e.g. { WD_LF = 11 }; others 1..8",
    )
    pilot_node_id: int = config_key(
        127,
        "cia402: the pilot's node id; the drives consume its heartbeat",
        min_value=1,
        max_value=127,
    )
    heartbeat_consumer_ms: int = config_key(
        100,
        "cia402: a drive quick-stops after this long without the pilot's heartbeat",
        min_value=10,
        max_value=65535,
    )
    drive_heartbeat_ms: int = config_key(
        200, "cia402: each drive's heartbeat period (0x1017)", min_value=10, max_value=65535
    )
    sdo_timeout_s: float = config_key(
        0.3, "cia402: longest wait for one SDO answer", min_value=0.01, max_value=10.0
    )
    configure_timeout_s: float = config_key(
        10.0,
        "cia402: longest start-up SDO configuration of all drives",
        min_value=0.1,
        max_value=600.0,
    )
    wheel_eds: str = config_key(
        "", "cia402: the wheel drives' EDS; empty: dbc/morca_wheel_drive.eds"
    )
    wheel_mode: str = config_key(
        "profile_velocity", "cia402: the wheels' mode of operation", choices=_MODES[:2]
    )
    wheel_gear_ratio: float = config_key(
        150.0, "cia402: motor turns per wheel turn", min_value=0.001, max_value=100000.0
    )
    wheel_encoder_counts_per_rev: int = config_key(
        64, "cia402: wheel drives' position units per motor turn", min_value=1, max_value=1 << 24
    )
    wheel_max_velocity_rad_s: float = config_key(
        10.0, "cia402: wheel velocity limit (0x607F)", min_value=0.01, max_value=100.0
    )
    wheel_acceleration_rad_s2: float = config_key(
        15.0,
        "cia402: wheel profile acceleration (0x6083/0x6084)",
        min_value=0.01,
        max_value=1000.0,
    )
    wheel_quick_stop_deceleration_rad_s2: float = config_key(
        60.0, "cia402: wheel quick stop deceleration (0x6085)", min_value=0.01, max_value=1000.0
    )
    wheel_temperature_index: int = config_key(
        0x2001,
        "cia402: object of the winding temperature (INTEGER16, 0.1 °C); 0: none",
        min_value=0,
        max_value=0xFFFF,
    )
    steer_eds: str = config_key(
        "", "cia402: the steering drives' EDS; empty: dbc/morca_steer_drive.eds"
    )
    steer_mode: str = config_key(
        "cyclic_synchronous_position",
        "cia402: the steering's mode of operation",
        choices=_MODES[2:],
    )
    steer_gear_ratio: float = config_key(
        100.0, "cia402: motor turns per steering turn", min_value=0.001, max_value=100000.0
    )
    steer_encoder_counts_per_rev: int = config_key(
        4096,
        "cia402: steering drives' position units per motor turn",
        min_value=1,
        max_value=1 << 24,
    )
    steer_max_velocity_rad_s: float = config_key(
        1.0, "cia402: steering slew limit (0x607F)", min_value=0.01, max_value=100.0
    )
    steer_acceleration_rad_s2: float = config_key(
        20.0, "cia402: steering profile acceleration", min_value=0.01, max_value=1000.0
    )
    steer_quick_stop_deceleration_rad_s2: float = config_key(
        40.0,
        "cia402: steering quick stop deceleration (0x6085)",
        min_value=0.01,
        max_value=1000.0,
    )
    steer_max_angle_rad: float = config_key(
        1.5,
        "cia402: steering command limit either side of straight",
        min_value=0.01,
        max_value=3.2,
    )
