"""Fuzzing the CAN receive path: ``Codec.decode``, ``ReceivePath`` and ``RoverBus``.

Inputs are arbitrary ``can.Message`` objects (any id, any flags, 0..64 bytes, odd
timestamps), mutations of valid frames (bit flips, bursts, byte changes, truncation,
extension, a moved id, changed flags), and random payloads under a correct CRC (which is
what gets past the E2E check to the range checks and the device handlers).

The oracle for ``decode`` is written from ``docs/can-protocol.md`` independently of the
codec: the first check that fails decides the rejection reason, and the CRC comes from
crccheck's CRC-8/SAE-J1850. ``RoverBus`` runs on a real python-can ``virtual`` bus;
the valid traffic comes from ``vcan_sim.harness.responder`` (a fake of the nodes that
speaks the DBC through the codec and honours the CAN contract), with fuzzed junk mixed
in. Example counts: ``tests/support/fuzz_profiles.py``.
"""

from __future__ import annotations

import math
import uuid
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager

import can
from crccheck.crc import Crc8SaeJ1850  # type: ignore[import-untyped]  # ships no types
from hypothesis import assume, given
from hypothesis import strategies as st

from drivers.bus_config import BusConfig, open_bus
from drivers.bus_stats import BusStats
from drivers.codec import Codec, Frame, MessageInfo, Rejection, RejectReason
from drivers.protocol import ALL_NODES, PILOT_NODE, SYNC_MODULUS
from drivers.receive_path import ReceivePath
from drivers.rover_bus import RoverBus
from pilot.types import NodeHealth
from tests.support.codec_values import message_values
from tests.support.fuzz_profiles import fuzz
from vcan_sim.harness.responder import Responder, ResponderSpec

CODEC = Codec.load()
MESSAGES = CODEC.messages
BY_ID = {m.frame_id: m for m in MESSAGES}
NODE_MESSAGES = [m for m in MESSAGES if m.sender != PILOT_NODE]
PILOT_IDS = frozenset(m.frame_id for m in MESSAGES if m.sender == PILOT_NODE)
SIGNAL_BOUNDS = {
    m.name: {
        s.name: (s.minimum - abs(s.scale) / 2, s.maximum + abs(s.scale) / 2) for s in m.signals
    }
    for m in MESSAGES
}

# -- the oracle ---------------------------------------------------------------------------


def protocol_crc(frame_id: int, data: bytes | bytearray) -> int:
    """Byte 0 as the protocol defines it: CRC-8/SAE-J1850 over id (LE) + bytes 1..7."""
    return int(Crc8SaeJ1850.calc(bytes((frame_id & 0xFF, frame_id >> 8)) + bytes(data[1:8])))


def expected_reason(msg: can.Message) -> RejectReason | None:
    """The reason the protocol says ``msg`` is rejected for, or None when the checks
    before the range check pass (it is then a Frame or an OUT_OF_RANGE rejection)."""
    if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame or msg.is_fd:
        return RejectReason.UNSUPPORTED_FRAME
    info = BY_ID.get(msg.arbitration_id)
    if info is None:
        return RejectReason.UNKNOWN_ID
    if len(msg.data) != info.length:
        return RejectReason.WRONG_LENGTH
    if info.has_crc and msg.data[0] != protocol_crc(info.frame_id, msg.data):
        return RejectReason.BAD_CRC
    return None


def check_decoded(msg: can.Message, result: Frame | Rejection) -> None:
    """``result`` is what the protocol says ``decode(msg)`` must give."""
    expected = expected_reason(msg)
    if isinstance(result, Rejection):
        assert result.detail, result
        assert result.frame_id == msg.arbitration_id
        if expected is None:
            assert result.reason is RejectReason.OUT_OF_RANGE, result
            bounds = SIGNAL_BOUNDS[BY_ID[msg.arbitration_id].name]
            assert result.detail.split("=", 1)[0] in bounds, result.detail
        else:
            assert result.reason is expected, (result, expected)
        if result.reason not in (RejectReason.UNSUPPORTED_FRAME, RejectReason.UNKNOWN_ID):
            assert result.name == BY_ID[msg.arbitration_id].name
        return
    assert isinstance(result, Frame), result
    assert expected is None, (result, expected)
    info = BY_ID[msg.arbitration_id]
    assert (result.name, result.frame_id, result.node) == (info.name, info.frame_id, info.node)
    assert 0 <= result.sequence < info.sequence_modulus
    assert set(result.signals) == {s.name for s in info.signals}
    for name, (low, high) in SIGNAL_BOUNDS[info.name].items():
        assert low <= result.signals[name] <= high, (name, result.signals[name])
    # What was accepted is exactly what the codec would have sent for these values.
    again = CODEC.decode(CODEC.encode(info.name, result.signals, sequence=result.sequence))
    assert isinstance(again, Frame)
    assert (again.sequence, again.signals) == (result.sequence, result.signals)


