"""The pure DBC codec: SI values <-> ``can.Message`` for ``dbc/rocky7.dbc``, with E2E.

This is the only place in Morca that touches CAN payload bytes. It does no I/O and keeps
no state between calls (the per-id repeated-counter check is ``drivers.sequence``). The
signals are packed and unpacked by ``drivers.codec_layout``, compiled once per message
from the cantools database (the DBC stays the only source; tests prove the result equal
to cantools' own encode and decode).

E2E protection (the DBC's top comment): byte 0 of every frame but SYNC is a
CRC-8/SAE-J1850 (polynomial 0x1D, initial value 0xFF, final XOR 0xFF, not reflected)
over the data id (the 11-bit CAN id as two bytes, low byte first) followed by payload
bytes 1..7. Byte 1 is the sequence: the 8-bit ``sync_echo`` on frames answering a SYNC,
the 4-bit rolling ``counter`` on the others; SYNC's own ``counter`` is its sequence.
``encode`` fills both; callers pass SI values for the other signals and the sequence.

``decode`` never raises: it returns a ``Frame`` or a ``Rejection`` with a reason.

>>> codec = Codec.load()
>>> msg = codec.encode("WHEEL_CMD_LF", {"mode": 1, "velocity_target": 1.5}, sequence=3)
>>> hex(msg.arbitration_id), len(msg.data)
('0x101', 8)
>>> frame = codec.decode(msg)
>>> frame.name, frame.node, frame.sequence, frame.signals["velocity_target"]
('WHEEL_CMD_LF', 'WD_LF', 3, 1.5)
"""

from __future__ import annotations

import copy
import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import cantools

import dbc
from drivers.codec_layout import MessageLayout, SignalLayout
from drivers.protocol import PILOT_NODE

SignalValue = float | int

CRC_SIGNAL = "crc"
SEQUENCE_SIGNALS = ("sync_echo", "counter")
"""Byte-1 sequence signals: ``sync_echo`` on answers to SYNC, ``counter`` elsewhere."""


def _crc8_table(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        register = byte
        for _ in range(8):
            register = ((register << 1) ^ poly) & 0xFF if register & 0x80 else register << 1
        table.append(register & 0xFF)
    return tuple(table)


_CRC_TABLE = _crc8_table(0x1D)
_CRC_INIT = 0xFF
_CRC_XOROUT = 0xFF


def _crc_register(data: bytes | bytearray, register: int) -> int:
    table = _CRC_TABLE
    for byte in data:
        register = table[register ^ byte]
    return register


def crc8_sae_j1850(data: bytes | bytearray) -> int:
    """CRC-8/SAE-J1850 of ``data`` (same as crccheck's ``Crc8SaeJ1850``; check 0x4B)."""
    return _crc_register(data, _CRC_INIT) ^ _CRC_XOROUT


def data_id_bytes(frame_id: int) -> bytes:
    """The E2E data id of an 11-bit CAN id: two bytes, low byte first."""
    return bytes((frame_id & 0xFF, frame_id >> 8))


def e2e_crc(frame_id: int, data: bytes | bytearray) -> int:
    """The byte-0 CRC of a frame: over the data id, then payload bytes 1..7."""
    return crc8_sae_j1850(data_id_bytes(frame_id) + bytes(data[1:8]))


class RejectReason(enum.Enum):
    """Why a received frame was not used. Each is counted by ``drivers.bus_stats``."""

    UNSUPPORTED_FRAME = "unsupported_frame"
    """A remote, error, CAN FD or 29-bit frame: the protocol has none."""
    UNKNOWN_ID = "unknown_id"
    WRONG_LENGTH = "wrong_length"
    BAD_CRC = "bad_crc"
    OUT_OF_RANGE = "out_of_range"
    """A signal outside the DBC minimum/maximum (by more than half a scale step)."""
    REPEATED_COUNTER = "repeated_counter"
    """Same sequence as the last accepted frame of that id (``drivers.sequence``)."""
    UNDECODABLE = "undecodable"
    """A frame of the right length whose payload could not be read (should never happen)."""
    UNAUTHENTICATED = "unauthenticated"
    """Authenticated mode: a frame on a secured id that is not a secured frame."""
    BAD_MAC = "bad_mac"
    """Authenticated mode: the MAC does not match (forged or corrupted)."""
    STALE_FRESHNESS = "stale_freshness"
    """Authenticated mode: a good MAC, a freshness value not above the last: replayed or
    reordered (``drivers.secoc``)."""


@dataclass(frozen=True, slots=True)
class Frame:
    """A decoded, CRC-checked, in-range frame.

    ``node`` is the device the frame concerns: the sender of node frames, the addressee
    of commands, None for SYNC and NMT. ``sequence`` is the counter or SYNC echo as on
    the wire. ``signals`` holds every other signal in DBC units (ints for integer
    signals), without ``crc``.
    """

    name: str
    frame_id: int
    node: str | None
    sequence: int
    signals: dict[str, SignalValue]
    timestamp_s: float


@dataclass(frozen=True, slots=True)
class Rejection:
    """A received frame that was not used, and why."""

    reason: RejectReason
    frame_id: int
    name: str | None
    detail: str
    timestamp_s: float


_IMMUTABLE_CHANNELS = (str, int, type(None))
"""Channels a deep copy may share (python-can's are names, numbers or None)."""


class _CodecMessage(can.Message):
    """The ``can.Message`` the codec builds: python-can's own, with a cheaper deep copy.

    python-can's ``virtual`` bus hands every receiver ``copy.deepcopy(msg)``; a payload
    holds only bytes, so ``bytearray(data)`` is a complete deep copy of it. The copy is a
    plain ``can.Message`` with the fields python-can's deep copy gives (``__copy__`` lists
    them). Why: ``docs/can-protocol.md``, "Codec speed".
    """

    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, Any] | None) -> can.Message:
        duplicate = self.__copy__()  # shares data and channel with self
        duplicate.data = bytearray(self.data)
        if not isinstance(self.channel, _IMMUTABLE_CHANNELS):
            duplicate.channel = copy.deepcopy(self.channel, memo)
        return duplicate


