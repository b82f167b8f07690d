"""The bench tools of the CiA 402 profile (``docs/drives.md``): ``morca drive`` checks a
drive with the pilot's own set-up, ``morca bus --drives cia402`` describes the CANopen
frames; here against the plant's emulated drives on a ``virtual`` bus."""

from __future__ import annotations

import io
import uuid
from collections.abc import Iterator

import can
import pytest

from drivers.bus_cli import cia402_ids, monitor
from drivers.cia402.drive_check import check
from drivers.codec import Codec
from vcan_sim.plant.kinematic_rover import PlantThread


@pytest.fixture
def buses() -> Iterator[tuple[can.BusABC, PlantThread, str]]:
    channel = f"bench-tools-{uuid.uuid4().hex[:8]}"
    pilot = can.Bus(interface="virtual", channel=channel)
    node_bus = can.Bus(interface="virtual", channel=channel)
    nodes = PlantThread(node_bus, "cia402")
    try:
        yield pilot, nodes, channel
    finally:
        nodes.stop()
        node_bus.shutdown()
        pilot.shutdown()


def test_morca_drive_checks_a_wheel_drive_and_spins_it(
    buses: tuple[can.BusABC, PlantThread, str],
) -> None:
    pilot, nodes, channel = buses
    lines: list[str] = []
    sniffer = can.Bus(interface="virtual", channel=channel)
    try:
        code = check(
            pilot, node_id=1, kind="wheel", eds=None, cycles=60, target=1.0, out=lines.append
        )
        out = io.StringIO()
        monitor(sniffer, codec=Codec.load(), out=out, count=400, canopen_ids=cia402_ids())
    finally:
        sniffer.shutdown()
    text = "\n".join(lines)
    assert code == 0, text
    assert "device type 0x00020192 (profile 402)" in text
    assert "configured in" in text
    assert "OPERATION ENABLED" in lines[-1]
    assert "velocity +1.0" in lines[-1] or "velocity +0.9" in lines[-1], lines[-1]
    assert nodes.rover.wheel_angle_rad[0] > 0.3  # the plant's wheel turned
    seen = out.getvalue()
    assert "NMT START to node 1" in seen
    assert "SDO request node 1: download 0x1016:01" in seen
    assert "HEARTBEAT node 1: OPERATIONAL" in seen or "HEARTBEAT node 1: STOPPED" in seen


def test_morca_drive_names_the_object_that_failed(
    buses: tuple[can.BusABC, PlantThread, str],
) -> None:
    pilot, _, _ = buses
    lines: list[str] = []
    code = check(pilot, node_id=7, kind="wheel", eds=None, cycles=5, target=None, out=lines.append)
    assert code == 1
    assert lines[-1].startswith("FAILED: node 7 (node 7): object 0x6502 (supported drive modes)")
