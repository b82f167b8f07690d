"""The compiled signal layouts give exactly what cantools' own encode and decode give.

``drivers.codec_layout`` replaces cantools' per-call ``Message.encode`` / ``decode`` in
the codec's hot path; the cantools database stays the only source of the layouts. These
tests prove the two agree, for every message of ``dbc/rocky7.dbc`` and for a small DBC
with the conversions rocky7 does not use (integer scale, offsets, 1-bit signed, 64 bits):

- unpacking any payload gives cantools' decoded values, with the same types;
- packing values anywhere in (and beyond) the signal ranges gives cantools' bytes, and
  fails exactly where cantools fails;
- ``Codec.encode`` / ``Codec.decode`` give the ``can.Message`` bytes, ``EncodeError``,
  ``Frame`` and ``Rejection`` values of the codec as it was written on top of cantools
  (``reference_encode`` / ``reference_decode`` below, kept as the oracle).
"""

from __future__ import annotations

import math
from decimal import Decimal
from typing import Any

import can
import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.codec import (
    CRC_SIGNAL,
    Codec,
    DbcError,
    EncodeError,
    Frame,
    MessageInfo,
    Rejection,
    RejectReason,
    e2e_crc,
)
from drivers.codec_layout import MessageLayout

CODEC = Codec.load()
ROCKY7 = CODEC.database
NAMES = [m.name for m in CODEC.messages]

_HEADER = 'VERSION ""\nNS_ :\nBS_:\nBU_: N\n'
ODD_DBC: Any = cantools.database.load_string(
    _HEADER
    + "BO_ 1 ODD: 8 N\n"
    + ' SG_ tenths : 0|12@1- (0.1,-50) [-254.8|154.7] "" N\n'
    + ' SG_ doubled : 12|8@1+ (2,-5) [-5|505] "" N\n'
    + ' SG_ tiny : 20|1@1- (1,0) [-1|0] "" N\n'
    + ' SG_ halves : 21|11@1- (0.5,0.25) [-511.75|512.25] "" N\n'
    + ' SG_ thousand : 32|32@1+ (1000,0) [0|4294967295000] "" N\n'
    + "BO_ 2 WIDE: 8 N\n"
    + ' SG_ whole : 0|64@1+ (1,0) [0|18446744073709551615] "" N\n'
    + "BO_ 3 SIGNED_WIDE: 8 N\n"
    + ' SG_ whole : 0|64@1- (1,0) [-9223372036854775808|9223372036854775807] "" N\n'
    + "BO_ 4 WIDE_SCALED: 8 N\n"
    + ' SG_ kilo : 0|64@1+ (1000,0) [0|18446744073709551615000] "" N\n',
    database_format="dbc",
)
"""Conversions rocky7 does not use: LinearIntegerConversion (where cantools divides
exactly, which matters past 2**53), offsets, 1 and 64 bits."""

ALL_MESSAGES: list[Any] = [*ROCKY7.messages, *ODD_DBC.messages]
MESSAGE_IDS = [m.name for m in ALL_MESSAGES]


def raw_range(signal: Any) -> tuple[int, int]:
    if signal.is_signed:
        return -(2 ** (signal.length - 1)), 2 ** (signal.length - 1) - 1
    return 0, 2**signal.length - 1


def in_range(signal: Any) -> st.SearchStrategy[float | int]:
    """Values cantools can encode: anywhere in the DBC range, on the raw grid or not."""
    low, high = signal.minimum, signal.maximum
    on_grid = st.integers(*raw_range(signal)).map(
        lambda raw: raw * signal.conversion.scale + signal.conversion.offset
    )
    anywhere = st.floats(float(low), float(high))
    return st.one_of(on_grid, anywhere).filter(lambda v: low <= v <= high)


def any_number(signal: Any) -> st.SearchStrategy[float | int]:
    """Numbers around and far beyond the signal's range, non-finite ones included."""
    low, high = raw_range(signal)
    span = (high - low + 1) * abs(signal.conversion.scale)
    return st.one_of(
        in_range(signal),
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(-3 * span, 3 * span),
        st.integers(-(2**70), 2**70),
        st.booleans(),
    )


def values_of(signals: Any, each: Any) -> st.SearchStrategy[dict[str, float | int]]:
    return st.fixed_dictionaries({s.name: each(s) for s in signals})