# -- strategies ---------------------------------------------------------------------------

_ids = st.one_of(
    st.sampled_from(sorted(BY_ID)),
    st.integers(0, 0x7FF),
    st.integers(0x800, 0x1FFF_FFFF),
)
_stamps = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(0.0), st.floats(0, 2e9))


@st.composite
def arbitrary_messages(draw: st.DrawFn, ids: st.SearchStrategy[int] = _ids) -> can.Message:
    """Any frame a python-can bus could hand over, valid or not."""
    return can.Message(
        timestamp=draw(_stamps),
        arbitration_id=draw(ids),
        is_extended_id=draw(st.booleans()),
        is_remote_frame=draw(st.booleans()),
        is_error_frame=draw(st.booleans()),
        is_fd=draw(st.booleans()),
        data=draw(st.binary(max_size=64)),
        check=False,
    )


MESSAGES_LIST: list[MessageInfo] = list(MESSAGES)


@st.composite
def encoded(draw: st.DrawFn, infos: list[MessageInfo]) -> can.Message:
    """A frame the codec encodes from in-range values and any sequence."""
    info = draw(st.sampled_from(infos))
    values = draw(message_values(info))
    return CODEC.encode(info.name, values, sequence=draw(st.integers(0, 10_000)))


def _with(msg: can.Message, **changes: object) -> can.Message:
    fields: dict[str, object] = {
        "timestamp": msg.timestamp,
        "arbitration_id": msg.arbitration_id,
        "is_extended_id": msg.is_extended_id,
        "is_remote_frame": msg.is_remote_frame,
        "is_error_frame": msg.is_error_frame,
        "is_fd": msg.is_fd,
        "data": bytes(msg.data),
    }
    fields.update(changes)
    return can.Message(check=False, **fields)  # type: ignore[arg-type]


_known_ids = st.sampled_from(sorted(BY_ID))
MUTATIONS = ("flip", "burst", "byte", "truncate", "extend", "move", "flag", "crc_fixed")


