"""Where raw stereo pairs come from: two V4L2 devices, one side-by-side device, two video
files, or a folder of image pairs (OpenCV ``VideoCapture`` and ``imread``).

Two captures are read as OpenCV advises for synchronised cameras: ``grab`` both (the
exposures end as close together as the driver allows), then ``retrieve`` both (the slow
decode). Each pair is stamped on ``CLOCK_MONOTONIC`` (``time.monotonic``, the clock the
pilot's wall cycle runs on): the V4L2 buffer time stamps when the driver gives them on
that clock, else the moment the grab returned. ``skew_s`` is the difference between the
two exposures' stamps.

Failures come in two kinds: ``CameraError`` when a source cannot be opened at all (the
service does not start), ``FrameError`` for one pair (counted and reported; the pair is
dropped whole, so an image is never paired with a stale one from the other camera).
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np
import numpy.typing as npt

Image = npt.NDArray[np.uint8]

IMAGE_SUFFIXES = (".png", ".pgm", ".ppm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_V4L2_STAMP_TOLERANCE_S = 1.0
"""A V4L2 buffer stamp further than this from ``time.monotonic`` is on another clock."""


class CameraError(RuntimeError):
    """A source that cannot be opened or used at all; the message says why, on one line."""


class FrameError(RuntimeError):
    """One pair could not be captured whole; the message says which camera and why."""


class EndOfSource(Exception):  # noqa: N818 (an end, not an error)
    """A file source has no more pairs."""


@dataclass(frozen=True, slots=True)
class RawPair:
    """A raw grey pair, its exposure stamp (``CLOCK_MONOTONIC`` s) and the skew between
    the two exposures (s, right minus left)."""

    left: Image
    right: Image
    stamp_s: float
    skew_s: float


class PairSource(Protocol):
    """A source of raw pairs: ``read`` blocks for the next pair."""

    description: str

    def read(self) -> RawPair: ...

    def close(self) -> None: ...


def grey(image: npt.NDArray[np.generic], what: str) -> Image:
    """``image`` as one 8-bit grey channel; FrameError for anything else."""
    if image.dtype != np.uint8:
        raise FrameError(f"{what}: {image.dtype} pixels, expected 8-bit")
    pixels = np.asarray(image, np.uint8)
    if image.ndim == 2:
        return pixels
    if image.ndim == 3 and image.shape[2] == 3:
        return np.asarray(cv2.cvtColor(pixels, cv2.COLOR_BGR2GRAY), np.uint8)
    if image.ndim == 3 and image.shape[2] == 1:
        return np.ascontiguousarray(image[:, :, 0])
    raise FrameError(f"{what}: an image of shape {image.shape} is not grey or BGR")


def _check_pair(left: Image, right: Image, where: str) -> None:
    if left.shape != right.shape:
        raise FrameError(
            f"{where}: left is {left.shape[1]}x{left.shape[0]}, right is "
            f"{right.shape[1]}x{right.shape[0]}; a pair must be of one size"
        )


class _Capture:
    """One ``cv2.VideoCapture`` (a V4L2 device or a video file) with its name."""

    def __init__(self, name: str, target: str | int, *, api: int, size: tuple[int, int]) -> None:
        self.name = name
        self.target = target
        if isinstance(target, str) and api != cv2.CAP_V4L2 and not Path(target).is_file():
            raise CameraError(f"{name}: no such video file {target!r}")
        if isinstance(target, str) and api == cv2.CAP_V4L2 and not Path(target).exists():
            raise CameraError(f"{name}: no such device {target!r}")
        self.capture = cv2.VideoCapture(target, api)
        if not self.capture.isOpened():
            raise CameraError(f"{name}: OpenCV cannot open {target!r}")
        self.is_device = api == cv2.CAP_V4L2
        if self.is_device:  # newest first: a grab gets the latest exposure, not a queued one
            self.capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        if self.is_device and size != (0, 0):
            self.capture.set(cv2.CAP_PROP_FRAME_WIDTH, size[0])
            self.capture.set(cv2.CAP_PROP_FRAME_HEIGHT, size[1])

    def stamp_s(self, grabbed_s: float) -> float:
        """The exposure's stamp: the V4L2 buffer's if it is on CLOCK_MONOTONIC."""
        if self.is_device:
            buffer_s = self.capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
            if abs(buffer_s - grabbed_s) < _V4L2_STAMP_TOLERANCE_S:
                return buffer_s
        return grabbed_s

    def close(self) -> None:
        self.capture.release()


class CapturePair:
    """Two captures (V4L2 devices or video files): grab both, then retrieve both."""

    def __init__(
        self,
        left: str,
        right: str,
        *,
        devices: bool,
        size: tuple[int, int] = (0, 0),
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        api = cv2.CAP_V4L2 if devices else cv2.CAP_ANY
        self._clock = clock
        self._files = not devices
        self._left = _Capture("left camera", _device(left) if devices else left, api=api, size=size)
        try:
            self._right = _Capture(
                "right camera", _device(right) if devices else right, api=api, size=size
            )
        except BaseException:
            self._left.close()
            raise
        kind = "devices" if devices else "video files"
        self.description = f"{kind} {left} + {right}"

    def read(self) -> RawPair:
        ok_left = self._left.capture.grab()
        left_s = self._clock()
        ok_right = self._right.capture.grab()
        right_s = self._clock()
        if self._files and not ok_left and not ok_right:
            raise EndOfSource
        for ok, cam in ((ok_left, self._left), (ok_right, self._right)):
            if not ok:
                raise FrameError(f"{cam.name} {cam.target!r}: no frame (grab failed)")
        images = []
        for cam in (self._left, self._right):
            ok, image = cam.capture.retrieve()
            if not ok or image is None:
                raise FrameError(f"{cam.name} {cam.target!r}: the frame could not be decoded")
            images.append(grey(np.asarray(image), cam.name))
        _check_pair(images[0], images[1], self.description)
        stamp_l, stamp_r = self._left.stamp_s(left_s), self._right.stamp_s(right_s)
        return RawPair(
            images[0], images[1], stamp_s=(stamp_l + stamp_r) / 2, skew_s=stamp_r - stamp_l
        )

    def close(self) -> None:
        self._left.close()
        self._right.close()


class SideBySide:
    """One device (or video) whose frames hold the left image beside the right one."""

    def __init__(
        self,
        target: str,
        *,
        device: bool,
        size: tuple[int, int] = (0, 0),
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        api = cv2.CAP_V4L2 if device else cv2.CAP_ANY
        wide = (2 * size[0], size[1])
        self._capture = _Capture(
            "side-by-side camera", _device(target) if device else target, api=api, size=wide
        )
        self._clock = clock
        self._file = not device
        self.description = f"side-by-side {target}"

    def read(self) -> RawPair:
        ok = self._capture.capture.grab()
        grabbed_s = self._clock()
        if not ok:
            if self._file:
                raise EndOfSource
            raise FrameError(f"{self.description}: no frame (grab failed)")
        ok, image = self._capture.capture.retrieve()
        if not ok or image is None:
            raise FrameError(f"{self.description}: the frame could not be decoded")
        frame = grey(np.asarray(image), self.description)
        width = frame.shape[1]
        if width % 2:
            raise FrameError(f"{self.description}: frame width {width} px is odd, not two images")
        half = width // 2
        left, right = np.ascontiguousarray(frame[:, :half]), np.ascontiguousarray(frame[:, half:])
        return RawPair(left, right, stamp_s=self._capture.stamp_s(grabbed_s), skew_s=0.0)

    def close(self) -> None:
        self._capture.close()


_LEFT_NAME = re.compile(r"^(?P<prefix>.*?)left(?P<suffix>.*)$", re.IGNORECASE)


def folder_pairs(folder: Path) -> list[tuple[Path, Path]]:
    """The pairs in ``folder``: each ``*left*`` image with its ``*right*`` namesake, sorted.

    CameraError if the folder is missing, holds no pair or a left image has no right one.
    """
    if not folder.is_dir():
        raise CameraError(f"{folder}: no such folder of image pairs")
    pairs: list[tuple[Path, Path]] = []
    for path in sorted(folder.iterdir()):
        if path.suffix.lower() not in IMAGE_SUFFIXES:
            continue
        match = _LEFT_NAME.match(path.name)
        if match is None or "right" in path.name.lower():
            continue
        right_name = (
            f"{match['prefix']}{_swap_case_like('right', path.name, match)}{match['suffix']}"
        )
        right = path.with_name(right_name)
        if not right.is_file():
            raise CameraError(f"{path}: its right image {right.name} is missing")
        pairs.append((path, right))
    if not pairs:
        raise CameraError(
            f"{folder}: no image pairs (files named like left_0001.png, right_0001.png)"
        )
    return pairs


def _swap_case_like(word: str, name: str, match: re.Match[str]) -> str:
    original = name[len(match["prefix"]) : len(match["prefix"]) + 4]
    if original.isupper():
        return word.upper()
    if original[0].isupper():
        return word.capitalize()
    return word


class FolderPairs:
    """A folder of image pairs (``left_0001.png`` + ``right_0001.png``, …), in name order."""

    def __init__(self, folder: Path, *, clock: Callable[[], float] = time.monotonic) -> None:
        self._pairs = folder_pairs(folder)
        self._next = 0
        self._clock = clock
        self.description = f"folder {folder} ({len(self._pairs)} pairs)"

    def read(self) -> RawPair:
        if self._next >= len(self._pairs):
            raise EndOfSource
        left_path, right_path = self._pairs[self._next]
        self._next += 1
        stamp_s = self._clock()
        images = [_read_image(path) for path in (left_path, right_path)]
        _check_pair(images[0], images[1], f"{left_path.name} + {right_path.name}")
        return RawPair(images[0], images[1], stamp_s=stamp_s, skew_s=0.0)

    def close(self) -> None:
        pass


def _read_image(path: Path) -> Image:
    try:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise FrameError(f"{path}: cannot be read ({' '.join(str(exc).split())})") from None
    if image is None:
        raise FrameError(f"{path}: not a readable image (missing, truncated or corrupt)")
    return grey(np.asarray(image), str(path))


def _device(name: str) -> str | int:
    """A V4L2 device given as ``/dev/videoN`` or ``N``."""
    return int(name) if name.isdigit() else name


__all__ = [
    "CameraError",
    "CapturePair",
    "EndOfSource",
    "FolderPairs",
    "FrameError",
    "PairSource",
    "RawPair",
    "SideBySide",
    "folder_pairs",
    "grey",
]