def cantools_bytes(message: Any, values: dict[str, Any]) -> bytes | None:
    """cantools' encoding, as the codec called it; None where cantools raises."""
    try:
        return bytes(message.encode(values, scaling=True, padding=False, strict=False))
    except Exception:
        return None


def layout_bytes(message: Any, values: dict[str, Any]) -> bytes | None:
    try:
        word = MessageLayout.of(message.signals).pack(values)
    except (TypeError, ValueError, OverflowError):
        return None
    return word.to_bytes(message.length, "little")


# -- the layouts against cantools -----------------------------------------------------------


@pytest.mark.parametrize("message", ALL_MESSAGES, ids=MESSAGE_IDS)
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_unpacking_any_payload_is_cantools_decode(message: Any, data: st.DataObject) -> None:
    payload = data.draw(st.binary(min_size=message.length, max_size=message.length))
    want = message.decode(payload, decode_choices=False, scaling=True)
    got = MessageLayout.of(message.signals).unpack(int.from_bytes(payload, "little"))
    assert got == want
    assert [type(v) for v in got.values()] == [type(want[k]) for k in got]


@pytest.mark.parametrize("message", ALL_MESSAGES, ids=MESSAGE_IDS)
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_packing_values_in_range_is_cantools_encode(message: Any, data: st.DataObject) -> None:
    values = data.draw(values_of(message.signals, in_range))
    want = cantools_bytes(message, values)
    assert layout_bytes(message, values) == want


@pytest.mark.parametrize("message", ALL_MESSAGES, ids=MESSAGE_IDS)
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_packing_fails_exactly_where_cantools_fails(message: Any, data: st.DataObject) -> None:
    values = data.draw(values_of(message.signals, any_number))
    assert layout_bytes(message, values) == cantools_bytes(message, values)


@pytest.mark.parametrize("value", [np.int64(3), np.float32(1.0), Decimal(1), "1", None], ids=repr)
def test_values_that_are_not_int_or_float_fail_like_cantools(value: object) -> None:
    message = ROCKY7.get_message_by_name("WHEEL_CMD_LF")
    values = {"crc": 0, "counter": 1, "mode": value, "velocity_target": 1.0}
    assert cantools_bytes(message, values) is None
    assert layout_bytes(message, values) is None


def test_range_edges_round_like_cantools() -> None:
    """Half a raw step past the DBC range: cantools' rounding decides, then the bits."""
    message = ROCKY7.get_message_by_name("STEER_STATUS_LF")
    for angle in (3.27675, 3.27665, -3.27685, -3.27675, 0.00005, -0.00005, 0.00015):
        values = {s.name: 0 for s in message.signals} | {"angle": angle}
        assert layout_bytes(message, values) == cantools_bytes(message, values), angle


# -- the codec against the codec on cantools ------------------------------------------------


def _bounds(info: MessageInfo) -> list[tuple[str, float, float]]:
    return [
        (s.name, s.minimum - abs(s.scale) / 2, s.maximum + abs(s.scale) / 2) for s in info.signals
    ]


def reference_encode(
    name: str, values: dict[str, Any], *, sequence: int, check_ranges: bool = True
) -> bytes:
    """``Codec.encode`` as it was written on cantools: the payload bytes, or EncodeError."""
    info = CODEC.info(name)
    message = ROCKY7.get_message_by_name(name)
    names = {s.name for s in info.signals}
    if set(values) != names:
        raise EncodeError("signals")
    if sequence < 0:
        raise EncodeError("sequence")
    for signal, low, high in _bounds(info):
        if not math.isfinite(values[signal]):
            raise EncodeError("finite")
        if check_ranges and not low <= values[signal] <= high:
            raise EncodeError("range")
    full = dict(values)
    full[info.sequence_signal] = sequence % info.sequence_modulus
    if info.has_crc:
        full[CRC_SIGNAL] = 0
    try:
        data = message.encode(full, scaling=True, padding=False, strict=False)
    except Exception as exc:
        raise EncodeError("cantools") from exc
    if info.has_crc:
        data = bytes((e2e_crc(info.frame_id, data),)) + data[1:]
    return bytes(data)


