"""Hypothesis strategies for the values of the DBC's messages (within each signal's range)."""

from __future__ import annotations

import math

from hypothesis import strategies as st

from drivers.codec import (
    MessageInfo,
    SignalInfo,
)


def signal_values(signal: SignalInfo) -> st.SearchStrategy[float | int]:
    """Values on the signal's raw grid within its DBC range (what the wire can carry)."""
    low = math.ceil(round((signal.minimum - signal.offset) / signal.scale, 6))
    high = math.floor(round((signal.maximum - signal.offset) / signal.scale, 6))
    raw = st.integers(min_value=low, max_value=high)
    if signal.is_integer:
        return raw
    return raw.map(lambda r: r * signal.scale + signal.offset)


def message_values(info: MessageInfo) -> st.SearchStrategy[dict[str, float | int]]:
    return st.fixed_dictionaries({s.name: signal_values(s) for s in info.signals})
