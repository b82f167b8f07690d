"""Assembling the answers to SYNC k over a real ``virtual`` bus: missing and late answers
are counted per node, staleness grows, and the diagnostics are expected every 10th SYNC.

The answers come from the fake nodes of ``vcan_sim.harness.responder`` (they honour the
DBC); the test decides which of them reach the bus and when.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import can
import pytest

from drivers.bus_config import BusConfig, open_bus
from drivers.codec import Codec, Frame
from drivers.cycle import CycleAssembler
from drivers.protocol import NODE_IDS, SYNC_MODULUS, NmtState, diag_due
from drivers.rover_bus import RoverBus
from drivers.sync import SyncProducer
from pilot.types import NodeHealth
from vcan_sim.harness.responder import Responder, ResponderSpec

CODEC = Codec.load()


def test_diagnostics_are_due_on_every_tenth_wire_counter() -> None:
    due = [k for k in range(240, 280) if diag_due(k)]
    assert due == [240, 250, 256, 266, 276]  # the 8-bit counter restarts at 256


def test_sync_counter_is_extended_inside_and_8_bit_on_the_wire() -> None:
    sync = SyncProducer(CODEC, first_cycle=254)
    produced = [sync.next() for _ in range(4)]
    assert [k for k, _ in produced] == [254, 255, 256, 257]
    frames = [CODEC.decode(msg) for _, msg in produced]
    assert [f.sequence for f in frames if isinstance(f, Frame)] == [254, 255, 0, 1]


def complete(asm: CycleAssembler) -> bool:
    return asm.complete  # (a call: mypy would narrow the property between asserts)


def test_assembler_counts_missing_and_late_per_node() -> None:
    asm = CycleAssembler(per_sync={0x181: "WD_LF", 0x182: "WD_LM"}, diagnostics={0x281: "WD_LF"})
    asm.begin(10)  # a diagnostics cycle: three answers expected
    assert asm.offer(0x181, "WD_LF", echo=10)
    assert not complete(asm)
    assert not asm.offer(0x182, "WD_LM", echo=9)  # late: answers SYNC 9
    assert asm.finish() == frozenset({"WD_LF"})
    assert asm.counters["WD_LF"].missing_answers == 1  # its DIAG
    assert asm.counters["WD_LM"].missing_answers == 1
    assert asm.counters["WD_LM"].late_answers == 1
    assert asm.counters["WD_LM"].stale_cycles == 1
    asm.begin(11)
    asm.offer(0x181, "WD_LF", echo=11)
    asm.offer(0x182, "WD_LM", echo=11)
    assert complete(asm)
    assert asm.finish() == frozenset({"WD_LF", "WD_LM"})
    assert asm.counters["WD_LM"].stale_cycles == 0
    assert asm.counters["WD_LF"].answered_cycles == 2


@pytest.fixture
def buses() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    channel = f"cycle-{uuid.uuid4().hex[:8]}"
    pilot, nodes = open_bus(BusConfig("virtual", channel)), open_bus(BusConfig("virtual", channel))
    try:
        yield pilot, nodes
    finally:
        pilot.shutdown()
        nodes.shutdown()


def test_missing_and_late_answers_through_the_rover_bus(
    buses: tuple[can.BusABC, can.BusABC],
) -> None:
    pilot, node_bus = buses
    rover = RoverBus(pilot, codec=CODEC)
    rover.configure()
    nodes = Responder(ResponderSpec(start_operational=True), CODEC)
    held_back: list[can.Message] = []
    history = []
    for cycle in range(8):
        k = rover.send_sync()
        answers = nodes.handle(CODEC.encode("SYNC", {}, sequence=k))
        for msg in answers:
            name = CODEC.info_by_id(msg.arbitration_id).name  # type: ignore[union-attr]
            if name == "WHEEL_STATUS_RR":
                continue  # RR never answers
            if name == "STEER_STATUS_LF" and cycle % 2 == 1:
                held_back.append(msg)  # LF answers odd SYNCs one cycle late
                continue
            node_bus.send(msg)
        for msg in held_back if cycle % 2 == 0 else []:
            node_bus.send(msg)
        if cycle % 2 == 0:
            held_back.clear()
        history.append(rover.collect(k, timeout_s=0.05))

    assert [s.wheels[5].valid for s in history] == [False] * 8
    assert [s.steers[0].valid for s in history] == [True, False] * 4
    assert all(s.wheels[0].valid and s.steers[1].valid for s in history)
    counters = rover.node_counters
    assert counters["WD_RR"].missing_answers == 8
    assert counters["WD_RR"].stale_cycles == 8
    assert counters["SD_LF"].missing_answers == 4
    assert counters["SD_LF"].late_answers == 3  # the last one is still held back
    assert counters["SD_LF"].answered_cycles == 4
    assert counters["WD_LF"].missing_answers == 0
    assert [s.node_health["WD_RR"] for s in history[:4]] == [
        NodeHealth.OK, NodeHealth.OK, NodeHealth.SILENT, NodeHealth.SILENT,
    ]  # fmt: skip
    assert history[-1].node_health["SD_LF"] is NodeHealth.OK  # late but never 3 in a row
    # The held values are the last good ones, marked not valid.
    assert history[1].steers[0].angle_rad == history[0].steers[0].angle_rad
    assert "WD_RR" not in history[-1].node_late  # nothing heard: silent, not late


def test_a_node_whose_answers_all_come_after_the_deadline_is_late_not_silent(
    buses: tuple[can.BusABC, can.BusABC],
) -> None:
    """A starved simulator answers every SYNC, one cycle too late (issue 18)."""
    pilot, node_bus = buses
    rover = RoverBus(pilot, codec=CODEC)
    rover.configure()
    nodes = Responder(ResponderSpec(start_operational=True), CODEC)
    held_back: list[can.Message] = []
    history = []
    for _ in range(6):
        k = rover.send_sync()
        for msg in held_back:
            node_bus.send(msg)
        held_back = []
        for msg in nodes.handle(CODEC.encode("SYNC", {}, sequence=k)):
            name = CODEC.info_by_id(msg.arbitration_id).name  # type: ignore[union-attr]
            (held_back if name == "STEER_STATUS_RF" else []).append(msg)
            if name != "STEER_STATUS_RF":
                node_bus.send(msg)
        history.append(rover.collect(k, timeout_s=0.05))
    assert history[-1].node_health["SD_RF"] is NodeHealth.SILENT
    assert history[-1].node_late == frozenset({"SD_RF"})
    (said,) = [e for e in rover.drain_events() if e.kind == "can.node_silent"]
    assert said.message == "SD_RF is late (its answers arrive after the deadline)"
    assert said.data["late"] is True


def test_collect_refuses_a_cycle_that_was_not_just_sent(
    buses: tuple[can.BusABC, can.BusABC],
) -> None:
    rover = RoverBus(buses[0], codec=CODEC)
    rover.configure()
    k = rover.send_sync()
    with pytest.raises(ValueError, match="last SYNC sent is 0"):
        rover.collect(k + 1, timeout_s=0.0)


def test_answers_wrap_with_the_8_bit_echo(buses: tuple[can.BusABC, can.BusABC]) -> None:
    pilot, node_bus = buses
    rover = RoverBus(pilot, codec=CODEC)
    rover.sync = SyncProducer(CODEC, first_cycle=250)
    rover.configure()
    nodes = Responder(ResponderSpec(start_operational=True), CODEC)
    for _ in range(12):  # 250..261: echoes 250..255, 0..5
        k = rover.send_sync()
        for msg in nodes.handle(CODEC.encode("SYNC", {}, sequence=k % SYNC_MODULUS)):
            node_bus.send(msg)
        samples = rover.collect(k, timeout_s=1.0)
        assert samples.cycle == k
        assert all(w.valid for w in samples.wheels)
    assert rover.node_counters["WD_LF"].missing_answers == 0
    assert rover.statistics().rejected == 0


def test_a_node_that_reboots_is_faulty_and_restarted_with_its_drives_off(
    buses: tuple[can.BusABC, can.BusABC],
) -> None:
    """WD_RM reboots mid-run (PRE_OPERATIONAL, power stage off): the bus reports it
    faulty and sends it NMT START, after which it is OPERATIONAL again with drives off."""
    pilot, node_bus = buses
    rover = RoverBus(pilot, codec=CODEC)
    rover.configure()
    nodes = Responder(ResponderSpec(heartbeat_every_syncs=5), CODEC)
    starts: list[int] = []

    def pump() -> None:
        """Hand every frame the rover sent to the nodes, and their answers back."""
        while (msg := node_bus.recv(timeout=0.0)) is not None:
            frame = CODEC.decode(msg)
            if isinstance(frame, Frame) and frame.name == "NMT":
                starts.append(int(frame.signals["node_id"]))
            for answer in nodes.handle(msg):
                node_bus.send(answer)

    def cycle() -> list[str]:
        k = rover.send_sync()
        pump()
        samples = rover.collect(k, timeout_s=0.05)
        pump()
        return sorted(samples.node_faults)

    rover.start_nodes()
    rover.activate()
    pump()
    assert [cycle() for _ in range(10)][-1] == []
    assert nodes.nodes["WD_RM"].drive_enabled
    starts.clear()
    nodes.nodes["WD_RM"].nmt_state = NmtState.PRE_OPERATIONAL  # it rebooted
    nodes.nodes["WD_RM"].drive_enabled = False
    faults = [cycle() for _ in range(10)]
    assert ["WD_RM"] in faults
    assert faults[-1] == []
    assert starts == [NODE_IDS["WD_RM"]]  # START to that node only, once
    assert nodes.nodes["WD_RM"].nmt_state is NmtState.OPERATIONAL
    assert not nodes.nodes["WD_RM"].drive_enabled  # only a re-arm energises it
