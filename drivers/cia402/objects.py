"""Object dictionary entries, modes and codes of CiA 301 / CiA 402 that the profile uses.

Indices are those of the standards; ``docs/drives.md`` lists which a drive's EDS must
offer and what each is used for.
"""

from __future__ import annotations

import enum

# --- CiA 301 communication objects -------------------------------------------------------
DEVICE_TYPE = 0x1000
ERROR_REGISTER = 0x1001
COB_ID_SYNC = 0x1005
COMMUNICATION_CYCLE_PERIOD = 0x1006
COB_ID_EMCY = 0x1014
CONSUMER_HEARTBEAT_TIME = 0x1016
PRODUCER_HEARTBEAT_TIME = 0x1017
IDENTITY = 0x1018
SYNC_COUNTER_OVERFLOW = 0x1019
RPDO_COMMUNICATION = 0x1400
RPDO_MAPPING = 0x1600
TPDO_COMMUNICATION = 0x1800
TPDO_MAPPING = 0x1A00

# --- CiA 402 device profile objects ------------------------------------------------------
ABORT_CONNECTION_OPTION = 0x6007
ERROR_CODE = 0x603F
CONTROLWORD = 0x6040
STATUSWORD = 0x6041
QUICK_STOP_OPTION = 0x605A
MODES_OF_OPERATION = 0x6060
MODES_OF_OPERATION_DISPLAY = 0x6061
POSITION_ACTUAL = 0x6064
VELOCITY_ACTUAL = 0x606C
MOTOR_RATED_CURRENT = 0x6075
CURRENT_ACTUAL = 0x6078
DC_LINK_VOLTAGE = 0x6079
TARGET_POSITION = 0x607A
SOFTWARE_POSITION_LIMIT = 0x607D
MAX_PROFILE_VELOCITY = 0x607F
PROFILE_VELOCITY = 0x6081
PROFILE_ACCELERATION = 0x6083
PROFILE_DECELERATION = 0x6084
QUICK_STOP_DECELERATION = 0x6085
POSITION_ENCODER_RESOLUTION = 0x608F
GEAR_RATIO = 0x6091
TARGET_VELOCITY = 0x60FF
SUPPORTED_DRIVE_MODES = 0x6502

WINDING_TEMPERATURE = 0x2001
"""Manufacturer-specific in Morca's EDS files (INTEGER16, 0.1 °C); configurable."""

CIA402_DEVICE_PROFILE = 402
"""The low 16 bits of object 0x1000 of a CiA 402 drive."""

SYNC_COUNTER_OVERFLOW_VALUE = 240
"""0x1019 on every drive: the SYNC counter runs 1..240 (CiA 301; a multiple of 10)."""


class Mode(enum.IntEnum):
    """Modes of operation (0x6060 / 0x6061) the profile drives."""

    PROFILE_POSITION = 1
    PROFILE_VELOCITY = 3
    CYCLIC_SYNCHRONOUS_POSITION = 8
    CYCLIC_SYNCHRONOUS_VELOCITY = 9

    @property
    def supported_bit(self) -> int:
        """The bit of 0x6502 (supported drive modes) that says a drive has this mode."""
        return {1: 0, 3: 2, 8: 7, 9: 8}[int(self)]

    @property
    def is_velocity(self) -> bool:
        return self in (Mode.PROFILE_VELOCITY, Mode.CYCLIC_SYNCHRONOUS_VELOCITY)


MODE_NAMES: dict[str, Mode] = {
    "profile_velocity": Mode.PROFILE_VELOCITY,
    "cyclic_synchronous_velocity": Mode.CYCLIC_SYNCHRONOUS_VELOCITY,
    "profile_position": Mode.PROFILE_POSITION,
    "cyclic_synchronous_position": Mode.CYCLIC_SYNCHRONOUS_POSITION,
}
"""The configuration's names of the modes."""


class AbortConnectionOption(enum.IntEnum):
    """0x6007: what a drive does when it loses the pilot (heartbeat consumer timeout)."""

    NO_ACTION = 0
    FAULT = 1
    DISABLE_VOLTAGE = 2
    QUICK_STOP = 3


# Controlword bits (CiA 402 §6.3.1).
CW_SWITCH_ON = 0x0001
CW_ENABLE_VOLTAGE = 0x0002
CW_QUICK_STOP = 0x0004
"""Active low: 0 requests a quick stop."""
CW_ENABLE_OPERATION = 0x0008
CW_NEW_SETPOINT = 0x0010
"""Profile position: a rising edge takes the target position."""
CW_CHANGE_SET_IMMEDIATELY = 0x0020
CW_FAULT_RESET = 0x0080
"""A rising edge resets a fault."""
CW_HALT = 0x0100

# Statusword bits (CiA 402 §6.3.2).
SW_READY_TO_SWITCH_ON = 0x0001
SW_SWITCHED_ON = 0x0002
SW_OPERATION_ENABLED = 0x0004
SW_FAULT = 0x0008
SW_VOLTAGE_ENABLED = 0x0010
SW_QUICK_STOP = 0x0020
"""Active low: 0 while a quick stop is active."""
SW_SWITCH_ON_DISABLED = 0x0040
SW_WARNING = 0x0080
SW_REMOTE = 0x0200
SW_TARGET_REACHED = 0x0400
SW_INTERNAL_LIMIT = 0x0800
SW_SETPOINT_ACKNOWLEDGE = 0x1000
"""Profile position: the drive took the new set-point."""


EMCY_CODES: dict[int, str] = {
    0x0000: "no error",
    0x1000: "generic error",
    0x2310: "continuous over-current",
    0x3210: "DC link over-voltage",
    0x3220: "DC link under-voltage",
    0x4210: "excess temperature device",
    0x4310: "excess temperature drive (motor winding)",
    0x5530: "data storage error",
    0x6320: "parameter error",
    0x7121: "motor blocked",
    0x7305: "incremental sensor 1 fault",
    0x8110: "CAN overrun (objects lost)",
    0x8120: "CAN in error passive mode",
    0x8130: "heartbeat consumer timeout (life guard error)",
    0x8140: "recovered from bus off",
    0x8210: "PDO not processed due to length error",
    0x8240: "unexpected SYNC data length",
    0x8250: "RPDO timeout",
    0x8611: "following error",
    0xFF00: "device specific",
}
"""EMCY error codes (CiA 301 and CiA 402 tables) with the text the pilot's events carry."""


def emcy_text(code: int) -> str:
    """The meaning of an EMCY code: exact, else by its class (0x43xx: temperature ...)."""
    if code in EMCY_CODES:
        return EMCY_CODES[code]
    for mask in (0xFFF0, 0xFF00, 0xF000):
        if code & mask in EMCY_CODES:
            return f"{EMCY_CODES[code & mask]} (0x{code:04X})"
    return f"error 0x{code:04X}"


EMCY_CLASSES: dict[int, str] = {
    0x2000: "current",
    0x3000: "voltage",
    0x4000: "temperature",
    0x5000: "device hardware",
    0x6000: "device software",
    0x7000: "additional modules",
    0x8000: "monitoring",
    0x9000: "external error",
    0xF000: "additional functions",
}


def emcy_class(code: int) -> str:
    """The class of an EMCY code (its top nibble), for events and telemetry."""
    return EMCY_CLASSES.get(code & 0xF000, "generic")