class EncodeError(ValueError):
    """Values that cannot be encoded as the named message, with the reason."""


class DbcError(ValueError):
    """A DBC that does not follow the protocol rules this codec relies on."""


@dataclass(frozen=True, slots=True)
class SignalInfo:
    """One payload signal as the DBC defines it (values in DBC units)."""

    name: str
    minimum: float
    maximum: float
    scale: float
    offset: float
    unit: str
    is_integer: bool


@dataclass(frozen=True, slots=True)
class MessageInfo:
    """What the DBC says about one message, as the drivers need it."""

    name: str
    frame_id: int
    length: int
    sender: str
    node: str | None
    sequence_signal: str
    sequence_modulus: int
    has_crc: bool
    answers_sync: bool
    cycle_time_ms: int
    send_type: str
    signals: tuple[SignalInfo, ...]
    """Payload signals: every signal but ``crc`` and the sequence signal."""


@dataclass(frozen=True, slots=True)
class _Spec:
    info: MessageInfo
    payload: MessageLayout
    """The payload signals (``info.signals``), compiled from the cantools message."""
    sequence: SignalLayout
    data_id_register: int
    bounds: tuple[tuple[str, float, float], ...]
    payload_names: frozenset[str]


def _attribute(obj: Any, name: str, default: Any) -> Any:
    attributes = obj.dbc.attributes if obj.dbc is not None else {}
    return attributes[name].value if name in attributes else default


def _signal_info(signal: Any) -> SignalInfo:
    raw_min = -(2 ** (signal.length - 1)) if signal.is_signed else 0
    raw_max = 2 ** (signal.length - 1) - 1 if signal.is_signed else 2**signal.length - 1
    scale, offset = float(signal.scale), float(signal.offset)
    minimum = signal.minimum if signal.minimum is not None else raw_min * scale + offset
    maximum = signal.maximum if signal.maximum is not None else raw_max * scale + offset
    return SignalInfo(
        name=signal.name,
        minimum=float(minimum),
        maximum=float(maximum),
        scale=scale,
        offset=offset,
        unit=signal.unit or "",
        is_integer=scale == 1.0 and offset == 0.0 and not signal.is_float,
    )


