"""The stereo frame's Zenoh payload (gateway/stereo_wire.py, docs/stereo-wire.md): exact
round trips, and every malformed payload rejected with StereoWireError and nothing else."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gateway.stereo_wire import (
    HEADER_SIZE,
    MAGIC,
    StereoWireError,
    decode,
    encode,
    stereo_key,
)
from pilot.stereo_frame import CameraIntrinsics, CameraPose, StereoFrame


def make_frame(width: int = 320, height: int = 240, *, seed: int = 0) -> StereoFrame:
    rng = np.random.default_rng(seed)
    return StereoFrame(
        cycle=123_456,
        stamp_s=2469.12,
        left=rng.integers(0, 256, size=(height, width), dtype=np.uint8),
        right=rng.integers(0, 256, size=(height, width), dtype=np.uint8),
        intrinsics=CameraIntrinsics(
            fx_px=207.8,
            fy_px=207.8,
            cx_px=(width - 1) / 2,
            cy_px=(height - 1) / 2,
            width_px=width,
            height_px=height,
        ),
        baseline_m=0.07,
        camera_pose=CameraPose(
            x_m=0.25, y_m=0.035, z_m=0.29, roll_rad=0.0, pitch_rad=math.radians(40), yaw_rad=0.0
        ),
    )


def assert_same(a: StereoFrame, b: StereoFrame) -> None:
    assert (a.cycle, a.stamp_s, a.intrinsics, a.baseline_m, a.camera_pose) == (
        b.cycle,
        b.stamp_s,
        b.intrinsics,
        b.baseline_m,
        b.camera_pose,
    )
    np.testing.assert_array_equal(a.left, b.left)
    np.testing.assert_array_equal(a.right, b.right)


def test_round_trip_is_exact() -> None:
    frame = make_frame()
    payload = encode(frame)
    assert len(payload) == HEADER_SIZE + 2 * 320 * 240
    assert payload[:4] == MAGIC
    back = decode(payload)
    assert_same(frame, back)
    assert back.left.flags.writeable
    assert back.left.dtype == np.uint8


def test_decode_accepts_bytearray_and_memoryview() -> None:
    frame = make_frame(16, 8)
    payload = encode(frame)
    assert_same(frame, decode(bytearray(payload)))
    assert_same(frame, decode(memoryview(payload)))


def test_decoded_images_do_not_alias_the_payload() -> None:
    payload = bytearray(encode(make_frame(4, 3)))
    frame = decode(payload)
    before = frame.left.copy()
    payload[HEADER_SIZE] ^= 0xFF
    np.testing.assert_array_equal(frame.left, before)


@settings(max_examples=60, deadline=None)
@given(
    width=st.integers(1, 64),
    height=st.integers(1, 48),
    cycle=st.integers(0, 2**64 - 1),
    stamp=st.floats(-1e9, 1e9, allow_nan=False),
    seed=st.integers(0, 2**16),
)
def test_round_trip_any_size_and_header(
    width: int, height: int, cycle: int, stamp: float, seed: int
) -> None:
    base = make_frame(width, height, seed=seed)
    frame = StereoFrame(
        cycle=cycle,
        stamp_s=stamp,
        left=base.left,
        right=base.right,
        intrinsics=base.intrinsics,
        baseline_m=base.baseline_m,
        camera_pose=base.camera_pose,
    )
    assert_same(frame, decode(encode(frame)))


def test_key_is_under_the_rover() -> None:
    assert stereo_key("rocky7") == "rover/rocky7/stereo"
    with pytest.raises(ValueError, match="cannot be used"):
        stereo_key("a/b")


# -------------------------------------------------------------------- malformed payloads

GOOD = encode(make_frame(8, 4))


def patched(offset: int, fmt: str, value: object) -> bytes:
    data = bytearray(GOOD)
    struct.pack_into(fmt, data, offset, value)
    return bytes(data)


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"", "truncated"),
        (GOOD[:5], "truncated"),
        (b"XXXX" + GOOD[4:], "wrong magic"),
        (patched(4, "<H", 2), "unsupported version 2"),
        (patched(6, "<H", 64), "header size 64"),
        (GOOD[: HEADER_SIZE - 1], "truncated header"),
        (GOOD[:HEADER_SIZE], "truncated"),
        (GOOD[:-1], "truncated"),
        (GOOD + b"\x00", "1 trailing bytes"),
        (patched(24, "<H", 0), "image size 0"),
        (patched(26, "<H", 5000), "outside 1..4096"),
        (patched(28, "<I", 33), "disagrees"),
        (patched(24, "<H", 9), "disagrees"),
        (patched(32, "<d", float("nan")), "finite"),
        (patched(16, "<d", float("inf")), "finite"),
        (patched(40, "<d", 0.0), "focal lengths"),
        (patched(64, "<d", -0.07), "baseline"),
        (patched(120, "<B", 1), "reserved"),
    ],
)
def test_malformed_payload_is_rejected(payload: bytes, reason: str) -> None:
    with pytest.raises(StereoWireError, match=reason):
        decode(payload)


def test_non_bytes_payload_is_rejected() -> None:
    with pytest.raises(StereoWireError, match="must be bytes"):
        decode("MSTF" * 40)  # type: ignore[arg-type]  # the point: a wrong type


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400), st.booleans())
def test_random_bytes_raise_stereo_wire_error(data: bytes, valid_prefix: bool) -> None:
    """Garbage, or garbage behind a valid magic/version/header-size prefix (so the
    decoder reaches its deeper checks), is rejected with the typed error only."""
    payload = (GOOD[:8] + data) if valid_prefix else data
    with pytest.raises(StereoWireError):
        decode(payload)


@settings(max_examples=300, deadline=None)
@given(st.integers(0, len(GOOD) * 8 - 1))
def test_a_flipped_bit_is_rejected_or_decodes_to_a_valid_frame(bit: int) -> None:
    data = bytearray(GOOD)
    data[bit // 8] ^= 1 << (bit % 8)
    try:
        frame = decode(bytes(data))
    except StereoWireError:
        return
    # A flip in pixels or in a still-valid number decodes; the frame is then well formed.
    assert frame.left.shape == (frame.intrinsics.height_px, frame.intrinsics.width_px)
    assert frame.baseline_m > 0
    assert frame.intrinsics.fx_px > 0


# ------------------------------------------------------------------------- encode checks


def test_encode_rejects_images_that_disagree_with_the_intrinsics() -> None:
    frame = make_frame(8, 4)
    wrong = StereoFrame(
        cycle=1,
        stamp_s=0.0,
        left=frame.left,
        right=np.zeros((4, 9), dtype=np.uint8),
        intrinsics=frame.intrinsics,
        baseline_m=0.07,
        camera_pose=frame.camera_pose,
    )
    with pytest.raises(StereoWireError, match="right image is 9 × 4"):
        encode(wrong)


def test_encode_rejects_non_grey_images_and_bad_numbers() -> None:
    frame = make_frame(8, 4)
    colour = StereoFrame(
        cycle=1,
        stamp_s=0.0,
        left=np.zeros((4, 8, 3), dtype=np.uint8),
        right=frame.right,
        intrinsics=frame.intrinsics,
        baseline_m=0.07,
        camera_pose=frame.camera_pose,
    )
    with pytest.raises(StereoWireError, match="2-D uint8"):
        encode(colour)
    negative = StereoFrame(
        cycle=-1,
        stamp_s=0.0,
        left=frame.left,
        right=frame.right,
        intrinsics=frame.intrinsics,
        baseline_m=0.07,
        camera_pose=frame.camera_pose,
    )
    with pytest.raises(StereoWireError, match="64-bit"):
        encode(negative)
