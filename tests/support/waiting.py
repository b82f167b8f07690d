"""Waiting on a condition with a timeout (never a bare sleep): what the tests share."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

POLL_S = 0.005


def holds_within(condition: Callable[[], bool], timeout_s: float) -> bool:
    """Whether ``condition()`` becomes true within ``timeout_s`` of wall time (polled)."""
    deadline = time.monotonic() + timeout_s
    pace = threading.Event()
    while not condition():
        if time.monotonic() > deadline:
            return False
        pace.wait(POLL_S)
    return True


def wait_until(
    condition: Callable[[], bool], *, timeout_s: float = 10.0, what: str = "the condition"
) -> None:
    """Return once ``condition()`` holds; AssertionError naming ``what`` after
    ``timeout_s`` of wall time."""
    assert holds_within(condition, timeout_s), f"timed out after {timeout_s:g} s waiting for {what}"


HANG_GUARD_S = 60.0
"""The wall-clock limit of a wait that only guards against a hang: far above what a
passing run takes even on a loaded machine (seconds), so it never decides a result."""