def _spec(message: Any, send_types: list[str]) -> _Spec:
    names = [s.name for s in message.signals]
    sequence = next((n for n in SEQUENCE_SIGNALS if n in names), None)
    if sequence is None:
        raise DbcError(f"{message.name}: no sequence signal ({' or '.join(SEQUENCE_SIGNALS)})")
    has_crc = CRC_SIGNAL in names
    if has_crc and (message.length != 8 or message.get_signal_by_name(CRC_SIGNAL).start != 0):
        raise DbcError(f"{message.name}: the CRC must be byte 0 of an 8-byte frame")
    sender = message.senders[0] if message.senders else ""
    if sender != PILOT_NODE:
        node: str | None = sender
    else:
        receivers = {r for s in message.signals for r in s.receivers}
        node = receivers.pop() if len(receivers) == 1 else None
    if message.is_container:
        raise DbcError(f"{message.name}: container messages are not supported")
    sequence_signal = message.get_signal_by_name(sequence)
    payload_signals = [s for s in message.signals if s.name not in (CRC_SIGNAL, sequence)]
    payload = tuple(_signal_info(s) for s in payload_signals)
    try:
        layout = MessageLayout.of(payload_signals)
        sequence_layout = SignalLayout.of(sequence_signal)
    except ValueError as exc:
        raise DbcError(f"{message.name}: {exc}") from exc
    send_type_index = _attribute(message, "GenMsgSendType", None)
    send_type = (
        send_types[send_type_index]
        if isinstance(send_type_index, int) and 0 <= send_type_index < len(send_types)
        else str(send_type_index or "")
    )
    info = MessageInfo(
        name=message.name,
        frame_id=message.frame_id,
        length=message.length,
        sender=sender,
        node=node,
        sequence_signal=sequence,
        sequence_modulus=2**sequence_signal.length,
        has_crc=has_crc,
        answers_sync=sequence == "sync_echo",
        cycle_time_ms=int(_attribute(message, "GenMsgCycleTime", 0) or 0),
        send_type=send_type,
        signals=payload,
    )
    bounds = tuple(
        (s.name, s.minimum - abs(s.scale) / 2, s.maximum + abs(s.scale) / 2) for s in payload
    )
    return _Spec(
        info=info,
        payload=layout,
        sequence=sequence_layout,
        data_id_register=_crc_register(data_id_bytes(message.frame_id), _CRC_INIT),
        bounds=bounds,
        payload_names=frozenset(s.name for s in payload),
    )


