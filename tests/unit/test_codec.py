"""The DBC codec: every message round-trips; every kind of bad frame is a typed rejection."""

from __future__ import annotations

import copy
import math
import random
import uuid

import can
import pytest
from crccheck.crc import Crc8SaeJ1850  # type: ignore[import-untyped]  # ships no types
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.codec import (
    Codec,
    EncodeError,
    Frame,
    Rejection,
    RejectReason,
    crc8_sae_j1850,
    e2e_crc,
)
from tests.support.codec_values import message_values

CODEC = Codec.load()
NAMES = [m.name for m in CODEC.messages]


def valid(name: str, sequence: int = 0) -> can.Message:
    info = CODEC.info(name)
    values = {s.name: max(s.minimum, min(s.maximum, 0)) for s in info.signals}
    return CODEC.encode(name, values, sequence=sequence)


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_every_message_round_trips(name: str, data: st.DataObject) -> None:
    info = CODEC.info(name)
    values = data.draw(message_values(info))
    sequence = data.draw(st.integers(min_value=0, max_value=10_000))
    msg = CODEC.encode(name, values, sequence=sequence)
    assert msg.arbitration_id == info.frame_id
    assert len(msg.data) == info.length
    assert not msg.is_extended_id
    frame = CODEC.decode(msg)
    assert isinstance(frame, Frame), frame
    assert frame.name == name
    assert frame.node == info.node
    assert frame.sequence == sequence % info.sequence_modulus
    assert set(frame.signals) == set(values)
    for signal in info.signals:
        got, want = frame.signals[signal.name], values[signal.name]
        assert got == pytest.approx(want, abs=signal.scale / 2)
        assert isinstance(got, int) == signal.is_integer
    if info.has_crc:
        assert msg.data[0] == e2e_crc(info.frame_id, msg.data)


def test_crc_is_crccheck_sae_j1850() -> None:
    rng = random.Random(7)
    assert crc8_sae_j1850(b"123456789") == 0x4B
    for _ in range(500):
        data = rng.randbytes(rng.randrange(0, 12))
        assert crc8_sae_j1850(data) == Crc8SaeJ1850.calc(data)


def test_crc_covers_the_data_id_and_bytes_1_to_7() -> None:
    msg = valid("HEARTBEAT_WD_LF", 1)
    expected = Crc8SaeJ1850.calc(bytes((0x01, 0x07)) + bytes(msg.data[1:8]))
    assert msg.data[0] == expected
    # The same payload under another id fails: the data id is part of the CRC.
    moved = can.Message(arbitration_id=0x702, data=msg.data, is_extended_id=False)
    rejection = CODEC.decode(moved)
    assert isinstance(rejection, Rejection)
    assert rejection.reason is RejectReason.BAD_CRC


def test_examples_decode_to_si_values() -> None:
    msg = CODEC.encode(
        "STEER_CMD_RF", {"mode": 1, "angle_target": -0.25}, sequence=17, timestamp_s=12.5
    )
    frame = CODEC.decode(msg)
    assert isinstance(frame, Frame)
    assert frame == Frame(
        "STEER_CMD_RF", 0x108, "SD_RF", 1, {"mode": 1, "angle_target": -0.25}, 12.5
    )
    sync = CODEC.decode(CODEC.encode("SYNC", {}, sequence=300))
    assert isinstance(sync, Frame)
    assert (sync.sequence, sync.node, sync.signals) == (44, None, {})


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"mode": 1}, "missing signals"),
        ({"mode": 1, "velocity_target": 1.0, "crc": 3}, "unknown signals"),
        ({"mode": 1, "velocity_target": 20.5}, "outside the DBC range"),
        ({"mode": 7, "velocity_target": 0.0}, "outside the DBC range"),
        ({"mode": 1, "velocity_target": math.nan}, "not a finite number"),
        ({"mode": 1, "velocity_target": math.inf}, "not a finite number"),
    ],
)
def test_encode_refuses_bad_values(values: dict[str, float], match: str) -> None:
    with pytest.raises(EncodeError, match=match):
        CODEC.encode("WHEEL_CMD_LF", values, sequence=0)


def test_encode_refuses_unknown_messages_and_negative_sequences() -> None:
    with pytest.raises(EncodeError, match="unknown message"):
        CODEC.encode("WHEEL_CMD_XX", {}, sequence=0)
    with pytest.raises(EncodeError, match="sequence"):
        CODEC.encode("SYNC", {}, sequence=-1)


def rejected(msg: can.Message) -> Rejection:
    result = CODEC.decode(msg)
    assert isinstance(result, Rejection), result
    return result


def test_unknown_id_is_rejected() -> None:
    for frame_id in (0x001, 0x100, 0x7FF, 0x18A):
        msg = can.Message(arbitration_id=frame_id, data=bytes(8), is_extended_id=False)
        assert rejected(msg).reason is RejectReason.UNKNOWN_ID


