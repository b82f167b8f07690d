"""``morca bus``: watches a real ``virtual`` bus, decodes, counts rejections, records."""

from __future__ import annotations

import argparse
import errno
import io
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import pytest

import dbc
from drivers.bus_cli import configure, monitor
from drivers.bus_config import BusConfig, _hint, open_bus
from drivers.codec import Codec

CODEC = Codec.load()
MORCA = Path(sys.executable).with_name("morca")
CANTOOLS = Path(sys.executable).with_name("cantools")


def heartbeat(counter: int) -> can.Message:
    return CODEC.encode("HEARTBEAT_SD_LF", {"nmt_state": 5, "drive_enabled": 1}, sequence=counter)


def test_monitor_decodes_rejects_and_summarises(tmp_path: Path) -> None:
    channel = f"monitor-{uuid.uuid4().hex[:8]}"
    watched, sender = (
        open_bus(BusConfig("virtual", channel)),
        open_bus(BusConfig("virtual", channel)),
    )
    try:
        sender.send(heartbeat(1))
        sender.send(heartbeat(1))  # a repeat
        sender.send(can.Message(arbitration_id=0x555, data=b"\x00", is_extended_id=False))
        sender.send(CODEC.encode("SYNC", {}, sequence=7))
        out = io.StringIO()
        stats = monitor(watched, codec=CODEC, out=out, count=4, record=tmp_path / "bus.log")
    finally:
        watched.shutdown()
        sender.shutdown()
    lines = out.getvalue().splitlines()
    assert "HEARTBEAT_SD_LF SD_LF seq=1 nmt_state=5 drive_enabled=1" in lines[0]
    assert "REJECTED repeated_counter HEARTBEAT_SD_LF" in lines[1]
    assert "REJECTED unknown_id: id 0x555" in lines[2]
    assert lines[3].endswith("0x080 SYNC seq=7")
    assert lines[4].startswith("frames: 4 received, 2 accepted, 2 rejected")
    assert "  rejected repeated_counter: 1" in lines
    assert "  0x707 HEARTBEAT_SD_LF: 2" in lines
    assert stats.accepted == 2
    recorded = (tmp_path / "bus.log").read_text().splitlines()
    assert len(recorded) == 4
    assert recorded[3].split()[2] == "080#07"


def test_the_subcommand_runs_until_its_count(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    parser = argparse.ArgumentParser()
    channel = f"cmd-{uuid.uuid4().hex[:8]}"
    run = configure(parser)
    args = parser.parse_args(
        ["--bus", f"virtual:{channel}", "--count", "3", "--record", str(tmp_path / "r.log")]
    )
    result: list[int] = []
    worker = threading.Thread(target=lambda: result.append(run(args)), name="morca-bus")
    sender = open_bus(BusConfig("virtual", channel))
    try:
        worker.start()
        counter = 0
        deadline = time.monotonic() + 30
        while worker.is_alive() and time.monotonic() < deadline:
            sender.send(heartbeat(counter % 16))  # until the monitor has seen three
            counter += 1
            worker.join(timeout=0.01)
    finally:
        sender.shutdown()
        worker.join(timeout=10)
    assert result == [0]
    output = capsys.readouterr().out
    assert output.count("HEARTBEAT_SD_LF SD_LF") == 3
    assert "frames: 3 received, 3 accepted, 0 rejected" in output
    with (tmp_path / "r.log").open() as log:
        decoded = subprocess.run(
            [str(CANTOOLS), "decode", str(dbc.rocky7_path())],
            stdin=log,
            capture_output=True,
            text=True,
            check=True,
            timeout=60,
        )
    assert decoded.stdout.count("HEARTBEAT_SD_LF(") == 3


def test_the_morca_command_has_the_subcommand() -> None:
    result = subprocess.run(
        [str(MORCA), "bus", "--can", "nonsense:x", "--count", "1"],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "unknown CAN interface 'nonsense'" in result.stderr


def _kernel_has_can() -> bool:
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError:
        return False
    return True


@pytest.mark.skipif(_kernel_has_can(), reason="this kernel has SocketCAN")
def test_socketcan_on_a_kernel_without_can_says_so_in_one_line() -> None:
    result = subprocess.run(
        [str(MORCA), "bus", "--can", "socketcan:can0", "--count", "1"],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert result.stderr == (
        "morca bus: cannot open CAN bus socketcan:can0: [Errno 97] Address family not "
        "supported by protocol (this kernel has no SocketCAN: load the can and can_raw "
        "modules, or use another interface, e.g. virtual:NAME; docs/vcan-vm.md)\n"
    )


def test_the_hint_names_the_missing_kernel_support_or_device() -> None:
    socketcan = BusConfig.parse("socketcan:can7")
    no_can = OSError(errno.EAFNOSUPPORT, "Address family not supported by protocol")
    assert "this kernel has no SocketCAN" in _hint(socketcan, no_can)
    no_device = OSError(errno.ENODEV, "No such device")
    assert _hint(socketcan, no_device) == " (no network device 'can7': `ip link show` lists them)"
    assert _hint(BusConfig.parse("virtual:x"), no_can) == ""
