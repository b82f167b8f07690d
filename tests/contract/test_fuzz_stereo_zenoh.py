"""Fuzzing the stereo path end to end: malformed payloads over real Zenoh sessions.

Two ``ZenohLink`` peers on ``tcp/127.0.0.1`` (multicast scouting off): the plant side
publishes on ``rover/rocky7/stereo`` with ``publish_bytes``; the pilot side subscribes
the runtime's wall-mode ``Perception`` (stereo worker thread, real ``ElevationMapper``),
exactly as ``morca pilot`` does. The payloads are the mutated headers, truncations,
extensions and huge declared sizes of ``tests/unit/test_fuzz_stereo``, and valid frames
between them. Each payload is waited for (on the worker's counters) before the next is
sent, because the worker keeps only the newest frame by design.

Properties: every malformed payload is one counted failure with its reason kept, every
valid frame becomes an elevation map of that frame's cycle, and the worker keeps going.
Example counts: ``tests/support/fuzz_profiles.py``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gateway.config import ZenohSection
from gateway.perception import Perception
from gateway.zenoh_link import ZenohLink
from pilot.elevation.mapper import ElevationMapper
from tests.support.fuzz_profiles import fuzz
from tests.support.stereo_payloads import mutated_payloads, spec_valid, valid_payload
from tests.support.waiting import HANG_GUARD_S, holds_within, wait_until
from vcan_sim.harness.rig import free_tcp_port


@contextmanager
def stereo_link() -> Iterator[tuple[ZenohLink, Perception]]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    pilot = ZenohLink.open(ZenohSection(listen=(endpoint,)), "rocky7")
    plant = ZenohLink.open(ZenohSection(listen=(), connect=(endpoint,)), "rocky7")
    perception = Perception(
        ElevationMapper(), lockstep=False, latency_cycles=0, stereo_period_s=0.0, dt_s=0.02
    )
    try:
        pilot.subscribe("stereo", perception.submit)
        perception.start()
        yield plant, perception
    finally:
        perception.stop()
        plant.close()
        pilot.close()


def handled(perception: Perception) -> int:
    worker = perception.worker
    return worker.processed + worker.failures


# Wire-valid but absurd calibrations (fx = 5e-324, poses of 1e308 m) overflow float32 in
# the mapper's ray maths on the worker thread; numpy warns and the map comes out empty.
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_malformed_stereo_payloads_over_zenoh_are_counted_and_frames_still_mapped() -> None:
    with stereo_link() as (plant, perception):
        worker = perception.worker
        # Discovery takes a moment: publish a first frame until the pilot has it.
        deadline = time.monotonic() + HANG_GUARD_S
        while not holds_within(lambda: worker.received > 0, 0.05):
            assert time.monotonic() < deadline, "no stereo frame arrived over zenoh"
            plant.publish_bytes("stereo", valid_payload(0, seed=0))
        wait_until(lambda: worker.superseded + handled(perception) == worker.received)
        perception.worker.take_results()
        superseded = worker.superseded

        payloads = st.one_of(
            mutated_payloads(),
            st.binary(max_size=512),
            st.integers(1, 2**32).map(lambda cycle: valid_payload(cycle, seed=cycle)),
        )

        def wait_received(count: int) -> None:
            wait_until(lambda: worker.received == count)
            wait_until(lambda: handled(perception) == count + superseded)

        @fuzz(80, io=True)
        @given(st.lists(payloads, min_size=1, max_size=6))
        def exchange(batch: list[bytes]) -> None:
            for payload in batch:
                received, failures = worker.received, worker.failures
                plant.publish_bytes("stereo", payload)
                wait_received(received + 1)
                results = perception.worker.take_results()
                if spec_valid(payload):
                    assert worker.failures == failures
                    assert [m.cycle for m in results] == [int.from_bytes(payload[8:16], "little")]
                else:
                    assert worker.failures == failures + 1
                    assert worker.last_error.startswith("StereoWireError: ")
                    assert results == []

        exchange()
        assert worker.superseded == superseded  # one at a time: none was dropped
        assert handled(perception) + worker.superseded == worker.received
