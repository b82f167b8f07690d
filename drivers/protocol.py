"""Names and enumerations of the Rocky 7 CAN protocol (``dbc/rocky7.dbc``).

The enums mirror the DBC value tables (a unit test checks they agree); the node names are
the DBC's ``BU_`` names, and their order is the wheel / steering order of
``pilot.geometry`` (LF, LM, LR, RF, RM, RR; LF, RF).
"""

from __future__ import annotations

import enum

from pilot.geometry import STEER_NAMES, WHEEL_NAMES

PILOT_NODE = "PILOT"
WHEEL_NODES: tuple[str, ...] = tuple(f"WD_{name}" for name in WHEEL_NAMES)
STEER_NODES: tuple[str, ...] = tuple(f"SD_{name}" for name in STEER_NAMES)
IMU_NODE = "IMU"
ALL_NODES: tuple[str, ...] = (*WHEEL_NODES, *STEER_NODES, IMU_NODE)
"""Every node on the bus but the pilot, in node-id order (ids 1..9)."""

NODE_IDS: dict[str, int] = {name: index + 1 for index, name in enumerate(ALL_NODES)}
ALL_NODES_ID = 0
"""NMT ``node_id`` 0 addresses every node (CANopen convention)."""

SYNC_MODULUS = 256
"""The SYNC counter and the SYNC echo are 8 bits on the wire."""

DIAG_EVERY_SYNCS = 10
"""WHEEL_DIAG answers the SYNCs whose 8-bit counter is a multiple of this."""


def wheel_status_name(node: str) -> str:
    return f"WHEEL_STATUS_{node.removeprefix('WD_')}"


def wheel_diag_name(node: str) -> str:
    return f"WHEEL_DIAG_{node.removeprefix('WD_')}"


def wheel_cmd_name(node: str) -> str:
    return f"WHEEL_CMD_{node.removeprefix('WD_')}"


def steer_status_name(node: str) -> str:
    return f"STEER_STATUS_{node.removeprefix('SD_')}"


def steer_cmd_name(node: str) -> str:
    return f"STEER_CMD_{node.removeprefix('SD_')}"


def heartbeat_name(node: str) -> str:
    return f"HEARTBEAT_{node}"


def emcy_name(node: str) -> str:
    return f"EMCY_{node}"


def diag_due(sync_counter: int) -> bool:
    """True when the SYNC with this counter (extended or 8-bit) is answered with DIAG too."""
    return (sync_counter % SYNC_MODULUS) % DIAG_EVERY_SYNCS == 0


class NmtCommand(enum.IntEnum):
    """NMT ``command`` (value table NmtCommand)."""

    START = 1
    STOP = 2
    ENABLE_DRIVES = 16
    DISABLE_DRIVES = 17
    ENTER_PRE_OPERATIONAL = 128
    RESET_NODE = 129


class NmtState(enum.IntEnum):
    """HEARTBEAT ``nmt_state`` (value table NmtState)."""

    BOOT = 0
    STOPPED = 4
    OPERATIONAL = 5
    PRE_OPERATIONAL = 127
    FAULT = 255


class EmcyCode(enum.IntEnum):
    """EMCY ``error_code`` (value table EmcyCode, CANopen-style codes)."""

    NO_ERROR = 0
    OVER_CURRENT = 0x2310
    UNDER_VOLTAGE = 0x3220
    OVER_TEMPERATURE = 0x4210
    ENCODER_FAULT = 0x7305
    COMMAND_TIMEOUT = 0x8250


class WheelMode(enum.IntEnum):
    """WHEEL_CMD ``mode``: IDLE de-energises the motor, HOLD holds position."""

    IDLE = 0
    VELOCITY = 1
    HOLD = 2


class SteerMode(enum.IntEnum):
    """STEER_CMD ``mode``."""

    IDLE = 0
    POSITION = 1


class DriveState(enum.IntEnum):
    """``state`` of WHEEL_STATUS and STEER_STATUS."""

    DISABLED = 0
    ENABLED = 1
    FAULT = 2
    TIMEOUT = 3
