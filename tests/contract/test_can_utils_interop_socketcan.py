"""Interop with can-utils on a real kernel ``vcan0``: ``cansend`` in, ``candump`` out.

Frames typed on the command line with ``cansend`` must be decoded (or rejected, for the
right reason) by our codec and drivers; ``candump`` must show the SYNC, NMT and command
frames our drivers send with the ids and payloads the DBC says.

The reference for "what the DBC says" is built without our codec: cantools encodes and
decodes the signals straight from ``dbc/rocky7.dbc``, and crccheck's CRC-8/SAE-J1850
computes the E2E byte as the DBC's top comment specifies (over the 11-bit id as two
bytes, low byte first, then payload bytes 1..7). candump's ``-L`` output is read back
with python-can's candump-log reader.

Runs only where a real ``vcan0`` and can-utils exist: ``scripts/vcan-vm`` provides both.
"""

from __future__ import annotations

import math
import os
import selectors
import subprocess
import time
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import can
import cantools
import pytest
from crccheck.crc import Crc8SaeJ1850  # type: ignore[import-untyped]  # ships no types

import dbc
from drivers.bus_stats import BusStats
from drivers.codec import Codec, Frame, Rejection, RejectReason
from drivers.receive_path import ReceivePath
from drivers.rover_bus import RoverBus
from drivers.rover_config import RoverBusConfig
from pilot.types import Setpoints
from tests.support.socketcan_vcan0 import (
    CHANNEL,
    can_utils_problem,
    require,
    socketcan_bus,
    vcan0_problem,
)

pytestmark = pytest.mark.socketcan

DB: Any = cantools.database.load_file(str(dbc.rocky7_path()))  # a can.Database (loose types)
RECV_TIMEOUT_S = 5.0
TOOL_TIMEOUT_S = 30.0
PROBE_ID = 0x7FF
"""A frame id the DBC does not use: marks the start and end of what candump must show."""


@pytest.fixture
def bus() -> Iterator[can.BusABC]:
    require(vcan0_problem())
    require(can_utils_problem())
    with socketcan_bus() as opened:
        yield opened


def reference_payload(name: str, values: Mapping[str, float], *, strict: bool = True) -> bytes:
    """``name``'s payload as the DBC specifies it, CRC included (cantools and crccheck only).

    ``values`` holds every signal but ``crc``; ``strict=False`` lets a value outside the
    DBC minimum/maximum through, to build a frame a receiver must reject.
    """
    message = DB.get_message_by_name(name)
    if all(signal.name != "crc" for signal in message.signals):  # SYNC
        return bytes(message.encode(dict(values), strict=strict))
    data_id = message.frame_id.to_bytes(2, "little")
    unprotected = message.encode({**values, "crc": 0}, strict=strict)
    crc = Crc8SaeJ1850.calc(data_id + bytes(unprotected[1:8]))
    return bytes(message.encode({**values, "crc": crc}, strict=strict))


def cansend(frame_id: int, payload: bytes) -> None:
    """Send one classic frame with can-utils' ``cansend`` (``ID#HEX``)."""
    subprocess.run(
        ["cansend", CHANNEL, f"{frame_id:03X}#{payload.hex().upper()}"],
        check=True,
        capture_output=True,
        timeout=TOOL_TIMEOUT_S,
    )


def received(bus: can.BusABC) -> can.Message:
    message = bus.recv(timeout=RECV_TIMEOUT_S)
    assert message is not None, f"nothing received within {RECV_TIMEOUT_S} s"
    return message


# -- cansend -> our codec and drivers ---------------------------------------------------

WHEEL_STATUS = {
    "sync_echo": 7,
    "position": 123_456,
    "velocity": 1.25,
    "state": 1,
    "current_limited": 0,
    "overtemp_warning": 1,
}
IMU_RATE = {"sync_echo": 7, "rate_x": 0.1, "rate_y": -0.2, "rate_z": 0.05}
HEARTBEAT = {"counter": 3, "nmt_state": 5, "drive_enabled": 1}


