"""Authenticated command frames (``drivers.secoc``): spoofed, replayed, reordered and
tampered frames refused, each for its reason; the key file provisioned like MAVLink's."""

from __future__ import annotations

import doctest
import itertools
from pathlib import Path

import can
import pytest

from drivers import secoc
from drivers.codec import Codec, Frame
from drivers.secoc import SecOcError, SecOcReceiver, SecOcSender, Verdict, load_key

CODEC = Codec.load()
KEY = bytes(range(32))


def test_the_examples_run() -> None:
    assert doctest.testmod(secoc).failed == 0


def command(velocity_rad_s: float, sequence: int) -> can.Message:
    return CODEC.encode(
        "WHEEL_CMD_LF", {"mode": 1, "velocity_target": velocity_rad_s}, sequence=sequence
    )


def pair(clock_us: int = 1_000) -> tuple[SecOcSender, SecOcReceiver]:
    ticks = itertools.count(clock_us)
    return SecOcSender(KEY, clock_us=lambda: next(ticks)), SecOcReceiver(KEY)


def test_good_frames_pass_and_carry_the_classic_payload_unchanged() -> None:
    sender, receiver = pair()
    for k in range(20):
        plain = command(0.1 * k, k)
        verified = receiver.verify(sender.protect(plain))
        assert isinstance(verified, can.Message)
        assert bytes(verified.data) == bytes(plain.data)
        frame = CODEC.decode(verified)
        assert isinstance(frame, Frame)
        assert frame.signals["velocity_target"] == pytest.approx(0.1 * k)


def test_the_freshness_grows_even_when_the_clock_stands_still() -> None:
    sender, receiver = SecOcSender(KEY, clock_us=lambda: 5), SecOcReceiver(KEY)
    assert all(
        isinstance(receiver.verify(sender.protect(command(0, k))), can.Message) for k in range(5)
    )


def test_spoofed_replayed_reordered_and_tampered_frames_are_refused() -> None:
    sender, receiver = pair()
    first, second = sender.protect(command(1.0, 1)), sender.protect(command(1.0, 2))
    assert isinstance(receiver.verify(second), can.Message)
    assert receiver.verify(first) is Verdict.STALE_FRESHNESS  # reordered
    assert receiver.verify(second) is Verdict.STALE_FRESHNESS  # replayed
    assert receiver.verify(command(-8.0, 3)) is Verdict.UNAUTHENTICATED  # classic, valid CRC
    forged = bytearray(sender.protect(command(1.0, 3)).data)
    forged[2:4] = command(-8.0, 3).data[2:4]  # the velocity changed, MAC kept
    tampered = can.Message(
        arbitration_id=0x101, data=bytes(forged), is_fd=True, is_extended_id=False
    )
    assert receiver.verify(tampered) is Verdict.BAD_MAC
    other_key = SecOcSender(bytes(32), clock_us=lambda: 10**12).protect(command(-8.0, 3))
    assert receiver.verify(other_key) is Verdict.BAD_MAC
    moved = can.Message(  # a good frame of one id sent on another
        arbitration_id=0x102,
        data=bytes(sender.protect(command(1.0, 4)).data),
        is_fd=True,
        is_extended_id=False,
    )
    assert receiver.verify(moved) is Verdict.BAD_MAC


def test_the_key_file_is_refused_unless_private_and_64_hex_characters(tmp_path: Path) -> None:
    path = tmp_path / "can.key"
    path.write_text(KEY.hex() + "\n")
    path.chmod(0o644)
    with pytest.raises(SecOcError, match="chmod 600"):
        load_key(path)
    path.chmod(0o600)
    assert load_key(path) == KEY
    path.write_text("abc\n")
    with pytest.raises(SecOcError, match="64 hexadecimal"):
        load_key(path)
    with pytest.raises(SecOcError, match="cannot read"):
        load_key(tmp_path / "missing.key")
