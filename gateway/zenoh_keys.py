"""Zenoh key expressions of a rover (DESIGN §5): everything lives under ``rover/<id>/``."""

from __future__ import annotations


def rover_key(rover_id: str, suffix: str) -> str:
    """``rover/<rover_id>/<suffix>``; rejects ids that would break the key expression."""
    if not rover_id or any(c in rover_id for c in "/*$?#"):
        raise ValueError(f"rover id {rover_id!r} cannot be used in a zenoh key")
    return f"rover/{rover_id}/{suffix}"