@pytest.mark.parametrize(
    ("name", "values", "node"),
    [
        ("WHEEL_STATUS_LF", WHEEL_STATUS, "WD_LF"),
        ("IMU_RATE", IMU_RATE, "IMU"),
        ("HEARTBEAT_SD_RF", HEARTBEAT, "SD_RF"),
    ],
)
def test_a_frame_from_cansend_is_decoded_by_the_codec(
    bus: can.BusABC, name: str, values: dict[str, float], node: str
) -> None:
    frame_id = DB.get_message_by_name(name).frame_id
    cansend(frame_id, reference_payload(name, values))
    message = received(bus)
    assert message.arbitration_id == frame_id
    frame = Codec.load().decode(message)
    assert isinstance(frame, Frame), frame
    assert (frame.name, frame.node) == (name, node)
    sequence_name = "sync_echo" if "sync_echo" in values else "counter"
    assert frame.sequence == values[sequence_name]
    expected = {k: v for k, v in values.items() if k != sequence_name}
    assert frame.signals == pytest.approx(expected, abs=1e-9)


def test_bad_frames_from_cansend_are_rejected_for_their_reason_and_counted(
    bus: can.BusABC,
) -> None:
    assert all(m.frame_id != PROBE_ID for m in DB.messages)
    status = DB.get_message_by_name("WHEEL_STATUS_LF")
    good = reference_payload(status.name, WHEEL_STATUS)
    bad_crc = bytes(status.encode({**WHEEL_STATUS, "crc": good[0] ^ 0x5A}))
    tilt = {"sync_echo": 7, "roll": 0.0, "pitch": 3.0, "temperature": 20.0, "accel_valid": 1}
    out_of_range = reference_payload("IMU_TILT", tilt, strict=False)  # pitch max is pi/2
    frames = [
        (PROBE_ID, bytes(8), RejectReason.UNKNOWN_ID),
        (status.frame_id, good[:7], RejectReason.WRONG_LENGTH),
        (status.frame_id, bad_crc, RejectReason.BAD_CRC),
        (DB.get_message_by_name("IMU_TILT").frame_id, out_of_range, RejectReason.OUT_OF_RANGE),
        (status.frame_id, good, None),
        (status.frame_id, good, RejectReason.REPEATED_COUNTER),  # the same SYNC echo again
    ]
    stats = BusStats()
    path = ReceivePath(Codec.load(), stats=stats)
    outcomes: list[RejectReason | None] = []
    for frame_id, payload, _ in frames:
        cansend(frame_id, payload)
        result = path.process(received(bus), now_s=time.monotonic())
        assert result is not None
        outcomes.append(result.reason if isinstance(result, Rejection) else None)
    assert outcomes == [reason for _, _, reason in frames]
    snapshot = stats.snapshot(now_s=time.monotonic())
    assert (snapshot.rx_frames, snapshot.accepted, snapshot.rejected) == (6, 1, 5)
    assert snapshot.rejected_by_reason == {r.value: 1 for _, _, r in frames if r is not None}


def test_a_status_answer_from_cansend_reaches_the_rover_bus(bus: can.BusABC) -> None:
    config = RoverBusConfig()
    rover = RoverBus(bus, config=config)
    rover.configure()
    k = rover.send_sync()
    answer = {**WHEEL_STATUS, "sync_echo": k % 256, "position": 4096, "velocity": -0.5}
    cansend(
        DB.get_message_by_name("WHEEL_STATUS_LR").frame_id,
        reference_payload("WHEEL_STATUS_LR", answer),
    )
    # The other nine nodes do not exist: collect waits its timeout for them.
    samples = rover.collect(k, timeout_s=1.0)
    assert [w.valid for w in samples.wheels] == [False, False, True, False, False, False]
    wheel = samples.wheels[2]
    rad_per_tick = 2 * math.pi / config.encoder_ticks_per_wheel_rev
    assert wheel.position_rad == pytest.approx(4096 * rad_per_tick)
    assert wheel.velocity_rad_s == pytest.approx(-0.5)
    assert wheel.enabled
    counters = rover.node_counters
    assert (counters["WD_LR"].answered_cycles, counters["WD_LF"].answered_cycles) == (1, 0)
    assert counters["WD_LF"].missing_answers > 0
    assert rover.statistics().rejected == 0


# -- our drivers -> candump ---------------------------------------------------------------


