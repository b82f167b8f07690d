"""Bus statistics and the per-id sequence check."""

from __future__ import annotations

import can
import pytest

from drivers.bus_stats import BusStats
from drivers.codec import Codec, Frame, RejectReason
from drivers.receive_path import ReceivePath
from drivers.sequence import SequenceChecker

CODEC = Codec.load()


def frame(data_bytes: int) -> can.Message:
    return can.Message(arbitration_id=0x123, data=bytes(data_bytes), is_extended_id=False)


def test_observed_load_counts_worst_case_bits_over_the_window() -> None:
    stats = BusStats(bitrate_bit_s=1_000_000, window_s=1.0)
    for i in range(100):
        stats.record_rx(frame(8), now_s=i * 0.001)
    stats.record_tx(frame(1), now_s=0.1)
    assert stats.load(now_s=0.1) == pytest.approx((100 * 135 + 65) / 1_000_000)
    # At 1.0495 s the first 50 frames (t < 0.0495 s) have left the window.
    assert stats.load(now_s=1.0495) == pytest.approx((50 * 135 + 65) / 1_000_000)
    assert stats.load(now_s=5.0) == 0.0
    snapshot = stats.snapshot(now_s=5.0)
    assert (snapshot.rx_frames, snapshot.tx_frames) == (100, 1)
    assert snapshot.rx_by_id == {0x123: 100}


def test_receive_path_counts_each_outcome() -> None:
    stats = BusStats()
    path = ReceivePath(CODEC, stats=stats, ignore_ids=[0x080])
    beat = CODEC.encode("HEARTBEAT_IMU", {"nmt_state": 5, "drive_enabled": 0}, sequence=4)
    outcomes = [
        path.process(beat, now_s=0.0),
        path.process(beat, now_s=0.0),  # the same frame again
        path.process(CODEC.encode("SYNC", {}, sequence=1), now_s=0.0),  # our own id
        path.process(frame(8), now_s=0.0),
    ]
    assert isinstance(outcomes[0], Frame)
    assert [getattr(o, "reason", None) for o in outcomes[1:]] == [
        RejectReason.REPEATED_COUNTER,
        None,
        RejectReason.UNKNOWN_ID,
    ]
    assert outcomes[2] is None
    assert (stats.accepted, stats.ignored, stats.rejected) == (1, 1, 2)
    assert stats.rejected_by_id == {0x709: 1, 0x123: 1}
    assert sum(stats.rx_by_id.values()) == 4


def test_sequence_checker_is_per_id_and_forgets_on_request() -> None:
    checker = SequenceChecker()
    assert checker.check(1, 7)
    assert checker.check(2, 7)  # another id
    assert not checker.check(1, 7)
    assert checker.check(1, 9)  # a gap is not a repeat
    checker.forget(1)
    assert checker.check(1, 9)
    checker.forget()
    assert checker.check(2, 7)