class Codec:
    """Encoder and decoder for one DBC (the Rocky 7 one by default). Stateless."""

    def __init__(self, database: Any) -> None:
        send_types: list[str] = []
        definition = database.dbc.attribute_definitions.get("GenMsgSendType")
        if definition is not None and definition.choices:
            send_types = list(definition.choices)
        self._by_id: dict[int, _Spec] = {}
        self._by_name: dict[str, _Spec] = {}
        for message in database.messages:
            if message.is_extended_frame:
                raise DbcError(f"{message.name}: the protocol uses 11-bit ids only")
            spec = _spec(message, send_types)
            self._by_id[message.frame_id] = spec
            self._by_name[message.name] = spec
        self.database = database
        self.node_ids: dict[str, int] = {
            node.name: int(_attribute(node, "NodeId", 0)) for node in database.nodes
        }

    @classmethod
    def load(cls, path: Path | None = None) -> Codec:
        """Load ``path`` (default: the packaged ``dbc/rocky7.dbc``)."""
        return cls(cantools.database.load_file(str(path or dbc.rocky7_path()), strict=True))

    @property
    def messages(self) -> tuple[MessageInfo, ...]:
        """Every message of the DBC, in id order."""
        return tuple(self._by_id[i].info for i in sorted(self._by_id))

    def info(self, name: str) -> MessageInfo:
        """The DBC description of message ``name`` (KeyError if there is none)."""
        return self._by_name[name].info

    def info_by_id(self, frame_id: int) -> MessageInfo | None:
        spec = self._by_id.get(frame_id)
        return spec.info if spec is not None else None

    def encode(
        self,
        name: str,
        values: Mapping[str, SignalValue],
        *,
        sequence: int,
        check_ranges: bool = True,
        timestamp_s: float = 0.0,
    ) -> can.Message:
        """Encode message ``name`` from its payload signals (DBC units, SI).

        ``sequence`` is the counter or SYNC echo; any non-negative int, reduced modulo the
        signal's range (so an extended counter can be passed as is). The CRC is computed
        here. ``check_ranges=False`` skips the DBC minimum/maximum check: only for fault
        injection (a receiver will reject such a frame as OUT_OF_RANGE).
        Raises ``EncodeError`` for an unknown message, a missing, unknown, non-finite or
        out-of-range signal, or a negative sequence.
        """
        spec = self._by_name.get(name)
        if spec is None:
            raise EncodeError(f"unknown message {name!r}")
        if set(values) != spec.payload_names:
            missing = sorted(spec.payload_names - set(values))
            extra = sorted(set(values) - spec.payload_names)
            raise EncodeError(f"{name}: missing signals {missing}, unknown signals {extra}")
        if sequence < 0:
            raise EncodeError(f"{name}: sequence must be >= 0, got {sequence}")
        for signal, low, high in spec.bounds:
            value = values[signal]
            if not math.isfinite(value):
                raise EncodeError(f"{name}.{signal}: {value} is not a finite number")
            if check_ranges and not low <= value <= high:
                raise EncodeError(f"{name}.{signal}: {value} is outside the DBC range")
        info = spec.info
        try:
            word = spec.sequence.pack(sequence % info.sequence_modulus) | spec.payload.pack(values)
        except (TypeError, ValueError, OverflowError) as exc:  # not a number, or too wide
            raise EncodeError(f"{name}: {exc}") from exc
        data = bytearray(word.to_bytes(info.length, "little"))  # the CRC byte is still 0
        if info.has_crc:
            data[0] = _crc_register(data[1:8], spec.data_id_register) ^ _CRC_XOROUT
        return _CodecMessage(
            arbitration_id=info.frame_id,
            data=data,
            is_extended_id=False,
            is_rx=False,
            timestamp=timestamp_s,
        )

    def decode(self, msg: can.Message) -> Frame | Rejection:
        """Decode and check a received frame. Never raises."""
        try:
            return self._decode(msg)
        except Exception as exc:  # the receive path must never see an exception
            return Rejection(
                RejectReason.UNDECODABLE, _safe_id(msg), None, repr(exc), _safe_stamp(msg)
            )

    def _decode(self, msg: can.Message) -> Frame | Rejection:
        frame_id = msg.arbitration_id
        stamp = msg.timestamp
        if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.is_fd:
            return Rejection(
                RejectReason.UNSUPPORTED_FRAME, frame_id, None, _frame_kind(msg), stamp
            )
        spec = self._by_id.get(frame_id)
        if spec is None:
            return Rejection(RejectReason.UNKNOWN_ID, frame_id, None, f"id 0x{frame_id:03X}", stamp)
        info = spec.info
        data = msg.data
        if len(data) != info.length:
            return Rejection(
                RejectReason.WRONG_LENGTH,
                frame_id,
                info.name,
                f"{len(data)} bytes, expected {info.length}",
                stamp,
            )
        if info.has_crc:
            crc = _crc_register(data[1:8], spec.data_id_register) ^ _CRC_XOROUT
            if crc != data[0]:
                return Rejection(
                    RejectReason.BAD_CRC,
                    frame_id,
                    info.name,
                    f"crc 0x{data[0]:02X}, computed 0x{crc:02X}",
                    stamp,
                )
        try:
            word = int.from_bytes(data, "little")
        except Exception as exc:  # a payload that is not bytes: counted, never raised
            return Rejection(RejectReason.UNDECODABLE, frame_id, info.name, str(exc), stamp)
        values = spec.payload.unpack(word)
        for signal, low, high in spec.bounds:
            value = values[signal]
            if not low <= value <= high:
                return Rejection(
                    RejectReason.OUT_OF_RANGE,
                    frame_id,
                    info.name,
                    f"{signal}={value} outside the DBC range",
                    stamp,
                )
        sequence = int(spec.sequence.unpack(word))
        return Frame(info.name, frame_id, info.node, sequence, values, stamp)

    def corrupted(self, msg: can.Message, *, bit_index: int) -> can.Message:
        """A copy of ``msg`` with payload bit ``bit_index`` flipped (fault injection).

        Flipping any bit of a CRC-protected frame makes its CRC wrong.
        """
        if not 0 <= bit_index < 8 * len(msg.data):
            raise ValueError(f"bit {bit_index} is outside a {len(msg.data)}-byte payload")
        data = bytearray(msg.data)
        data[bit_index // 8] ^= 1 << (bit_index % 8)
        return _CodecMessage(
            arbitration_id=msg.arbitration_id,
            data=bytes(data),
            is_extended_id=msg.is_extended_id,
            timestamp=msg.timestamp,
        )


def _frame_kind(msg: can.Message) -> str:
    kinds = [
        kind
        for kind, flag in (
            ("extended id", msg.is_extended_id),
            ("remote", msg.is_remote_frame),
            ("error", msg.is_error_frame),
            ("CAN FD", msg.is_fd),
        )
        if flag
    ]
    return ", ".join(kinds) + " frame"


def _safe_id(msg: object) -> int:
    value = getattr(msg, "arbitration_id", -1)
    return value if isinstance(value, int) else -1


def _safe_stamp(msg: object) -> float:
    value = getattr(msg, "timestamp", 0.0)
    return float(value) if isinstance(value, int | float) else 0.0
