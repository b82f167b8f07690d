"""Declaring a configuration key: its default, one-line help and bounds."""

from __future__ import annotations

import types
from collections.abc import Sequence
from dataclasses import field
from typing import Any


def config_key(
    default: Any,
    doc: str,
    *,
    min_value: float | None = None,
    max_value: float | None = None,
    choices: Sequence[str] = (),
) -> Any:
    """Declare a configuration key with its default and constraints."""
    meta = {"doc": doc, "min": min_value, "max": max_value, "choices": tuple(choices)}
    if isinstance(default, types.MappingProxyType):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)
