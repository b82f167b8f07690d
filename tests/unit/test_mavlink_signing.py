"""Signing checks, the key file and the state file (``gateway.mavlink.signing``).

Packets are real MAVLink 2 bytes signed by pymavlink's encoder; only the clock is given
explicitly, so timestamps are deterministic.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.signing import (
    NEW_STREAM_WINDOW_TICKS,
    Signing,
    SigningError,
    Verdict,
    load_key,
    wall_to_ticks,
)

KEY = bytes(range(32))
NOW_S = 1_760_000_000.0


def sender(key: bytes, *, timestamp: int, system: int = 255, link_id: int = 1) -> Any:
    mav = mavlink.MAVLink(None, system, 190)
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp
    return mav


def packet(mav: Any) -> bytes:
    return bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav))


def signing(tmp_path: Path, now_s: float = NOW_S) -> Signing:
    return Signing(KEY, state_path=tmp_path / "state.json", wall_clock_s=lambda: now_s)


def test_good_unsigned_bad_and_replayed_packets(tmp_path: Path) -> None:
    check = signing(tmp_path)
    gcs = sender(KEY, timestamp=wall_to_ticks(NOW_S))
    first = packet(gcs)
    assert check.check(first, 255, 190) is Verdict.GOOD
    assert check.check(first, 255, 190) is Verdict.REPLAYED
    assert check.check(packet(gcs), 255, 190) is Verdict.GOOD
    plain = bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mavlink.MAVLink(None)))
    assert check.check(plain, 255, 190) is Verdict.UNSIGNED
    forged = packet(sender(bytes(32), timestamp=wall_to_ticks(NOW_S) + 10))
    assert check.check(forged, 255, 190) is Verdict.BAD_SIGNATURE
    tampered = bytearray(packet(gcs))
    tampered[-1] ^= 1
    assert check.check(tampered, 255, 190) is Verdict.BAD_SIGNATURE


def test_a_forged_packet_with_a_huge_timestamp_cannot_lock_out_the_sender(
    tmp_path: Path,
) -> None:
    check = signing(tmp_path)
    ticks = wall_to_ticks(NOW_S)
    forged = bytearray(packet(sender(bytes(32), timestamp=2**48 - 10)))
    assert check.check(forged, 255, 190) is Verdict.BAD_SIGNATURE
    assert check.check(packet(sender(KEY, timestamp=ticks)), 255, 190) is Verdict.GOOD
    assert check.timestamp < 2**47


def test_a_new_stream_more_than_a_minute_old_is_refused(tmp_path: Path) -> None:
    check = signing(tmp_path)
    check.advance()
    old = wall_to_ticks(NOW_S) - NEW_STREAM_WINDOW_TICKS - 100
    assert check.check(packet(sender(KEY, timestamp=old)), 255, 190) is Verdict.REPLAYED
    recent = wall_to_ticks(NOW_S) - NEW_STREAM_WINDOW_TICKS + 100
    assert check.check(packet(sender(KEY, timestamp=recent)), 254, 190) is Verdict.GOOD


def test_streams_are_told_apart_by_link_and_source(tmp_path: Path) -> None:
    check = signing(tmp_path)
    ticks = wall_to_ticks(NOW_S)
    one = sender(KEY, timestamp=ticks + 1000, link_id=1)
    two = sender(KEY, timestamp=ticks, link_id=2)
    assert check.check(packet(one), 255, 190) is Verdict.GOOD
    assert check.check(packet(two), 255, 190) is Verdict.GOOD  # older, but its own stream


def test_the_state_survives_a_restart_with_a_clock_gone_backwards(tmp_path: Path) -> None:
    first = signing(tmp_path)
    ticks = wall_to_ticks(NOW_S)
    received = packet(sender(KEY, timestamp=ticks + 500))
    assert first.check(received, 255, 190) is Verdict.GOOD
    first.save()
    saved = json.loads((tmp_path / "state.json").read_text())
    assert saved["timestamp"] == ticks + 500
    assert os.stat(tmp_path / "state.json").st_mode & 0o777 == 0o600
    second = signing(tmp_path, now_s=NOW_S - 86_400)
    assert second.timestamp == ticks + 500
    assert second.check(received, 255, 190) is Verdict.REPLAYED
    third = signing(tmp_path, now_s=NOW_S + 10)
    assert third.timestamp == wall_to_ticks(NOW_S + 10)


def test_attach_gives_the_encoder_our_timestamp(tmp_path: Path) -> None:
    check = signing(tmp_path)
    mav = mavlink.MAVLink(None, 1, 1)
    check.attach(mav)
    start = check.timestamp
    packet(mav)
    assert check.timestamp == start + 1  # pymavlink counts one per signed message
    assert check.check(packet(sender(KEY, timestamp=start + 100)), 255, 190) is Verdict.GOOD
    assert mav.signing.timestamp == start + 100  # never behind what we have seen


def test_an_unreadable_state_file_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "state.json").write_text("{not json")
    with pytest.raises(SigningError, match=r"state file.*remove it deliberately"):
        signing(tmp_path)


def test_key_file_rules(tmp_path: Path) -> None:
    path = tmp_path / "mavlink.key"
    path.write_text(KEY.hex().upper() + "\n")
    path.chmod(0o600)
    assert load_key(path) == KEY
    path.chmod(0o640)
    with pytest.raises(SigningError, match="mode 0640"):
        load_key(path)
    path.chmod(0o400)
    assert load_key(path) == KEY
    path.chmod(0o600)
    path.write_text("too short")
    with pytest.raises(SigningError, match="64 hexadecimal"):
        load_key(path)
    path.write_bytes(KEY)  # raw bytes are not the format
    with pytest.raises(SigningError, match=r"64 hexadecimal|cannot read"):
        load_key(path)
    with pytest.raises(SigningError, match="No such file"):
        load_key(tmp_path / "missing.key")


def test_wall_to_ticks_counts_ten_microseconds_since_2015() -> None:
    assert wall_to_ticks(1_420_070_400.0) == 0
    assert wall_to_ticks(1_420_070_401.0) == 100_000
    assert wall_to_ticks(time.time()) > 0
