"""The pose checkpoint: where the pilot believed the rover was, kept for a restart.

Written to ``state.dir/pose.json`` at a steady rate (``state.checkpoint_rate_hz``) by the
runtime, atomically (``gateway.state_dir``). On start the pilot resumes from it and holds
the mission until the operator confirms the pose or re-localizes (``docs/deployment.md``,
"What a restart keeps"): the checkpoint says how old it is (``wall_time_s``) and, through
the wheels' angles as the drives report them (``wheel_rad``: their encoders keep counting
while the pilot is down), whether the rover moved since.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

from pilot.types import Pose2D

VERSION = 1


@dataclass(frozen=True, slots=True, kw_only=True)
class PoseCheckpoint:
    """One checkpoint: the estimated ``pose`` (world frame), the extended SYNC ``cycle``
    it was estimated at, the wall-clock time it was written, each wheel's angle as its
    drive reported it then (rad, wheel order; None: not known), and the mission item
    being executed (its ``seq``; None: none)."""

    pose: Pose2D
    cycle: int
    wall_time_s: float
    wheel_rad: tuple[float | None, ...]
    mission_seq: int | None

    def encode(self) -> bytes:
        return json.dumps(
            {
                "version": VERSION,
                "x_m": self.pose.x_m,
                "y_m": self.pose.y_m,
                "heading_rad": self.pose.heading_rad,
                "cycle": self.cycle,
                "wall_time_s": self.wall_time_s,
                "wheel_rad": list(self.wheel_rad),
                "mission_seq": self.mission_seq,
            }
        ).encode()

    @staticmethod
    def decode(data: bytes) -> PoseCheckpoint:
        """From ``encode``'s bytes; ValueError naming what is wrong."""
        try:
            raw = json.loads(data)
            if raw.get("version") != VERSION:
                raise ValueError(f"version {raw.get('version')!r}, expected {VERSION}")
            pose = Pose2D(float(raw["x_m"]), float(raw["y_m"]), float(raw["heading_rad"]))
            wheels = tuple(None if w is None else float(w) for w in raw["wheel_rad"])
            seq = raw["mission_seq"]
            checkpoint = PoseCheckpoint(
                pose=pose,
                cycle=int(raw["cycle"]),
                wall_time_s=float(raw["wall_time_s"]),
                wheel_rad=wheels,
                mission_seq=None if seq is None else int(seq),
            )
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"not a pose checkpoint: {exc!r}") from exc
        values = (pose.x_m, pose.y_m, pose.heading_rad, checkpoint.wall_time_s)
        if not all(math.isfinite(v) for v in values):
            raise ValueError("not a pose checkpoint: a value is not finite")
        return checkpoint


def wheel_motion_rad(before: Sequence[float | None], now: Sequence[float | None]) -> float | None:
    """The largest wheel rotation between two sets of wheel angles (rad); None when no
    wheel is known in both."""
    moved = [
        abs(b - n) for b, n in zip(before, now, strict=False) if b is not None and n is not None
    ]
    return max(moved) if moved else None


__all__ = ["PoseCheckpoint", "wheel_motion_rad"]
