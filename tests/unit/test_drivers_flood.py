"""Bad input on a real python-can bus: every junk frame is rejected and counted by reason,
nothing escapes the receive path, and every valid frame is still used.

The valid traffic comes from the fake nodes of ``vcan_sim.harness.responder`` (they answer
SYNC per the DBC through the codec: a fake that honours the contract), sent over a real
``virtual`` bus with 10,000 junk frames mixed in.
"""

from __future__ import annotations

import random
import uuid
from collections import Counter

import can

from drivers.bus_config import BusConfig, open_bus
from drivers.codec import Codec, RejectReason
from drivers.protocol import ALL_NODES
from drivers.rover_bus import RoverBus
from vcan_sim.harness.responder import Responder, ResponderSpec

CODEC = Codec.load()
NODE_MESSAGES = [m for m in CODEC.messages if m.sender != "PILOT"]
KNOWN_IDS = {m.frame_id for m in CODEC.messages}


def junk(rng: random.Random, reason: RejectReason) -> can.Message:
    """One frame the pilot must reject for ``reason`` (ids of node frames only)."""
    info = rng.choice(NODE_MESSAGES)
    if reason is RejectReason.UNKNOWN_ID:
        frame_id = rng.choice([i for i in range(0x800) if i not in KNOWN_IDS])
        data = rng.randbytes(rng.randrange(9))
        return can.Message(arbitration_id=frame_id, data=data, is_extended_id=False)
    if reason is RejectReason.WRONG_LENGTH:
        length = rng.choice([n for n in range(9) if n != info.length])
        return can.Message(
            arbitration_id=info.frame_id, data=rng.randbytes(length), is_extended_id=False
        )
    if reason is RejectReason.UNSUPPORTED_FRAME:
        return can.Message(arbitration_id=info.frame_id, data=bytes(8), is_extended_id=True)
    if reason is RejectReason.OUT_OF_RANGE:
        values = {"roll": rng.choice([-3.2, 3.2]), "pitch": 0.0, "temperature": 0.0}
        values["accel_valid"] = 1
        return CODEC.encode("IMU_TILT", values, sequence=rng.randrange(256), check_ranges=False)
    assert reason is RejectReason.BAD_CRC
    values = {s.name: max(s.minimum, min(s.maximum, 0)) for s in info.signals}
    good = CODEC.encode(info.name, values, sequence=rng.randrange(256))
    return CODEC.corrupted(good, bit_index=rng.randrange(8, 64))


def test_a_flood_of_junk_is_rejected_counted_and_valid_traffic_survives() -> None:
    rng = random.Random(20240601)
    channel = f"flood-{uuid.uuid4().hex[:8]}"
    pilot_bus = open_bus(BusConfig("virtual", channel))
    node_bus = open_bus(BusConfig("virtual", channel))
    nodes = Responder(ResponderSpec(start_operational=True), CODEC)
    rover = RoverBus(pilot_bus, codec=CODEC)
    rover.configure()
    kinds = [
        RejectReason.UNKNOWN_ID,
        RejectReason.WRONG_LENGTH,
        RejectReason.BAD_CRC,
        RejectReason.OUT_OF_RANGE,
        RejectReason.UNSUPPORTED_FRAME,
    ]
    sent_junk: Counter[RejectReason] = Counter()
    valid_sent = 0
    cycles = 250
    try:
        for _ in range(cycles):
            k = rover.send_sync()
            answers = nodes.handle(CODEC.encode("SYNC", {}, sequence=k))
            frames: list[can.Message] = []
            for answer in answers:
                frames.append(answer)
                if rng.random() < 0.1:  # the same frame again: a repeated counter / echo
                    frames.append(answer)
                    sent_junk[RejectReason.REPEATED_COUNTER] += 1
            for _ in range(40):
                reason = rng.choice(kinds)
                sent_junk[reason] += 1
                frames.insert(rng.randrange(len(frames) + 1), junk(rng, reason))
            valid_sent += len(answers)
            for frame in frames:
                node_bus.send(frame)
            samples = rover.collect(k, timeout_s=2.0)
            assert all(w.valid for w in samples.wheels), k
            assert all(s.valid for s in samples.steers), k
            assert samples.imu is not None
            assert samples.imu.valid
        rover.poll(timeout_s=0.2)  # what follows the last cycle's answers
    finally:
        node_bus.shutdown()
        pilot_bus.shutdown()

    stats = rover.statistics()
    assert sum(sent_junk.values()) >= 10_000
    assert {r: stats.rejected_by_reason.get(r.value, 0) for r in RejectReason} == {
        r: sent_junk.get(r, 0) for r in RejectReason
    }
    assert stats.accepted == valid_sent
    assert stats.rx_frames == valid_sent + sum(sent_junk.values())
    for node in ALL_NODES:
        counters = rover.node_counters[node]
        assert counters.answered_cycles == cycles, node
        assert counters.missing_answers == 0, node
        assert counters.late_answers == 0, node
    # The data went through too: the IMU values and the heartbeats.
    assert samples.imu is not None
    assert samples.imu.rate_z_rad_s == nodes.spec.imu_rate_rad_s[2]
    assert all(rover.nmt_master.nodes[n].heartbeats == cycles // 10 for n in ALL_NODES)


def test_collect_is_bounded_by_its_timeout_under_a_flood() -> None:
    """Answers that never come and junk that never stops: the cycle still ends on time."""
    channel = f"bounded-{uuid.uuid4().hex[:8]}"
    pilot_bus = open_bus(BusConfig("virtual", channel))
    node_bus = open_bus(BusConfig("virtual", channel))
    rng = random.Random(3)
    try:
        rover = RoverBus(pilot_bus, codec=CODEC)
        rover.configure()
        flood = [junk(rng, RejectReason.UNKNOWN_ID) for _ in range(5_000)]
        for msg in flood:
            node_bus.send(msg)
        k = rover.send_sync()
        samples = rover.collect(k, timeout_s=0.005)
        handled_in_cycle = rover.statistics().rx_frames
        assert not any(w.valid for w in samples.wheels)
        assert 0 < handled_in_cycle < len(flood)  # it stopped at the deadline
        drained = 0
        while (handled := rover.poll(timeout_s=0.5)) > 0:
            drained += handled
    finally:
        node_bus.shutdown()
        pilot_bus.shutdown()
    assert handled_in_cycle + drained == len(flood)
    assert rover.statistics().rejected_by_reason == {"unknown_id": len(flood)}