@st.composite
def mutated(
    draw: st.DrawFn,
    base: st.SearchStrategy[can.Message],
    *,
    kinds: tuple[str, ...] = MUTATIONS,
    ids: st.SearchStrategy[int] = _known_ids,
) -> can.Message:
    """A valid frame with one to three mutations applied (``kinds``; ``move`` gives it
    an id from ``ids``; ``crc_fixed`` random bytes 1..7 under a correct CRC)."""
    msg = draw(base)
    for _ in range(draw(st.integers(1, 3))):
        data = bytearray(msg.data)
        kind = draw(st.sampled_from(kinds))
        if kind in ("flip", "burst", "byte") and not data:
            kind = "extend"
        if kind == "flip":
            bit = draw(st.integers(0, 8 * len(data) - 1))
            data[bit // 8] ^= 1 << (bit % 8)
        elif kind == "burst":
            start = draw(st.integers(0, 8 * len(data) - 1))
            for bit in range(start, min(start + draw(st.integers(1, 8)), 8 * len(data))):
                data[bit // 8] ^= 1 << (bit % 8)
        elif kind == "byte":
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        elif kind == "truncate":
            data = data[: draw(st.integers(0, max(0, len(data) - 1)))]
        elif kind == "extend":
            data += draw(st.binary(min_size=1, max_size=8))
        elif kind == "move":
            msg = _with(msg, arbitration_id=draw(ids))
        elif kind == "flag":
            flag = draw(st.sampled_from(["is_extended_id", "is_remote_frame", "is_fd"]))
            msg = _with(msg, **{flag: True})
        elif len(data) == 8:  # crc_fixed: any bytes 1..7, then a correct CRC
            data[1:] = draw(st.binary(min_size=7, max_size=7))
            data[0] = protocol_crc(msg.arbitration_id, data)
        msg = _with(msg, data=bytes(data))
    return msg


@st.composite
def crc_valid_payloads(
    draw: st.DrawFn, infos: list[MessageInfo], *, echo: int | None = None
) -> can.Message:
    """Random bytes 1..7 under a correct CRC: passes E2E, then meets the range checks.

    With ``echo`` the sequence byte is mostly that SYNC echo, so the frame is taken as an
    answer of the cycle and reaches the device handler.
    """
    info = draw(st.sampled_from(infos))
    data = bytearray(draw(st.binary(min_size=8, max_size=8)))
    if echo is not None and info.answers_sync and draw(st.integers(0, 3)) > 0:
        data[1] = echo
    data[0] = protocol_crc(info.frame_id, data)
    return can.Message(arbitration_id=info.frame_id, data=bytes(data), is_extended_id=False)


any_input = st.one_of(
    arbitrary_messages(),
    mutated(encoded(MESSAGES_LIST)),
    crc_valid_payloads([m for m in MESSAGES if m.has_crc]),
)


# -- Codec.decode -------------------------------------------------------------------------


@fuzz(1000)
@given(any_input)
def test_decode_gives_the_frame_or_the_rejection_the_protocol_says(msg: can.Message) -> None:
    check_decoded(msg, CODEC.decode(msg))


def _flip_msb_first(payload: bytearray, bit: int) -> None:
    """Flip bit ``bit`` of the codeword in the CRC's order: payload bytes 1..7, then the
    check byte (byte 0) as if appended, MSB first in each byte. A burst across bytes 0
    and 1 in payload order is not contiguous in the codeword, and not always detected."""
    payload[(bit // 8 + 1) % 8] ^= 0x80 >> (bit % 8)


@fuzz(500)
@given(encoded([m for m in MESSAGES if m.has_crc]), st.data())
def test_any_burst_of_up_to_eight_flipped_bits_is_a_bad_crc(
    msg: can.Message, data: st.DataObject
) -> None:
    """CRC-8 (a generator with a constant term) detects every burst error no longer
    than its 8 check bits: bits contiguous in the CRC's reading order."""
    start = data.draw(st.integers(0, 63), label="first bit")
    end = start + data.draw(st.integers(0, min(7, 63 - start)), label="burst length - 1")
    payload = bytearray(msg.data)
    _flip_msb_first(payload, start)  # a burst starts and ends with a flipped bit
    if end != start:
        _flip_msb_first(payload, end)
    for bit in range(start + 1, end):
        if data.draw(st.booleans()):
            _flip_msb_first(payload, bit)
    result = CODEC.decode(_with(msg, data=bytes(payload)))
    assert isinstance(result, Rejection)
    assert result.reason is RejectReason.BAD_CRC


# -- ReceivePath --------------------------------------------------------------------------


@st.composite
def traffic(draw: st.DrawFn) -> list[can.Message]:
    """Junk and valid frames, some of them sent twice (a repeated counter)."""
    msgs = draw(st.lists(st.one_of(any_input, encoded(MESSAGES_LIST)), max_size=40))
    for index in draw(st.lists(st.integers(0, max(0, len(msgs) - 1)), max_size=5)):
        if msgs:
            msgs.insert(draw(st.integers(index, len(msgs))), msgs[index])
    return msgs


@fuzz(200)
@given(traffic())
def test_receive_path_accounts_for_every_frame(msgs: list[can.Message]) -> None:
    """Each frame ends as exactly one of: ignored (one of the pilot's own ids), the
    codec's rejection, a repeated counter, or accepted; the counters say the same."""
    stats = BusStats()
    path = ReceivePath(CODEC, stats=stats, ignore_ids=PILOT_IDS)
    last_sequence: dict[int, int] = {}
    outcomes: Counter[str] = Counter()
    for now_s, msg in enumerate(msgs):
        result = path.process(msg, now_s=float(now_s))
        if msg.arbitration_id in PILOT_IDS and not msg.is_extended_id:
            assert result is None
            outcomes["ignored"] += 1
            continue
        decoded = CODEC.decode(msg)
        check_decoded(msg, decoded)
        if isinstance(decoded, Rejection):
            assert isinstance(result, Rejection)
            assert (result.reason, result.detail) == (decoded.reason, decoded.detail)
            outcomes[result.reason.value] += 1
        elif last_sequence.get(decoded.frame_id) == decoded.sequence:
            assert isinstance(result, Rejection)
            assert result.reason is RejectReason.REPEATED_COUNTER
            outcomes[result.reason.value] += 1
        else:
            assert result == decoded
            last_sequence[decoded.frame_id] = decoded.sequence
            outcomes["accepted"] += 1
    snapshot = stats.snapshot(now_s=float(len(msgs)))
    assert snapshot.rx_frames == len(msgs)
    assert snapshot.accepted == outcomes.pop("accepted", 0)
    assert snapshot.ignored == outcomes.pop("ignored", 0)
    assert snapshot.rejected_by_reason == dict(outcomes)


# -- RoverBus on a python-can virtual bus ---------------------------------------------------


@contextmanager
def virtual_pair() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    channel = f"fuzz-{uuid.uuid4().hex[:8]}"
    pilot_bus = open_bus(BusConfig("virtual", channel))
    node_bus = open_bus(BusConfig("virtual", channel))
    try:
        yield pilot_bus, node_bus
    finally:
        node_bus.shutdown()
        pilot_bus.shutdown()


def drain(rover: RoverBus) -> None:
    """Process everything already on the bus (each poll ends after an idle 5 ms)."""
    while rover.poll(timeout_s=0.005) > 0:
        pass


@st.composite
def rejected_junk(draw: st.DrawFn) -> can.Message:
    """A frame that the pilot must reject before using it (never a usable answer)."""
    node_ids = st.sampled_from(sorted(m.frame_id for m in NODE_MESSAGES))
    ids = st.one_of(node_ids, st.integers(0, 0x1FFF_FFFF))
    breaking = tuple(k for k in MUTATIONS if k != "crc_fixed")
    msg = draw(
        st.one_of(
            arbitrary_messages(ids),
            mutated(encoded(NODE_MESSAGES), kinds=breaking, ids=node_ids),
        )
    )
    assume(msg.arbitration_id not in PILOT_IDS or msg.is_extended_id)
    assume(expected_reason(msg) is not None)  # mutations that cancel out (1 in ~256)
    return msg


@fuzz(40, io=True)
@given(st.data())
def test_valid_answers_mixed_with_junk_are_all_used_and_the_junk_counted(
    data: st.DataObject,
) -> None:
    codec = CODEC
    nodes = Responder(ResponderSpec(start_operational=True), codec)
    cycles = data.draw(st.integers(1, 4), label="cycles")
    sent_junk: Counter[RejectReason] = Counter()
    valid_sent = 0
    with virtual_pair() as (pilot_bus, node_bus):
        rover = RoverBus(pilot_bus, codec=codec)
        rover.configure()
        for _ in range(cycles):
            k = rover.send_sync()
            frames = nodes.handle(codec.encode("SYNC", {}, sequence=k))
            valid_sent += len(frames)
            junk = data.draw(st.lists(rejected_junk(), max_size=30), label="junk")
            for msg in junk:
                reason = expected_reason(msg)
                assert reason is not None
                sent_junk[reason] += 1
                frames.insert(data.draw(st.integers(0, len(frames))), msg)
            for msg in frames:
                node_bus.send(msg)
            samples = rover.collect(k, timeout_s=2.0)
            assert all(w.valid for w in samples.wheels)
            assert all(s.valid for s in samples.steers)
            assert samples.imu is not None
            assert samples.imu.valid
            assert set(samples.node_health.values()) == {NodeHealth.OK}
        drain(rover)
    stats = rover.statistics()
    assert stats.accepted == valid_sent
    assert stats.rejected_by_reason == {r.value: n for r, n in sent_junk.items()}
    assert stats.rx_frames == valid_sent + sum(sent_junk.values())
    assert rover.receiver.rx_errors == 0
    for node in ALL_NODES:
        counters = rover.node_counters[node]
        assert counters.answered_cycles == cycles, node
        assert (counters.missing_answers, counters.late_answers) == (0, 0), node


_handled_ids = [m for m in NODE_MESSAGES if m.has_crc]


@fuzz(60, io=True)
@given(st.data())
def test_frames_that_pass_the_crc_never_break_the_drivers(data: st.DataObject) -> None:
    """Random payloads under a good CRC reach the device handlers: nothing escapes
    ``collect`` or ``poll``, every frame is accounted for, the samples stay finite and
    every event is one the monitor declares."""
    with virtual_pair() as (pilot_bus, node_bus):
        rover = RoverBus(pilot_bus, codec=CODEC)
        rover.configure()
        sent = 0
        for _ in range(data.draw(st.integers(1, 3), label="cycles")):
            k = rover.send_sync()
            reaching = crc_valid_payloads(_handled_ids, echo=k % SYNC_MODULUS)
            strategy = st.one_of(
                reaching,
                reaching,
                reaching,
                mutated(encoded(NODE_MESSAGES)),
                encoded(NODE_MESSAGES),
            )
            frames = data.draw(st.lists(strategy, min_size=10, max_size=60), label="frames")
            for msg in frames:
                node_bus.send(msg)
            sent += len(frames)
            samples = rover.collect(k, timeout_s=0.005)
            drain(rover)
            for wheel in samples.wheels:
                assert math.isfinite(wheel.position_rad)
                assert math.isfinite(wheel.velocity_rad_s)
            for steer in samples.steers:
                assert math.isfinite(steer.angle_rad)
            assert set(samples.node_health) == set(ALL_NODES)
            for event in rover.drain_events():
                assert event.spec in RoverBus.EMITS, event
    stats = rover.statistics()
    assert rover.receiver.rx_errors == 0
    assert stats.rx_frames == sent
    assert stats.accepted + stats.rejected + stats.ignored == sent
    assert RejectReason.UNDECODABLE.value not in stats.rejected_by_reason
