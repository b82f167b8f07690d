"""Authenticated command frames on CAN FD, in the style of AUTOSAR SecOC.

The secured frame of a command (``SECURED`` names: WHEEL_CMD_*, STEER_CMD_*, NMT) is a
CAN FD frame of ``SECURED_LENGTH`` (20) bytes, without bit-rate switch unless the bus
has one::

    bytes 0..7    the authentic PDU: the classic frame as the DBC lays it out (E2E CRC,
                  counter, signals), unchanged
    bytes 8..15   the freshness value (FV), 64 bits big-endian, never repeating per id
    bytes 16..19  the MAC truncated to 32 bits: HMAC-SHA-256 over data id (CAN id, low
                  byte then high byte), authentic PDU and FV

AUTOSAR SecOC's profiles truncate the FV to a few bits and resynchronise it with
freshness messages; FD's room carries it whole, so a receiver needs no synchronisation:
it accepts a frame only if the MAC is right and the FV is above the last accepted of that
id. The sender's FV is the wall clock in microseconds, raised to last + 1 when the clock
has not moved: it grows across restarts of the pilot without state on disk (the same
idea as MAVLink signing's timestamps); the receivers keep their last FV per id across a
node reset (non-volatile, as SecOC's freshness manager). HMAC-SHA-256 stands in for
SecOC's CMAC-AES-128 (the Python standard library has no AES); 32 bits of MAC put a
forgery at one in 2³² a try, and every failed try is counted.

Keys are provisioned like the MAVLink signing key (``gateway.mavlink.signing``): a file
of 64 hexadecimal characters, mode 0600 or stricter. Threat model: ``docs/security.md``.

>>> key = bytes(range(32))
>>> sender, receiver = SecOcSender(key, clock_us=lambda: 1000), SecOcReceiver(key)
>>> plain = can.Message(arbitration_id=0x101, data=bytes(8), is_extended_id=False)
>>> secured = sender.protect(plain)
>>> secured.is_fd, len(secured.data), receiver.verify(secured).data == plain.data
(True, 20, True)
>>> receiver.verify(secured).value  # the same frame again: a replay
'stale_freshness'
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import stat
import time
from collections.abc import Callable, Iterable
from pathlib import Path

import can

PDU_LENGTH = 8
FV_LENGTH = 8
MAC_LENGTH = 4
SECURED_LENGTH = PDU_LENGTH + FV_LENGTH + MAC_LENGTH
"""20 bytes: a valid CAN FD data length (12, 16, 20, 24, ...)."""

SECURED = (
    "NMT",
    *(f"WHEEL_CMD_{w}" for w in ("LF", "LM", "LR", "RF", "RM", "RR")),
    "STEER_CMD_LF",
    "STEER_CMD_RF",
)
"""The command frames the authenticated mode secures."""


class SecOcError(Exception):
    """The key file cannot be used; the message says which and why."""


class Verdict(enum.Enum):
    """Why a secured frame was refused (each a ``RejectReason`` of the same value)."""

    UNAUTHENTICATED = "unauthenticated"
    """A classic (or wrong-length FD) frame on a secured id."""
    BAD_MAC = "bad_mac"
    STALE_FRESHNESS = "stale_freshness"
    """A right MAC but an FV not above the last accepted of the id: replayed, reordered."""


def load_key(path: Path) -> bytes:
    """The 32-byte key from ``path``: 64 hexadecimal characters, mode 0600 or stricter."""
    try:
        info = path.stat()
        text = path.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise SecOcError(f"CAN key file {str(path)!r}: cannot read: {exc}") from exc
    if not stat.S_ISREG(info.st_mode) or info.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SecOcError(
            f"CAN key file {str(path)!r} has mode {stat.S_IMODE(info.st_mode):04o}; it must "
            "be a regular file not accessible by group or others (chmod 600)"
        )
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 32 or len(text) != 64:
        raise SecOcError(
            f"CAN key file {str(path)!r}: expected 64 hexadecimal characters (a 32-byte key),"
            " e.g. from `openssl rand -hex 32`"
        )
    return key


def _mac(key: bytes, frame_id: int, pdu: bytes, fv: bytes) -> bytes:
    data_id = bytes((frame_id & 0xFF, (frame_id >> 8) & 0xFF))
    return hmac.new(key, data_id + pdu + fv, hashlib.sha256).digest()[:MAC_LENGTH]


class SecOcSender:
    """Secures the command frames of one sender (the pilot)."""

    def __init__(self, key: bytes, *, clock_us: Callable[[], int] | None = None) -> None:
        self._key = key
        self._clock_us = clock_us or (lambda: time.time_ns() // 1000)
        self._last_fv: dict[int, int] = {}

    def protect(self, msg: can.Message) -> can.Message:
        """The secured FD frame of classic frame ``msg`` (same id, timestamp)."""
        frame_id = msg.arbitration_id
        fv_value = max(self._clock_us(), self._last_fv.get(frame_id, 0) + 1)
        self._last_fv[frame_id] = fv_value
        pdu = bytes(msg.data).ljust(PDU_LENGTH, b"\0")
        fv = fv_value.to_bytes(FV_LENGTH, "big")
        return can.Message(
            arbitration_id=frame_id,
            data=pdu + fv + _mac(self._key, frame_id, pdu, fv),
            is_extended_id=False,
            is_fd=True,
            bitrate_switch=False,
            timestamp=msg.timestamp,
        )


class SecOcReceiver:
    """Verifies secured frames (a drive's side): the MAC, then the freshness per id."""

    def __init__(self, key: bytes, *, secured_ids: Iterable[int] = ()) -> None:
        self._key = key
        self.secured_ids = frozenset(secured_ids)
        self._last_fv: dict[int, int] = {}

    def verify(self, msg: can.Message) -> can.Message | Verdict:
        """The authentic PDU as a classic frame, or why ``msg`` is refused."""
        data = bytes(msg.data)
        if not msg.is_fd or len(data) != SECURED_LENGTH or msg.is_extended_id:
            return Verdict.UNAUTHENTICATED
        frame_id = msg.arbitration_id
        pdu, fv = data[:PDU_LENGTH], data[PDU_LENGTH : PDU_LENGTH + FV_LENGTH]
        if not hmac.compare_digest(_mac(self._key, frame_id, pdu, fv), data[-MAC_LENGTH:]):
            return Verdict.BAD_MAC
        fv_value = int.from_bytes(fv, "big")
        if fv_value <= self._last_fv.get(frame_id, -1):
            return Verdict.STALE_FRESHNESS
        self._last_fv[frame_id] = fv_value
        return can.Message(
            arbitration_id=frame_id, data=pdu, is_extended_id=False, timestamp=msg.timestamp
        )
