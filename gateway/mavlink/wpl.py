"""Missions as QGroundControl WPL 110 text: the format of MAVProxy's ``wp load`` / ``wp save``.

The first line is ``QGC WPL 110``; each item is one line of twelve tab-separated fields:
seq, current, frame, command, param1..param4, x, y, z, autocontinue, where x and y are
degrees (the global frames) or metres (the local frames), not MISSION_ITEM_INT's
integers. Lines starting with ``#`` are comments. ``dumps`` writes every number so that
``loads`` gives back the same ``WireItem`` (x, y with exactly the digits their integer
scale holds, params and z as the shortest text of their float32), so a mission uploaded
from a file and downloaded again writes the same file. Item 0 is the first mission item
(no home line: the rover's home is HOME_POSITION).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

from gateway.mavlink.mission_codec import GLOBAL_SCALE, LOCAL_SCALE, WireItem, frame_scale

HEADER = "QGC WPL 110"
_FIELDS = 12


class WplError(ValueError):
    """Text that is not a WPL 110 mission; the message names the line."""


def _float32_text(value: float) -> str:
    """The shortest text that reads back as the same float32 as ``value``."""
    if math.isnan(value):
        return "nan"
    target = struct.pack("<f", value)
    for digits in range(1, 10):
        text = f"{value:.{digits}g}"
        if struct.pack("<f", float(text)) == target:
            return text if any(c in text for c in ".en") else f"{text}.0"
    return repr(value)


def _as_float32(value: float) -> float:
    """``value`` as the float32 the wire carries (what a received item holds)."""
    try:
        return float(struct.unpack("<f", struct.pack("<f", value))[0])
    except OverflowError:
        return math.copysign(math.inf, value)


def _xy_text(value: int, frame: int) -> str:
    scale = frame_scale(frame)
    if scale == GLOBAL_SCALE:
        return f"{value / GLOBAL_SCALE:.7f}"
    if scale == LOCAL_SCALE:
        return f"{value / LOCAL_SCALE:.4f}"
    return f"{value}.0"


def dumps(items: Sequence[WireItem]) -> str:
    """The WPL 110 text of ``items``."""
    lines = [HEADER]
    for seq, item in enumerate(items):
        fields = [
            str(seq),
            "1" if seq == 0 else "0",
            str(item.frame),
            str(item.command),
            *(_float32_text(p) for p in item.params),
            _xy_text(item.x, item.frame),
            _xy_text(item.y, item.frame),
            _float32_text(item.z),
            str(item.autocontinue),
        ]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def loads(text: str) -> tuple[WireItem, ...]:
    """The items of a WPL 110 text; ``WplError`` naming the first bad line."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        raise WplError(f"line 1: expected {HEADER!r}")
    items: list[WireItem] = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip() or line.startswith("#"):
            continue
        fields = line.split()
        if len(fields) != _FIELDS:
            raise WplError(f"line {number}: {len(fields)} fields, expected {_FIELDS}")
        try:
            seq, _current, frame, command = (int(f) for f in fields[:4])
            p1, p2, p3, p4 = (_as_float32(float(f)) for f in fields[4:8])
            x_deg_or_m, y_deg_or_m = float(fields[8]), float(fields[9])
            z = _as_float32(float(fields[10]))
            autocontinue = int(fields[11])
        except ValueError as exc:
            raise WplError(f"line {number}: {exc}") from exc
        if seq != len(items):
            raise WplError(f"line {number}: item {seq}, expected {len(items)}")
        scale = frame_scale(frame)
        x, y = x_deg_or_m * scale, y_deg_or_m * scale
        if not all(math.isfinite(v) and abs(v) < 2**31 for v in (x, y)):
            raise WplError(f"line {number}: x, y out of range for frame {frame}")
        items.append(WireItem(frame, command, p1, p2, p3, p4, round(x), round(y), z, autocontinue))
    return tuple(items)


__all__ = ["HEADER", "WplError", "dumps", "loads"]
