"""The MAVLink receive path under a flood: ``gateway.mavlink.datagrams`` gives
the messages and the bad-packet count pymavlink's robust ``parse_buffer`` gives for the
same bytes, without stepping over junk one byte at a time in Python; and a ``poll`` reads
a bounded number of datagrams in a bounded time (real UDP sockets on loopback)."""

from __future__ import annotations

import socket
from typing import Any

from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import LinkSettings, MavlinkVehicle, SigningPolicy
from gateway.mavlink.datagrams import parse_datagram
from tests.support.fuzz_profiles import fuzz
from vcan_sim.harness.memory_vehicle import InMemoryVehicle


class _Sink:
    def __init__(self) -> None:
        self.data = b""

    def write(self, data: bytes | bytearray) -> None:
        self.data = bytes(data)


def packed(msg: Any, *, mavlink1: bool = False, key: bytes | None = None) -> bytes:
    sink = _Sink()
    encoder = mavlink.MAVLink(sink, 255, 190)
    if key is not None:
        encoder.signing.secret_key = key
        encoder.signing.sign_outgoing = True
        encoder.signing.timestamp = 1
    encoder.send(msg, force_mavlink1=mavlink1)
    return sink.data


ARM = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
HEARTBEAT = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
VALID = [
    packed(ARM),
    packed(HEARTBEAT),
    packed(HEARTBEAT, mavlink1=True),
    packed(ARM, key=b"k" * 32),
    packed(mavlink.MAVLink_mission_count_message(1, 1, 3, 0)),
]


def reference(data: bytes) -> tuple[list[bytes], int] | None:
    """What pymavlink's own robust parser makes of ``data`` (None if it raises)."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    try:
        messages = parser.parse_buffer(data) or []
    except Exception:
        return None
    good = [bytes(m.get_msgbuf()) for m in messages if m.get_type() != "BAD_DATA"]
    bad = sum(m.get_type() == "BAD_DATA" for m in messages) + (parser.buf_len() > 0)
    return good, bad


def ours(data: bytes) -> tuple[list[bytes], int]:
    parsed = parse_datagram(data)
    return [bytes(m.get_msgbuf()) for m in parsed.messages], parsed.bad


def test_junk_around_and_between_messages_is_counted_once_a_run() -> None:
    arm, heartbeat = VALID[0], VALID[1]
    parsed = parse_datagram(b"\x00\x01junk" + arm + b"\x10" * 30 + heartbeat + b"tail")
    assert [m.get_type() for m in parsed.messages] == ["COMMAND_LONG", "HEARTBEAT"]
    assert parsed.messages[0].command == 400
    assert parsed.bad == 3


def test_a_bad_crc_a_cut_message_and_pure_junk_are_bad_packets() -> None:
    arm = VALID[0]
    bad_crc = arm[:-2] + bytes([arm[-2] ^ 0xFF, arm[-1]])
    assert ours(bad_crc) == ([], 1)
    assert ours(arm[:-1]) == ([], 1)
    assert ours(bytes(range(200))) == ([], 1)  # no magic byte at all
    assert ours(b"") == ([], 0)


def test_signed_mavlink1_and_unknown_messages_come_through() -> None:
    unknown = bytearray(packed(HEARTBEAT))
    unknown[7:10] = (0xEE, 0xEE, 0x00)  # a message id pymavlink has no definition of
    parsed = parse_datagram(VALID[2] + VALID[3] + bytes(unknown))
    kinds = [m.get_type() for m in parsed.messages]
    assert kinds[:2] == ["HEARTBEAT", "COMMAND_LONG"]
    assert kinds[2].startswith("UNKNOWN_")
    assert bytes(parsed.messages[1].get_msgbuf()) == VALID[3]  # signature and all
    assert parsed.bad == 0


pieces = st.one_of(
    st.binary(max_size=40),
    st.sampled_from(VALID),
    st.builds(lambda m, n: m[:n], st.sampled_from(VALID), st.integers(1, 60)),
    st.builds(
        lambda m, i, x: m[:i] + bytes([m[i % len(m)] ^ x]) + m[i + 1 :],
        st.sampled_from(VALID),
        st.integers(0, 59),
        st.integers(1, 255),
    ),
    st.sampled_from([b"\xfd", b"\xfe", b"\xfd\x09\x00", b"\xfe\x09"]),
)


@fuzz(300)
@given(parts=st.lists(pieces, max_size=6))
def test_the_same_as_pymavlink_robust_parsing(parts: list[bytes]) -> None:
    data = b"".join(parts)
    expected = reference(data)
    got = ours(data)
    if expected is None:  # pymavlink raised: ours does not, and counts it
        assert got[1] >= 1
    else:
        assert got == expected


def _flooded_vehicle(count: int, **settings: Any) -> tuple[MavlinkVehicle, socket.socket]:
    """A vehicle (signing off) with ``count`` junk datagrams waiting in its socket; on
    loopback a datagram is queued when ``sendto`` returns."""
    vehicle = MavlinkVehicle(
        InMemoryVehicle(),
        LinkSettings(address="udpin:127.0.0.1:0", signing=SigningPolicy.OFF, **settings),
    )
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for i in range(count):
        sender.sendto(bytes([i % 250]) * 40, vehicle.local_address)
    return vehicle, sender


def test_a_poll_reads_a_bounded_number_of_datagrams() -> None:
    vehicle, sender = _flooded_vehicle(25, max_datagrams_per_poll=10, receive_budget_s=60.0)
    with vehicle, sender:
        for polls, read in ((1, 10), (2, 20), (3, 25), (4, 25)):
            vehicle.poll(polls * 0.02)
            assert vehicle.stats.datagrams == read
        assert vehicle.stats.bad_packets == 25  # one run of junk each, nothing lost


def test_a_poll_stops_reading_when_its_time_budget_is_spent() -> None:
    vehicle, sender = _flooded_vehicle(3, receive_budget_s=0.0)
    with vehicle, sender:
        for polls in (1, 2, 3):
            vehicle.poll(polls * 0.02)
            assert vehicle.stats.datagrams == polls