def reference_decode(msg: can.Message) -> Frame | Rejection:
    """``Codec.decode`` of a frame with a known id, its length and a good CRC, on cantools."""
    info = CODEC.info_by_id(msg.arbitration_id)
    assert info is not None
    values = ROCKY7.get_message_by_frame_id(info.frame_id).decode(
        bytes(msg.data), decode_choices=False, scaling=True
    )
    for signal, low, high in _bounds(info):
        if not low <= values[signal] <= high:
            detail = f"{signal}={values[signal]} outside the DBC range"
            return Rejection(
                RejectReason.OUT_OF_RANGE, info.frame_id, info.name, detail, msg.timestamp
            )
    sequence = int(values.pop(info.sequence_signal))
    values.pop(CRC_SIGNAL, None)
    return Frame(info.name, info.frame_id, info.node, sequence, values, msg.timestamp)


def codec_payload(name: str, values: dict[str, Any], **options: Any) -> bytes:
    msg = CODEC.encode(name, values, **options)
    assert type(msg.data) is bytearray
    assert (msg.arbitration_id, msg.is_extended_id, msg.is_rx) == (
        CODEC.info(name).frame_id,
        False,
        False,
    )
    return bytes(msg.data)


def outcome(encode: Any, *args: Any, **options: Any) -> bytes | type[Exception]:
    try:
        return bytes(encode(*args, **options))
    except Exception as exc:
        return type(exc)


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_codec_encode_is_the_codec_on_cantools(name: str, data: st.DataObject) -> None:
    info = CODEC.info(name)
    message = ROCKY7.get_message_by_name(name)
    payload = [message.get_signal_by_name(s.name) for s in info.signals]
    values = data.draw(
        st.one_of(values_of(payload, in_range), values_of(payload, any_number)), label="values"
    )
    sequence = data.draw(st.integers(0, 2**20), label="sequence")
    check_ranges = data.draw(st.booleans(), label="check_ranges")
    options = {"sequence": sequence, "check_ranges": check_ranges}
    want = outcome(reference_encode, name, values, **options)
    assert outcome(codec_payload, name, values, **options) == want


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_codec_decode_is_the_codec_on_cantools(name: str, data: st.DataObject) -> None:
    """Any payload under a good CRC: the same Frame, or the same OUT_OF_RANGE Rejection."""
    info = CODEC.info(name)
    payload = bytearray(data.draw(st.binary(min_size=info.length, max_size=info.length)))
    if info.has_crc:
        payload[0] = e2e_crc(info.frame_id, payload)
    stamp = data.draw(st.floats(0, 1e9))
    msg = can.Message(
        arbitration_id=info.frame_id, data=payload, is_extended_id=False, timestamp=stamp
    )
    got, want = CODEC.decode(msg), reference_decode(msg)
    assert got == want
    if isinstance(got, Frame) and isinstance(want, Frame):
        assert [type(v) for v in got.signals.values()] == [type(v) for v in want.signals.values()]


# -- what the layouts cannot hold is refused when the DBC is loaded ----------------------------


@pytest.mark.parametrize(
    ("signal", "reason"),
    [
        (' SG_ v : 23|16@0- (0.01,0) [-300|300] "" N', "little-endian"),
        (' SG_ v : 16|32@1- (1,0) [-300|300] "" N', "float"),
    ],
)
def test_signals_the_layouts_cannot_hold_are_a_dbc_error(signal: str, reason: str) -> None:
    text = (
        _HEADER
        + "BO_ 1 M: 8 N\n"
        + ' SG_ crc : 0|8@1+ (1,0) [0|255] "" N\n'
        + ' SG_ counter : 8|4@1+ (1,0) [0|15] "" N\n'
        + signal
        + "\n"
    )
    if reason == "float":
        text += "SIG_VALTYPE_ 1 v : 1;\n"
    with pytest.raises(DbcError, match=reason):
        Codec(cantools.database.load_string(text, database_format="dbc"))


def test_multiplexed_messages_are_a_dbc_error() -> None:
    text = (
        _HEADER
        + "BO_ 1 M: 8 N\n"
        + ' SG_ crc : 0|8@1+ (1,0) [0|255] "" N\n'
        + ' SG_ counter : 8|4@1+ (1,0) [0|15] "" N\n'
        + ' SG_ page M : 16|8@1+ (1,0) [0|1] "" N\n'
        + ' SG_ a m0 : 24|8@1+ (1,0) [0|255] "" N\n'
        + ' SG_ b m1 : 24|8@1+ (1,0) [0|255] "" N\n'
    )
    with pytest.raises(DbcError, match="multiplexed"):
        Codec(cantools.database.load_string(text, database_format="dbc"))