class Candump:
    """``candump -L vcan0`` in a child process; its lines are read with a deadline."""

    def __init__(self) -> None:
        self._process = subprocess.Popen(
            ["candump", "-L", CHANNEL], stdout=subprocess.PIPE, stderr=subprocess.PIPE
        )
        assert self._process.stdout is not None
        self._fd = self._process.stdout.fileno()
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._fd, selectors.EVENT_READ)
        self._buffer = b""

    def lines_until(self, done: Callable[[str], bool], *, timeout_s: float) -> list[str]:
        """Lines read until one satisfies ``done`` (included); [] if none does in time."""
        deadline = time.monotonic() + timeout_s
        lines: list[str] = []
        while True:
            while b"\n" in self._buffer:
                line, self._buffer = self._buffer.split(b"\n", 1)
                lines.append(line.decode())
                if done(lines[-1]):
                    return lines
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not self._selector.select(timeout=remaining):
                return []
            chunk = os.read(self._fd, 65536)
            if not chunk:
                raise AssertionError(f"candump exited: {self._stop()}")
            self._buffer += chunk

    def _stop(self) -> str:
        if self._process.poll() is None:
            self._process.terminate()
        _, stderr = self._process.communicate(timeout=TOOL_TIMEOUT_S)
        return stderr.decode(errors="replace").strip()

    def close(self) -> None:
        self._selector.close()
        self._stop()


def probe_line(line: str) -> bool:
    return f" {CHANNEL} {PROBE_ID:03X}#" in line


def candump_started(bus: can.BusABC, candump: Candump) -> None:
    """Wait until candump hears the bus: probe frames until one shows up."""
    deadline = time.monotonic() + RECV_TIMEOUT_S * 4
    while time.monotonic() < deadline:
        bus.send(can.Message(arbitration_id=PROBE_ID, data=b"\x00", is_extended_id=False))
        if candump.lines_until(probe_line, timeout_s=0.5):
            return
    pytest.fail("candump heard none of the probe frames")


class SentFrames(can.Listener):
    def __init__(self) -> None:
        self.messages: list[can.Message] = []

    def on_message_received(self, msg: can.Message) -> None:
        self.messages.append(msg)


def test_candump_shows_our_sync_nmt_and_commands_as_the_dbc_says(
    bus: can.BusABC, tmp_path: Path
) -> None:
    candump = Candump()
    try:
        candump_started(bus, candump)
        rover = RoverBus(bus)
        sent = SentFrames()
        rover.add_listener(sent)
        rover.configure()
        rover.activate()  # NMT ENABLE_DRIVES to all nodes
        velocities = (0.5, 1.0, 1.5, -0.5, -1.0, -1.5)
        angles = (0.25, -0.125)
        for _ in range(2):
            rover.send_sync()
            rover.send_setpoints(Setpoints(velocities, angles, drive_enabled=True))
        bus.send(can.Message(arbitration_id=PROBE_ID, data=b"\x01", is_extended_id=False))
        lines = candump.lines_until(probe_line, timeout_s=RECV_TIMEOUT_S)
    finally:
        candump.close()
    assert lines, "candump did not show the end probe"
    log = tmp_path / "candump.log"
    log.write_text("".join(f"{line}\n" for line in lines[:-1]))
    dumped = list(can.CanutilsLogReader(log))

    # candump saw exactly our frames, in order, byte for byte.
    assert [(m.arbitration_id, bytes(m.data)) for m in dumped] == [
        (m.arbitration_id, bytes(m.data)) for m in sent.messages
    ]
    assert all(m.channel == CHANNEL and not m.is_extended_id for m in dumped)
    cycle_names = ["SYNC", *(f"WHEEL_CMD_{w}" for w in ("LF", "LM", "LR", "RF", "RM", "RR"))]
    cycle_names += ["STEER_CMD_LF", "STEER_CMD_RF"]
    names = [DB.get_message_by_frame_id(m.arbitration_id).name for m in dumped]
    assert names == ["NMT", *cycle_names, *cycle_names]

    # Decoded from the DBC alone, the frames say what we commanded, CRC included.
    decoded = [DB.decode_message(m.arbitration_id, m.data, decode_choices=False) for m in dumped]
    for name, message, values in zip(names, dumped, decoded, strict=True):
        others = {k: v for k, v in values.items() if k != "crc"}
        assert bytes(message.data) == reference_payload(name, others), name
    assert (decoded[0]["command"], decoded[0]["node_id"]) == (16, 0)  # ENABLE_DRIVES, all
    assert [decoded[1]["counter"], decoded[10]["counter"]] == [0, 1]  # SYNC k = 0, 1
    for first, second in ((decoded[2:10], decoded[11:19]),):
        for a, b in zip(first, second, strict=True):
            assert b["counter"] == (a["counter"] + 1) % 16  # rolling counter per id
    for values, velocity in zip(decoded[2:8], velocities, strict=True):
        assert (values["mode"], values["velocity_target"]) == (1, pytest.approx(velocity))
    for values, angle in zip(decoded[8:10], angles, strict=True):
        assert (values["mode"], values["angle_target"]) == (1, pytest.approx(angle))
