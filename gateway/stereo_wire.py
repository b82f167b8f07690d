"""The binary Zenoh payload of a stereo frame on ``rover/<id>/stereo`` (docs/stereo-wire.md).

The plant publishes it, the pilot's stereo worker parses it. This is a Zenoh payload, not
a CAN payload, so ``struct`` is the right tool here. Layout, version 1, little-endian:

========  =====  ======  ===================================================
offset    size   type    field
========  =====  ======  ===================================================
0         4      bytes   magic ``b"MSTF"`` (Morca STereo Frame)
4         2      u16     version (1)
6         2      u16     header size in bytes (128)
8         8      u64     cycle: the extended SYNC counter the pair was taken at
16        8      f64     stamp_s: sim or wall time of the exposure
24        2      u16     width_px
26        2      u16     height_px
28        4      u32     image size in bytes (width × height, one 8-bit grey image)
32        8 × 4  f64     fx_px, fy_px, cx_px, cy_px (rectified pair, shared)
64        8      f64     baseline_m (right camera to the right of the left one)
72        8 × 6  f64     left camera pose in the body frame: x_m, y_m, z_m,
                         roll_rad, pitch_rad, yaw_rad (``pilot.stereo_frame``)
120       8      bytes   reserved, zero
128       w × h  u8      left image, row-major, row 0 at the top
…         w × h  u8      right image, same layout
========  =====  ======  ===================================================

``decode`` accepts exactly that: anything else (wrong magic, another version, a header or
image size that disagrees, truncation, trailing bytes, non-finite or impossible
calibration) raises :class:`StereoWireError`, and nothing else escapes it.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import numpy.typing as npt

from gateway.zenoh_link import rover_key
from pilot.stereo_frame import CameraIntrinsics, CameraPose, StereoFrame

MAGIC = b"MSTF"
VERSION = 1
STEREO_KEY_SUFFIX = "stereo"
MAX_SIDE_PX = 4096
"""Largest image width or height accepted (a 4096² pair is 32 MiB)."""

_HEADER = struct.Struct("<4sHHQdHHI4dd6d8s")
HEADER_SIZE = _HEADER.size
_RESERVED = bytes(8)
assert HEADER_SIZE == 128


class StereoWireError(ValueError):
    """A stereo payload that cannot be encoded or decoded; the message says why."""


def stereo_key(rover_id: str) -> str:
    """The Zenoh key of the stereo frames: ``rover/<rover_id>/stereo``."""
    return rover_key(rover_id, STEREO_KEY_SUFFIX)


def encode(frame: StereoFrame) -> bytes:
    """The version-1 payload of ``frame``; StereoWireError if it cannot be carried."""
    k = frame.intrinsics
    width, height = k.width_px, k.height_px
    _check_size(width, height)
    left = _check_image("left", frame.left, width=width, height=height)
    right = _check_image("right", frame.right, width=width, height=height)
    if not 0 <= frame.cycle < 2**64:
        raise StereoWireError(f"cycle {frame.cycle} does not fit an unsigned 64-bit field")
    pose = frame.camera_pose
    floats = (
        frame.stamp_s,
        k.fx_px,
        k.fy_px,
        k.cx_px,
        k.cy_px,
        frame.baseline_m,
        pose.x_m,
        pose.y_m,
        pose.z_m,
        pose.roll_rad,
        pose.pitch_rad,
        pose.yaw_rad,
    )
    _check_calibration(floats)
    header = _HEADER.pack(
        MAGIC,
        VERSION,
        HEADER_SIZE,
        frame.cycle,
        frame.stamp_s,
        width,
        height,
        width * height,
        k.fx_px,
        k.fy_px,
        k.cx_px,
        k.cy_px,
        frame.baseline_m,
        pose.x_m,
        pose.y_m,
        pose.z_m,
        pose.roll_rad,
        pose.pitch_rad,
        pose.yaw_rad,
        _RESERVED,
    )
    return b"".join((header, left.tobytes(), right.tobytes()))


def decode(payload: bytes | bytearray | memoryview) -> StereoFrame:
    """The frame carried by ``payload``; StereoWireError for anything malformed.

    The images are fresh, writable arrays (not views of ``payload``).
    """
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise StereoWireError(f"payload must be bytes, got {type(payload).__name__}")
    try:
        data = memoryview(payload).cast("B")
    except TypeError as exc:
        raise StereoWireError(f"payload is not a contiguous byte buffer: {exc}") from exc
    size = len(data)
    if size < 8:
        raise StereoWireError(f"truncated: {size} bytes, a header alone is {HEADER_SIZE}")
    magic = bytes(data[:4])
    if magic != MAGIC:
        raise StereoWireError(f"wrong magic {magic!r}, expected {MAGIC!r}")
    version, header_size = struct.unpack_from("<HH", data, 4)
    if version != VERSION:
        raise StereoWireError(f"unsupported version {version} (this decoder reads {VERSION})")
    if header_size != HEADER_SIZE:
        raise StereoWireError(f"header size {header_size}, version 1 has {HEADER_SIZE}")
    if size < HEADER_SIZE:
        raise StereoWireError(f"truncated header: {size} of {HEADER_SIZE} bytes")
    (
        _,
        _,
        _,
        cycle,
        stamp_s,
        width,
        height,
        image_bytes,
        fx,
        fy,
        cx,
        cy,
        baseline,
        px,
        py,
        pz,
        roll,
        pitch,
        yaw,
        reserved,
    ) = _HEADER.unpack_from(data, 0)
    if reserved != _RESERVED:
        raise StereoWireError("reserved header bytes are not zero")
    _check_size(width, height)
    if image_bytes != width * height:
        raise StereoWireError(
            f"image size field {image_bytes} disagrees with {width} × {height} = {width * height}"
        )
    expected = HEADER_SIZE + 2 * image_bytes
    if size < expected:
        raise StereoWireError(f"truncated: {size} of {expected} bytes")
    if size > expected:
        raise StereoWireError(f"{size - expected} trailing bytes after the right image")
    _check_calibration((stamp_s, fx, fy, cx, cy, baseline, px, py, pz, roll, pitch, yaw))
    pixels = np.frombuffer(data, dtype=np.uint8, count=2 * image_bytes, offset=HEADER_SIZE)
    left = pixels[:image_bytes].reshape(height, width).copy()
    right = pixels[image_bytes:].reshape(height, width).copy()
    return StereoFrame(
        cycle=int(cycle),
        stamp_s=float(stamp_s),
        left=left,
        right=right,
        intrinsics=CameraIntrinsics(
            fx_px=fx, fy_px=fy, cx_px=cx, cy_px=cy, width_px=width, height_px=height
        ),
        baseline_m=baseline,
        camera_pose=CameraPose(x_m=px, y_m=py, z_m=pz, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw),
    )


def _check_size(width: int, height: int) -> None:
    if not (1 <= width <= MAX_SIDE_PX and 1 <= height <= MAX_SIDE_PX):
        raise StereoWireError(f"image size {width} × {height} outside 1..{MAX_SIDE_PX} pixels")


def _check_image(
    name: str, image: npt.NDArray[np.uint8], *, width: int, height: int
) -> npt.NDArray[np.uint8]:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 2:
        raise StereoWireError(f"{name} image must be a 2-D uint8 array")
    if image.shape != (height, width):
        raise StereoWireError(
            f"{name} image is {image.shape[1]} × {image.shape[0]}, intrinsics say "
            f"{width} × {height}"
        )
    return np.ascontiguousarray(image)


def _check_calibration(values: tuple[float, ...]) -> None:
    if not all(math.isfinite(v) for v in values):
        raise StereoWireError("stamp, intrinsics, baseline and pose must be finite numbers")
    _, fx, fy, _, _, baseline = values[:6]
    if fx <= 0.0 or fy <= 0.0:
        raise StereoWireError(f"focal lengths must be > 0, got fx {fx}, fy {fy}")
    if baseline <= 0.0:
        raise StereoWireError(f"baseline must be > 0, got {baseline}")
