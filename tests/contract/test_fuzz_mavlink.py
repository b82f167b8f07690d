"""Fuzzing the MAVLink input path: datagrams over real UDP on 127.0.0.1 to the vehicle.

The vehicle is ``MavlinkVehicle`` over ``InMemoryVehicle`` (a ``VehicleModel`` that
honours the model contract and records every request in ``calls``, see
``test_mavlink_gcs``); the sender is a pymavlink ground station, signed (with the key)
or not, under each signing policy. Inputs:

- random datagrams, and byte-level mutations of valid packets (bit flips, byte changes,
  insertions, deletions, truncation, duplication, junk before or after, splices), which
  the parser must reject;
- structural mutations of valid packets with the CRC repaired (payload bytes, length,
  message id, flags, source ids, sequence), with the signature kept (now wrong),
  stripped, or made anew with the key: these reach the signature check and the handlers;
- well-formed messages of every type the vehicle handles with any field values (every
  integer of the field's width, any float32 including NaN and infinities, any bytes);
- replays of signed commands.

Properties: nothing escapes ``poll`` (``handler_errors`` and ``encode_errors`` stay 0),
every non-empty datagram is counted (received, bad or unknown), nothing is acted on
unless a packet the parser accepts carries it (and, with signing, a genuine signed
packet), and valid datagrams between the junk are all handled. A parameter read answered
after the junk proves the junk was processed first (loopback UDP keeps one sender's
order). Example counts: ``tests/support/fuzz_profiles.py``.
"""

from __future__ import annotations

import hashlib
import itertools
import struct
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import LinkStats, MavlinkVehicle, SigningPolicy
from tests.support.fuzz_profiles import fuzz
from tests.support.mavlink_link import open_link, write_key
from vcan_sim.harness.ground_station import GroundStation, mission_item_message, waypoints
from vcan_sim.harness.memory_vehicle import InMemoryVehicle

KEY = bytes(range(32))
POLICIES = [SigningPolicy.OFF, SigningPolicy.UNSIGNED_TELEMETRY, SigningPolicy.REQUIRED]
Link = tuple[MavlinkVehicle, GroundStation, InMemoryVehicle]

# -- the link -----------------------------------------------------------------------------


@contextmanager
def fuzz_link(policy: SigningPolicy) -> Iterator[Link]:
    """A vehicle under ``policy`` and a ground station holding the key unless OFF."""
    with tempfile.TemporaryDirectory(prefix="morca-fuzz-") as tmp:
        if policy is SigningPolicy.OFF:
            with open_link() as link:
                yield link
            return
        key_file = write_key(Path(tmp) / "mavlink.key", KEY)
        state_file = Path(tmp) / "signing.json"
        with open_link(key=KEY, signing=policy, key_file=key_file, state_file=state_file) as link:
            yield link


_SENTINEL_COMPONENTS = itertools.cycle(range(100, 160))
_CAPABILITIES = mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES


def sentinel(gcs: GroundStation) -> None:
    """A read-only command and its COMMAND_ACK: everything sent before it is handled.

    It is sent from a component id of its own, which the ACK is addressed to, so an
    answer to the fuzzed traffic cannot be mistaken for it.
    """
    component = next(_SENTINEL_COMPONENTS)
    mav = gcs.mav
    own, mav.srcComponent = mav.srcComponent, component
    try:
        mav.command_long_send(1, 1, _CAPABILITIES, 0, 0, 0, 0, 0, 0, 0, 0)
    finally:
        mav.srcComponent = own
    gcs.wait(
        "COMMAND_ACK", lambda m: m.command == _CAPABILITIES and m.target_component == component
    )


def seen(stats: LinkStats) -> int:
    """Packets and fragments the endpoint has counted in any way."""
    return stats.received + stats.bad_packets + stats.unknown_messages


def nothing_escaped(vehicle: MavlinkVehicle) -> None:
    assert vehicle.stats.handler_errors == 0
    assert vehicle.stats.encode_errors == 0