@pytest.mark.parametrize("length", [0, 1, 7])
def test_wrong_length_is_rejected(length: int) -> None:
    good = valid("WHEEL_STATUS_LF")
    msg = can.Message(arbitration_id=0x181, data=good.data[:length], is_extended_id=False)
    rejection = rejected(msg)
    assert rejection.reason is RejectReason.WRONG_LENGTH
    assert rejection.name == "WHEEL_STATUS_LF"
    long_sync = can.Message(arbitration_id=0x080, data=b"\x01\x00", is_extended_id=False)
    assert rejected(long_sync).reason is RejectReason.WRONG_LENGTH


@pytest.mark.parametrize("bit", range(64))
def test_any_flipped_bit_is_a_bad_crc(bit: int) -> None:
    good = valid("IMU_RATE", 5)
    assert rejected(CODEC.corrupted(good, bit_index=bit)).reason is RejectReason.BAD_CRC


def test_out_of_range_values_are_rejected() -> None:
    # A correct CRC around a value the DBC forbids (fault injection skips the check).
    msg = CODEC.encode(
        "WHEEL_DIAG_LF",
        {
            "current": 0.0,
            "temperature": 310.0,
            "bus_voltage": 24.0,
            "fault_overcurrent": 0,
            "fault_overtemp": 0,
            "fault_encoder": 0,
            "fault_undervoltage": 0,
            "fault_cmd_timeout": 0,
        },
        sequence=0,
        check_ranges=False,
    )
    rejection = rejected(msg)
    assert rejection.reason is RejectReason.OUT_OF_RANGE
    assert "temperature" in rejection.detail
    mode = CODEC.encode(
        "WHEEL_CMD_LF", {"mode": 3, "velocity_target": 0}, sequence=0, check_ranges=False
    )
    assert rejected(mode).reason is RejectReason.OUT_OF_RANGE


def test_range_edges_are_accepted() -> None:
    for roll in (-3.1416, 3.1416):
        msg = CODEC.encode(
            "IMU_TILT",
            {"roll": roll, "pitch": 1.5708, "temperature": -40.0, "accel_valid": 1},
            sequence=0,
        )
        frame = CODEC.decode(msg)
        assert isinstance(frame, Frame)
        assert frame.signals["roll"] == pytest.approx(roll)


@pytest.mark.parametrize(
    "msg",
    [
        can.Message(arbitration_id=0x181, data=bytes(8), is_extended_id=True),
        can.Message(arbitration_id=0x181, is_remote_frame=True, dlc=8, is_extended_id=False),
        can.Message(arbitration_id=0x181, is_error_frame=True, is_extended_id=False),
        can.Message(arbitration_id=0x181, data=bytes(8), is_fd=True, is_extended_id=False),
    ],
)
def test_frames_the_protocol_has_none_of_are_rejected(msg: can.Message) -> None:
    assert rejected(msg).reason is RejectReason.UNSUPPORTED_FRAME


def test_decode_never_raises_even_on_garbage_objects() -> None:
    msg = can.Message(arbitration_id=0x181, data=bytes(8), is_extended_id=False)
    msg.data = None  # type: ignore[assignment]  # a broken message object must not escape
    assert rejected(msg).reason is RejectReason.UNDECODABLE


def test_corrupted_refuses_bits_outside_the_payload() -> None:
    with pytest.raises(ValueError, match="outside"):
        CODEC.corrupted(valid("SYNC"), bit_index=8)


def _fields(msg: can.Message) -> dict[str, object]:
    return {name: getattr(msg, name) for name in can.Message.__slots__ if name != "__weakref__"}


@pytest.mark.parametrize("channel", [None, "vcan0", [0, 1]])
def test_an_encoded_frame_deep_copies_as_python_can_copies_its_own(
    channel: str | list[int] | None,
) -> None:
    """The codec's frames copy more cheaply on a virtual bus; the copy is the same."""
    encoded = valid("WHEEL_STATUS_LF", 9)
    encoded.channel = channel
    plain = can.Message(**_fields(encoded))  # type: ignore[arg-type]  # the same fields
    ours, theirs = copy.deepcopy(encoded), copy.deepcopy(plain)
    assert type(ours) is can.Message
    assert _fields(ours) == _fields(theirs) == _fields(encoded)
    assert ours.data is not encoded.data
    if isinstance(channel, list):
        assert ours.channel is not channel
    ours.data[0] ^= 0xFF
    assert encoded.data[0] != ours.data[0]


def test_encoded_frames_cross_a_virtual_bus_unchanged() -> None:
    channel = f"codec-{uuid.uuid4().hex[:8]}"
    with (
        can.Bus(interface="virtual", channel=channel) as sender,
        can.Bus(interface="virtual", channel=channel) as receiver,
    ):
        sent = [valid(name, 5) for name in NAMES]
        for msg in sent:
            sender.send(msg)
        for msg in sent:
            got = receiver.recv(timeout=1.0)
            assert got is not None
            assert (got.arbitration_id, got.data, got.is_rx) == (
                msg.arbitration_id,
                msg.data,
                True,
            )
            frame = CODEC.decode(got)
            assert isinstance(frame, Frame)
            assert frame.frame_id == msg.arbitration_id
