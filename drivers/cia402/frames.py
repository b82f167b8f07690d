"""One line for a CANopen frame of a CiA 402 rover, for ``morca bus --drives cia402``.

By COB-ID (CiA 301 predefined connection set): NMT, SYNC (its counter), EMCY (code,
register, the CiA 402 meaning), SDO requests and answers (command, object, abort code),
heartbeats (NMT state) and PDOs (their payload in hex: the mapping is the drive's).
The IMU's frames are the DBC's and are described by the DBC codec.

>>> import can
>>> describe(can.Message(arbitration_id=0x081, data=bytes.fromhex("1043080000000000")))
'EMCY node 1: 0x4310 excess temperature drive (motor winding), register 0x08'
>>> describe(can.Message(arbitration_id=0x701, data=b"\\x05"))
'HEARTBEAT node 1: OPERATIONAL'
"""

from __future__ import annotations

import can
from canopen.emcy import EMCY_STRUCT
from canopen.nmt import NMT_STATES
from canopen.sdo.constants import SDO_STRUCT

from drivers.cia402.objects import emcy_text

NMT_COMMAND_NAMES = {
    0x01: "START",
    0x02: "STOP",
    0x80: "ENTER PRE-OPERATIONAL",
    0x81: "RESET NODE",
    0x82: "RESET COMMUNICATION",
}


def _sdo(msg: can.Message, direction: str, node_id: int) -> str:
    data = bytes(msg.data)
    if len(data) != 8:
        return f"SDO {direction} node {node_id}: {len(data)} bytes (an SDO has 8)"
    command, index, subindex = SDO_STRUCT.unpack_from(data)
    specifier = command >> 5
    if specifier == 0x4:
        code = int.from_bytes(data[4:8], "little")
        where = f"0x{index:04X}:{subindex:02X}"
        return f"SDO {direction} node {node_id}: abort {where} code 0x{code:08X}"
    what = {0x1: "download", 0x2: "upload"}.get(specifier, f"command 0x{command:02X}")
    if direction == "answer":
        what = {0x3: "download ok", 0x2: "upload"}.get(specifier, f"command 0x{command:02X}")
    return f"SDO {direction} node {node_id}: {what} 0x{index:04X}:{subindex:02X} {data[4:].hex()}"


def describe(msg: can.Message) -> str:
    """The frame as a line of text (see the module docstring)."""
    frame_id, data = msg.arbitration_id, bytes(msg.data)
    function, node_id = frame_id & 0x780, frame_id & 0x7F
    if frame_id == 0x000:
        if len(data) != 2:
            return f"NMT: {len(data)} bytes (a CiA 301 NMT has 2)"
        name = NMT_COMMAND_NAMES.get(data[0], f"command 0x{data[0]:02X}")
        return f"NMT {name} to {'all nodes' if data[1] == 0 else f'node {data[1]}'}"
    if frame_id == 0x080:
        return f"SYNC counter {data[0]}" if data else "SYNC"
    if function == 0x080:
        if len(data) != 8:
            return f"EMCY node {node_id}: {len(data)} bytes (an EMCY has 8)"
        code, register, _ = EMCY_STRUCT.unpack(data)
        return f"EMCY node {node_id}: 0x{code:04X} {emcy_text(code)}, register 0x{register:02X}"
    if function == 0x700:
        if len(data) != 1:
            return f"HEARTBEAT node {node_id}: {len(data)} bytes (a heartbeat has 1)"
        return f"HEARTBEAT node {node_id}: {NMT_STATES.get(data[0] & 0x7F, f'state {data[0]}')}"
    if function == 0x580:
        return _sdo(msg, "answer", node_id)
    if function == 0x600:
        return _sdo(msg, "request", node_id)
    pdo = {0x180: "TPDO1", 0x280: "TPDO2", 0x380: "TPDO3", 0x480: "TPDO4"}
    pdo |= {0x200: "RPDO1", 0x300: "RPDO2", 0x400: "RPDO3", 0x500: "RPDO4"}
    if function in pdo:
        return f"{pdo[function]} node {node_id}: {data.hex()}"
    return f"0x{frame_id:03X}: {data.hex()}"
