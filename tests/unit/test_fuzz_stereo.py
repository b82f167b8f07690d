"""Fuzzing the stereo frame parser (``gateway.stereo_wire.decode``) and what it feeds.

Inputs: valid payloads with header fields set to any value of their type (magic,
version, header size, cycle, sizes up to 65535 × 65535 and image sizes up to 2^32 - 1,
any float64 bit pattern for stamp, intrinsics, baseline and pose, reserved bytes), then
truncated, extended, or resized to what the header declares; random bytes behind a valid
prefix; byte buffers of other kinds (memoryviews of other formats, non-contiguous ones,
arrays, text).

The oracle is the layout of ``docs/stereo-wire.md``, re-read here with its own field
table: a payload is valid exactly when every rule holds, and then ``decode`` must give
the frame that ``encode`` turns back into the same bytes; otherwise ``StereoWireError``
with a message, and nothing else. Accepted frames then go through the real
``ElevationMapper`` (only ``ValueError`` may come out), and through the runtime's
lockstep ``Perception`` mixed with junk (every junk payload is rejected with an event,
every valid frame used). Example counts: ``tests/support/fuzz_profiles.py``.
"""

from __future__ import annotations

import array
import re
import warnings
from typing import Any

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from gateway.perception import Perception
from gateway.stereo_wire import StereoWireError, decode, encode
from pilot.elevation.mapper import ElevationMap, ElevationMapper
from pilot.stereo_frame import CameraIntrinsics, CameraPose, StereoFrame
from pilot.types import Event
from tests.support.fuzz_profiles import fuzz
from tests.support.stereo_payloads import frames, mutated_payloads, spec_valid, valid_payload

# -- the documented layout, independently of the module -----------------------------------


# -- strategies -------------------------------------------------------------------------


def check_decoded(payload: bytes) -> StereoFrame | None:
    """``decode`` does what the layout says; the frame when it is one."""
    try:
        frame = decode(payload)
    except StereoWireError as error:
        reason = str(error)
        event("rejected: " + " ".join(re.sub(r"[\d.]+", "N", reason).split()[:2]))
        if spec_valid(payload):
            raise AssertionError(f"valid payload rejected: {reason}") from error
        return None
    event("accepted")
    assert spec_valid(payload), "invalid payload accepted"
    assert encode(frame) == payload, "an accepted payload is exactly what encode makes"
    intr = frame.intrinsics
    assert frame.left.shape == frame.right.shape == (intr.height_px, intr.width_px)
    assert frame.left.flags.writeable
    return frame


# -- decode -------------------------------------------------------------------------------


@fuzz(1000)
@given(mutated_payloads())
def test_a_mutated_header_is_rejected_or_decodes_exactly_as_the_layout_says(
    payload: bytes,
) -> None:
    check_decoded(payload)


@fuzz(300)
@given(frames())
def test_any_valid_frame_round_trips(frame: StereoFrame) -> None:
    payload = encode(frame)
    decoded = check_decoded(payload)
    assert decoded is not None
    assert decoded.cycle == frame.cycle
    assert decoded.intrinsics == frame.intrinsics
    assert decoded.camera_pose == frame.camera_pose
    np.testing.assert_array_equal(decoded.left, frame.left)
    np.testing.assert_array_equal(decoded.right, frame.right)


@fuzz(500)
@given(st.binary(max_size=300), st.integers(0, 128))
def test_random_bytes_behind_any_valid_prefix(junk: bytes, prefix_len: int) -> None:
    valid = encode(
        StereoFrame(
            1,
            0.0,
            np.zeros((2, 2), np.uint8),
            np.zeros((2, 2), np.uint8),
            CameraIntrinsics(100.0, 100.0, 0.5, 0.5, 2, 2),
            0.07,
            CameraPose(0, 0, 0, 0, 0, 0),
        )
    )
    check_decoded(valid[:prefix_len] + junk)