def parsed(datagram: bytes) -> list[Any]:
    """The messages pymavlink's robust parser accepts in ``datagram`` (the oracle of
    what could be acted on; the endpoint uses the same parser, one per datagram)."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    try:
        found = parser.parse_buffer(datagram) or []
    except Exception:  # the endpoint drops such a datagram whole
        return []
    return [m for m in found if m.get_type() != "BAD_DATA"]


# -- MAVLink 2 packets, built and repaired from the specification -------------------------

_HEADER_LEN = 10
_SIGNED = 0x01


@dataclass(frozen=True)
class Packet:
    """A MAVLink 2 packet split into its parts (``signature`` is b"" or 13 bytes:
    link id, 48-bit timestamp, 6-byte signature)."""

    header: bytes
    payload: bytes
    signature: bytes

    @staticmethod
    def parse(data: bytes) -> Packet:
        length = data[1]
        end = _HEADER_LEN + length
        return Packet(data[:_HEADER_LEN], data[_HEADER_LEN:end], data[end + 2 :])

    @property
    def msg_id(self) -> int:
        return int.from_bytes(self.header[7:10], "little")

    def build(self, *, key: bytes | None = None) -> bytes:
        """The packet with its length and CRC made right, and re-signed with ``key`` if
        given (else the signature block is kept as it is, right or wrong)."""
        header = bytearray(self.header)
        header[1] = len(self.payload)
        if self.signature:
            header[2] |= _SIGNED
        else:
            header[2] &= ~_SIGNED & 0xFF
        msg_class = mavlink.mavlink_map.get(self.msg_id)
        crc = mavlink.x25crc(bytes(header[1:]) + self.payload)
        crc.accumulate(bytes([msg_class.crc_extra if msg_class is not None else 0]))
        checksum: int = crc.crc
        body = bytes(header) + self.payload + checksum.to_bytes(2, "little")
        signature = self.signature
        if key is not None and signature:
            block = signature[:7]
            signature = block + hashlib.sha256(key + body + block).digest()[:6]
        return body + signature


BYTE_MUTATIONS = (
    "flip",
    "set",
    "insert",
    "delete",
    "truncate",
    "duplicate",
    "prefix",
    "suffix",
    "splice",
)


@st.composite
def byte_mutated(draw: st.DrawFn, original: bytes, other: bytes) -> bytes:
    """``original`` after 1..4 byte-level mutations (``splice`` mixes in ``other``)."""
    data = bytearray(original)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(BYTE_MUTATIONS))
        if not data:
            op = "insert"
        at = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "flip":
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif op == "set":
            data[at] = draw(st.integers(0, 255))
        elif op == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del data[at : at + draw(st.integers(1, 8))]
        elif op == "truncate":
            del data[at:]
        elif op == "duplicate":
            data[at:at] = data[at : at + draw(st.integers(1, 16))]
        elif op == "prefix":
            data[:0] = draw(st.binary(min_size=1, max_size=20))
        elif op == "suffix":
            data += draw(st.binary(min_size=1, max_size=20))
        else:
            cut = draw(st.integers(0, len(other)))
            data = data[:at] + bytearray(other[cut:])
    return bytes(data)


@st.composite
def mutated_from(draw: st.DrawFn, originals: list[bytes]) -> bytes:
    """One of ``originals`` after byte-level mutations (splices from another one)."""
    original = draw(st.sampled_from(originals))
    return draw(byte_mutated(original, draw(st.sampled_from(originals))))


STRUCTURAL = ("payload", "length", "msg_id", "flags", "source", "seq")


@st.composite
def repaired(draw: st.DrawFn, original: bytes, *, signature: str) -> bytes:
    """``original`` with a structural change and a good CRC.

    ``signature``: ``keep`` (the old block, now wrong), ``strip`` (unsigned), ``resign``
    (a genuine signature with ``KEY``: what a ground station holding the key could send).
    """
    packet = Packet.parse(original)
    header, payload = bytearray(packet.header), bytearray(packet.payload)
    for _ in range(draw(st.integers(1, 3))):
        change = draw(st.sampled_from(STRUCTURAL))
        if change == "payload" and payload:
            at = draw(st.integers(0, len(payload) - 1))
            payload[at] = draw(st.integers(0, 255))
        elif change in ("payload", "length"):
            size = draw(st.integers(0, 255))
            payload = (payload + bytearray(draw(st.binary(min_size=size, max_size=size))))[:size]
        elif change == "msg_id":
            ids = st.one_of(st.sampled_from(sorted(mavlink.mavlink_map)), st.integers(0, 2**24 - 1))
            header[7:10] = draw(ids).to_bytes(3, "little")
        elif change == "flags":
            header[2] = draw(st.integers(0, 255))
            header[3] = draw(st.integers(0, 255))
        elif change == "source":
            header[5] = draw(st.sampled_from([1, 0, 255, draw(st.integers(0, 255))]))
            header[6] = draw(st.sampled_from([1, 0, 190, draw(st.integers(0, 255))]))
        else:
            header[4] = draw(st.integers(0, 255))
    block = b"" if signature == "strip" else packet.signature
    if header[2] & _SIGNED and not block:
        header[2] &= ~_SIGNED & 0xFF
    changed = replace(packet, header=bytes(header), payload=bytes(payload), signature=block)
    return changed.build(key=KEY if signature == "resign" else None)


# -- valid messages -----------------------------------------------------------------------

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
GUIDED, AUTO = 15, 10


def base_messages() -> list[Any]:
    """One valid message of each kind the vehicle acts on or answers."""
    item = mission_item_message(waypoints((2.0, 1.0))[0], 0)
    return [
        mavlink.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0),
        mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, GUIDED, 0, 0, 0, 0, 0),
        mavlink.MAVLink_command_int_message(1, 1, 1, 178, 0, 0, 1, 0.2, -1, 0, 0, 0, 0),
        mavlink.MAVLink_set_mode_message(1, 1, AUTO),
        mavlink.MAVLink_mission_count_message(1, 1, 1, 0),
        item,
        mavlink.MAVLink_mission_clear_all_message(1, 1, 0),
        mavlink.MAVLink_mission_set_current_message(1, 1, 0),
        mavlink.MAVLink_mission_request_list_message(1, 1, 0),
        mavlink.MAVLink_mission_request_int_message(1, 1, 0, 0),
        mavlink.MAVLink_param_set_message(1, 1, b"CRUISE_SPEED", 0.2, 9),
        mavlink.MAVLink_param_request_list_message(1, 1),
        mavlink.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, 1, 0x0DF8, 1.0, 2.0, 0, 0, 0, 0, 0, 0, 0, 0, 0
        ),
        mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3),
    ]


_READ_ONLY_COMMANDS = frozenset({510, 511, 512, 520, 241})
_GUARDED_TYPES = frozenset(
    {
        "MISSION_COUNT",
        "MISSION_ITEM",
        "MISSION_ITEM_INT",
        "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT",
        "SET_MODE",
        "SET_POSITION_TARGET_LOCAL_NED",
        "PARAM_SET",
    }
)


def could_move(msg: Any) -> bool:
    """A message the specification says must be signed when signing is on (DESIGN §6,
    docs/mavlink.md): mission changes, modes, guided targets, parameters, commands."""
    kind = msg.get_type()
    if kind in ("COMMAND_LONG", "COMMAND_INT"):
        return int(msg.command) not in _READ_ONLY_COMMANDS
    return kind in _GUARDED_TYPES


BASES = base_messages()
GUARDED_BASES = [m for m in BASES if could_move(m)]

HANDLED_TYPES = [
    mavlink.MAVLink_command_long_message,
    mavlink.MAVLink_command_int_message,
    mavlink.MAVLink_set_mode_message,
    mavlink.MAVLink_set_position_target_local_ned_message,
    mavlink.MAVLink_mission_set_current_message,
    mavlink.MAVLink_mission_count_message,
    mavlink.MAVLink_mission_item_message,
    mavlink.MAVLink_mission_item_int_message,
    mavlink.MAVLink_mission_request_list_message,
    mavlink.MAVLink_mission_request_message,
    mavlink.MAVLink_mission_request_int_message,
    mavlink.MAVLink_mission_clear_all_message,
    mavlink.MAVLink_mission_ack_message,
    mavlink.MAVLink_param_request_list_message,
    mavlink.MAVLink_param_request_read_message,
    mavlink.MAVLink_param_set_message,
    mavlink.MAVLink_heartbeat_message,
]

_INT_BITS = {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64}
_UINT_BITS = {"uint8_t": 8, "uint16_t": 16, "uint32_t": 32, "uint64_t": 64}
_FAVOURITES: dict[str, list[Any]] = {
    "target_system": [1, 1, 0],
    "target_component": [1, 1, 0],
    "command": [ARM, 176, 178, 300, 224, 400, 510, 511, 512, 520, 16, 31010, 31011, 31013],
    "mission_type": [0, 0, 1, 2, 255],
    "frame": [1, 0, 3, 6, 7, 21],
    "coordinate_frame": [1, 8, 9],
    "custom_mode": [4, 10, 15],
    "base_mode": [1, 0, 129],
    "param_id": [b"CRUISE_SPEED", b"WP_RADIUS", b"TILT_MAX", b"", b"X" * 16],
    "seq": [0, 1, 2, 65535],
    "count": [0, 1, 2, 3, 500, 501],
    "param_index": [-1, 0, 4, 5, 32767],
    "param1": [0.0, 1.0, 15.0],
    "param2": [0.0, 1.0, 15.0],
    "type_mask": [0x0DF8, 0x0FFF, 0],
}


def _field(type_name: str, length: int) -> st.SearchStrategy[Any]:
    if type_name == "char":
        return st.binary(max_size=length)
    if type_name == "float":
        one: st.SearchStrategy[Any] = st.floats(width=32)
    elif type_name == "double":
        one = st.floats()
    elif type_name in _INT_BITS:
        bits = _INT_BITS[type_name]
        one = st.integers(-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    else:
        one = st.integers(0, 2 ** _UINT_BITS[type_name] - 1)
    return st.lists(one, min_size=length, max_size=length) if length else one


@st.composite
def any_values(draw: st.DrawFn, msg_class: Any) -> Any:
    """A ``msg_class`` message with any values its fields can carry."""
    lengths = dict(zip(msg_class.ordered_fieldnames, msg_class.array_lengths, strict=True))
    values = []
    for name, type_name in zip(msg_class.fieldnames, msg_class.fieldtypes, strict=True):
        strategy = _field(type_name, lengths[name])
        if name in _FAVOURITES and not lengths[name]:
            strategy = st.one_of(st.sampled_from(_FAVOURITES[name]), strategy)
        values.append(draw(strategy))
    return msg_class(*values)


any_message = st.one_of(
    st.sampled_from(HANDLED_TYPES).flatmap(any_values),
    st.sampled_from(sorted(mavlink.mavlink_map)).map(mavlink.mavlink_map.get).flatmap(any_values),
)


def send_all(gcs: GroundStation, messages: list[Any]) -> int:
    """Send what pymavlink can encode; the number sent."""
    sent = 0
    for msg in messages:
        try:
            gcs.send(msg)
        except (struct.error, OverflowError):
            continue  # pymavlink itself cannot encode it: nothing reaches the wire
        sent += 1
    return sent


# -- the properties -----------------------------------------------------------------------


@pytest.mark.parametrize("policy", POLICIES, ids=lambda p: p.value)
@fuzz(40, io=True)
@given(data=st.data())
def test_junk_datagrams_are_counted_and_act_on_nothing(
    policy: SigningPolicy, data: st.DataObject
) -> None:
    with fuzz_link(policy) as (vehicle, gcs, model):
        bases = data.draw(st.lists(st.sampled_from(BASES), min_size=1, max_size=3), label="bases")
        originals = [gcs.packed(m) for m in bases]
        junk = st.one_of(st.binary(max_size=300), mutated_from(originals))
        datagrams = data.draw(st.lists(junk, min_size=1, max_size=8), label="datagrams")
        before = seen(vehicle.stats)
        for datagram in datagrams:
            gcs.send_raw(datagram)
        sentinel(gcs)
        nothing_escaped(vehicle)
        non_empty = sum(1 for d in datagrams if d)
        assert seen(vehicle.stats) - before >= non_empty + 1  # + the sentinel
        acceptable = [m for d in datagrams for m in parsed(d)]
        if not acceptable:
            assert model.calls == []
        intact = any(o in d for o in originals for d in datagrams)
        if policy is not SigningPolicy.OFF and not intact:
            assert model.calls == []  # nothing without a genuine signature


def no_message_in(datagram: bytes) -> bool:
    return not parsed(datagram)


def as_float32(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


@pytest.mark.parametrize("policy", POLICIES, ids=lambda p: p.value)
@fuzz(30, io=True)
@given(data=st.data())
def test_valid_datagrams_among_junk_are_all_handled(
    policy: SigningPolicy, data: st.DataObject
) -> None:
    """Each datagram is parsed on its own: junk before, between and after valid ones
    (and trailing junk in a valid packet's own datagram) loses none of them."""
    speeds = data.draw(
        st.lists(st.floats(0.02, 0.5).map(as_float32), min_size=1, max_size=5, unique=True),
        label="CRUISE_SPEED values",
    )
    with fuzz_link(policy) as (vehicle, gcs, model):
        originals = [gcs.packed(m) for m in BASES[:3]]
        junk = st.one_of(st.binary(max_size=200), mutated_from(originals)).filter(no_message_in)
        for speed in [*speeds, None]:
            for datagram in data.draw(st.lists(junk, max_size=3), label="junk before"):
                gcs.send_raw(datagram)
            if speed is None:
                break
            valid = gcs.packed(mavlink.MAVLink_param_set_message(1, 1, b"CRUISE_SPEED", speed, 9))
            trailing = data.draw(st.one_of(st.just(b""), junk), label="trailing junk")
            gcs.send_raw(valid + trailing)
        sentinel(gcs)
        nothing_escaped(vehicle)
        assert model.calls == [("set_param", ("CRUISE_SPEED", s)) for s in speeds]
        assert model.values["CRUISE_SPEED"] == speeds[-1]


@pytest.mark.parametrize(
    "policy", [SigningPolicy.OFF, SigningPolicy.REQUIRED], ids=lambda p: p.value
)
@fuzz(60, io=True)
@given(data=st.data())
def test_messages_with_any_field_values_never_break_the_handlers(
    policy: SigningPolicy, data: st.DataObject
) -> None:
    """Genuine (signed when signing is on) messages of every kind with any values, after a
    random start (mode, armed, a mission being uploaded): each is received and handled,
    nothing escapes, and the vehicle still answers."""
    prelude = data.draw(st.lists(st.sampled_from(BASES), max_size=4), label="prelude")
    messages = data.draw(st.lists(any_message, min_size=1, max_size=10), label="messages")
    with fuzz_link(policy) as (vehicle, gcs, _model):
        before = vehicle.stats.received
        sent = send_all(gcs, prelude + messages)
        sentinel(gcs)
        nothing_escaped(vehicle)
        assert vehicle.stats.received - before == sent + 1
        assert vehicle.stats.bad_packets == vehicle.stats.bad_signature == 0
        sentinel(gcs)


@pytest.mark.parametrize(
    "policy", [SigningPolicy.UNSIGNED_TELEMETRY, SigningPolicy.REQUIRED], ids=lambda p: p.value
)
@fuzz(60, io=True)
@given(data=st.data())
def test_altered_or_replayed_signed_commands_are_refused(
    policy: SigningPolicy, data: st.DataObject
) -> None:
    """A genuine signed command changed in any way (CRC repaired, signature kept or
    stripped) is never acted on; sent again, it is counted as a replay and changes
    nothing more than the genuine one did."""
    bases = data.draw(st.lists(st.sampled_from(GUARDED_BASES), min_size=1, max_size=3))
    replays = 0
    with fuzz_link(policy) as (vehicle, gcs, model):
        for base in bases:
            original = gcs.packed(base)
            how = data.draw(st.sampled_from(["keep", "strip", "replay"]), label="alteration")
            if how == "replay":
                gcs.send_raw(original)
                sentinel(gcs)
                acted = list(model.calls)
                for _ in range(data.draw(st.integers(1, 3), label="replays")):
                    gcs.send_raw(original)
                    replays += 1
                sentinel(gcs)
                assert model.calls == acted
                continue
            altered = data.draw(repaired(original, signature=how), label="altered")
            if altered == original:
                continue
            before = (list(model.calls), seen(vehicle.stats))
            gcs.send_raw(altered)
            sentinel(gcs)
            assert model.calls == before[0], altered.hex()
            assert seen(vehicle.stats) > before[1] + 1
        nothing_escaped(vehicle)
        assert vehicle.stats.replayed == replays


@pytest.mark.parametrize("policy", POLICIES, ids=lambda p: p.value)
@fuzz(40, io=True)
@given(data=st.data())
def test_repaired_mutations_of_valid_packets_never_break_the_endpoint(
    policy: SigningPolicy, data: st.DataObject
) -> None:
    """Packets with a good CRC around changed contents (payload, length, message id,
    flags, source, sequence; signature kept, stripped or made anew) reach the signature
    check and the handlers: nothing escapes and each is counted."""
    signatures = ["keep", "strip"] if policy is SigningPolicy.OFF else ["keep", "strip", "resign"]
    with fuzz_link(policy) as (vehicle, gcs, _model):
        originals = [gcs.packed(m) for m in BASES]
        strategy = st.sampled_from(signatures).flatmap(
            lambda how: st.sampled_from(originals).flatmap(lambda o: repaired(o, signature=how))
        )
        packets = data.draw(st.lists(strategy, min_size=1, max_size=10), label="packets")
        before = seen(vehicle.stats)
        for packet in packets:
            gcs.send_raw(packet)
        sentinel(gcs)
        nothing_escaped(vehicle)
        assert seen(vehicle.stats) - before >= len(packets) + 1
