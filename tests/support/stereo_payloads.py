"""Stereo wire payloads for the fuzz tests: the layout as the spec says, mutated payloads
and valid ones."""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np
from hypothesis import strategies as st

from gateway.stereo_wire import MAX_SIDE_PX, encode
from pilot.stereo_frame import CameraIntrinsics, CameraPose, StereoFrame


@dataclass(frozen=True)
class Field:
    name: str
    offset: int
    fmt: str


LAYOUT = (
    Field("magic", 0, "4s"),
    Field("version", 4, "H"),
    Field("header_size", 6, "H"),
    Field("cycle", 8, "Q"),
    Field("stamp_s", 16, "d"),
    Field("width_px", 24, "H"),
    Field("height_px", 26, "H"),
    Field("image_bytes", 28, "I"),
    Field("fx_px", 32, "d"),
    Field("fy_px", 40, "d"),
    Field("cx_px", 48, "d"),
    Field("cy_px", 56, "d"),
    Field("baseline_m", 64, "d"),
    Field("x_m", 72, "d"),
    Field("y_m", 80, "d"),
    Field("z_m", 88, "d"),
    Field("roll_rad", 96, "d"),
    Field("pitch_rad", 104, "d"),
    Field("yaw_rad", 112, "d"),
    Field("reserved", 120, "8s"),
)

HEADER = 128

FLOATS = [f.name for f in LAYOUT if f.fmt == "d"]


def header_fields(payload: bytes) -> dict[str, Any]:
    return {f.name: struct.unpack_from("<" + f.fmt, payload, f.offset)[0] for f in LAYOUT}


def spec_valid(payload: bytes) -> bool:
    """Whether ``docs/stereo-wire.md`` version 1 says ``payload`` is a frame."""
    if len(payload) < HEADER:
        return False
    h = header_fields(payload)
    width, height = h["width_px"], h["height_px"]
    return (
        h["magic"] == b"MSTF"
        and h["version"] == 1
        and h["header_size"] == HEADER
        and h["reserved"] == bytes(8)
        and 1 <= width <= MAX_SIDE_PX
        and 1 <= height <= MAX_SIDE_PX
        and h["image_bytes"] == width * height
        and len(payload) == HEADER + 2 * width * height
        and all(math.isfinite(h[name]) for name in FLOATS)
        and h["fx_px"] > 0
        and h["fy_px"] > 0
        and h["baseline_m"] > 0
    )


_finite = st.floats(allow_nan=False, allow_infinity=False)

_positive = st.floats(min_value=1e-300, allow_infinity=False)


@st.composite
def frames(draw: st.DrawFn, *, max_side: int = 24) -> StereoFrame:
    """A valid frame: small images, any calibration the format allows."""
    width, height = draw(st.integers(1, max_side)), draw(st.integers(1, max_side))
    pixels = st.binary(min_size=width * height, max_size=width * height)
    left, right = (np.frombuffer(draw(pixels), np.uint8).reshape(height, width) for _ in "lr")
    return StereoFrame(
        cycle=draw(st.integers(0, 2**64 - 1)),
        stamp_s=draw(_finite),
        left=left,
        right=right,
        intrinsics=CameraIntrinsics(
            fx_px=draw(_positive),
            fy_px=draw(_positive),
            cx_px=draw(_finite),
            cy_px=draw(_finite),
            width_px=width,
            height_px=height,
        ),
        baseline_m=draw(_positive),
        camera_pose=CameraPose(*(draw(_finite) for _ in range(6))),
    )


def _field_value(field: Field) -> st.SearchStrategy[Any]:
    if field.fmt == "d":
        return st.one_of(
            st.floats(),
            st.sampled_from([0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, 1e308]),
            st.binary(min_size=8, max_size=8).map(lambda b: struct.unpack("<d", b)[0]),
        )
    if field.fmt.endswith("s"):
        size = int(field.fmt[:-1])
        return st.one_of(st.binary(min_size=size, max_size=size), st.just(bytes(size)))
    bits = {"H": 16, "I": 32, "Q": 64}[field.fmt]
    return st.one_of(
        st.integers(0, 2**bits - 1), st.sampled_from([0, 1, 128, 4096, 4097, 2**bits - 1])
    )


_MAX_RESIZE = 2 * 1024 * 1024
"""Largest payload built to match a declared size (bigger claims are only truncated)."""


@st.composite
def mutated_payloads(draw: st.DrawFn) -> bytes:
    """A valid payload with 1..4 header fields set to any value of their type, then its
    length kept, cut, extended, or made to match the declared image size."""
    data = bytearray(encode(draw(frames(max_side=8))))
    for field in draw(st.lists(st.sampled_from(LAYOUT), min_size=1, max_size=4)):
        struct.pack_into("<" + field.fmt, data, field.offset, draw(_field_value(field)))
    h = header_fields(bytes(data))
    declared = HEADER + 2 * h["image_bytes"]
    how = draw(st.sampled_from(["keep", "cut", "extend", "declared", "sides"]))
    if how == "cut":
        del data[draw(st.integers(0, len(data) - 1)) :]
    elif how == "extend":
        data += draw(st.binary(min_size=1, max_size=64))
    elif how in ("declared", "sides"):
        size = declared if how == "declared" else HEADER + 2 * h["width_px"] * h["height_px"]
        if size <= _MAX_RESIZE:
            data = (data + bytearray(max(0, size - len(data))))[:size]
    return bytes(data)


def valid_payload(cycle: int, seed: int) -> bytes:
    rng = np.random.default_rng(seed)
    image = rng.integers(0, 256, (16, 24), dtype=np.uint8)
    frame = StereoFrame(
        cycle,
        cycle * 0.02,
        image,
        np.roll(image, -3, axis=1),
        CameraIntrinsics(30.0, 30.0, 11.5, 7.5, 24, 16),
        0.07,
        CameraPose(0.25, 0.035, 0.29, 0.0, 0.7, 0.0),
    )
    return encode(frame)