@fuzz(200)
@given(frames(max_side=6), st.sampled_from(["bytearray", "memoryview", "array_H", "strided"]))
def test_byte_buffers_of_other_kinds(frame: StereoFrame, kind: str) -> None:
    """A contiguous buffer of any item format decodes like its bytes; a strided one
    is refused with the typed error."""
    payload = encode(frame)
    buffer: Any
    if kind == "bytearray":
        buffer = bytearray(payload)
    elif kind == "memoryview":
        buffer = memoryview(payload)
    elif kind == "array_H":
        if len(payload) % 2:
            return
        buffer = memoryview(array.array("H", payload))
    else:
        with pytest.raises(StereoWireError, match="contiguous"):
            decode(memoryview(payload + payload)[::2])
        return
    decoded = decode(buffer)
    assert encode(decoded) == payload


@fuzz(50)
@given(st.one_of(st.text(max_size=10), st.integers(), st.none(), st.lists(st.integers(0, 255))))
def test_what_is_not_a_byte_buffer_is_a_stereo_wire_error(value: Any) -> None:
    with pytest.raises(StereoWireError, match="must be bytes"):
        decode(value)


# -- what the parser feeds ------------------------------------------------------------------


def mapped(mapper: ElevationMapper, frame: StereoFrame) -> ElevationMap | None:
    """``mapper.process``, which may only refuse with ValueError. Absurd but finite
    calibrations (fx 1e308) overflow float32 inside; numpy warns, which is expected."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            result = mapper.process(frame)
        except ValueError as error:
            event(f"mapper refused: {' '.join(str(error).split()[3:5])}")
            return None
    event("mapped")
    return result


MAPPER = ElevationMapper()


@fuzz(150)
@given(frames(max_side=48))
def test_an_accepted_frame_never_breaks_the_elevation_mapper(frame: StereoFrame) -> None:
    result = mapped(MAPPER, decode(encode(frame)))
    if result is None:
        return
    assert result.cycle == frame.cycle
    assert 0.0 <= result.valid_disparity_fraction <= 1.0
    assert result.occupied.shape == result.counts.shape == (3, 3)
    assert result.nearest_obstacle_m is None or result.nearest_obstacle_m >= 0.0


_junk_payloads = st.one_of(
    mutated_payloads().filter(lambda p: not spec_valid(p)),
    st.binary(),
    # well formed, but from a SYNC the pilot has not sent: no correct plant sends it
    st.integers(10, 2**64 - 1).map(lambda cycle: valid_payload(cycle, seed=cycle % 7)),
)


@fuzz(60, io=True)
@given(st.lists(st.lists(_junk_payloads, max_size=4), min_size=1, max_size=5))
def test_lockstep_perception_rejects_the_junk_and_uses_every_frame(
    junk_per_cycle: list[list[bytes]],
) -> None:
    """The runtime's lockstep path: the plant's frame of each cycle arrives among junk
    (malformed payloads, and frames tagged with a SYNC not sent yet); each junk payload
    is one ``perception.frame_rejected`` event and the counter, each cycle still gets
    its own frame's map, and nothing escapes ``for_cycle``."""
    perception = Perception(
        ElevationMapper(),
        lockstep=True,
        latency_cycles=0,
        stereo_period_s=0.02,
        dt_s=0.02,
        frame_timeout_s=2.0,
    )
    try:
        for cycle, junk in enumerate(junk_per_cycle):
            for payload in junk:
                perception.submit(payload)
            perception.submit(valid_payload(cycle, seed=cycle))
            events: list[Event] = []
            result = perception.for_cycle(cycle, events, now_s=cycle * 0.02)
            assert result is not None, events
            assert result.cycle == cycle
            assert [e.kind for e in events] == ["perception.frame_rejected"] * len(junk)
            assert all(e.message for e in events)
    finally:
        perception.stop()  # its mapping thread
    assert perception.rejected == sum(len(j) for j in junk_per_cycle)
    assert perception.missing == 0
