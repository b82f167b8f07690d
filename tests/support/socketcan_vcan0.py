"""Where the socketcan tests find a real kernel ``vcan0`` (and can-utils for interop).

The tests marked ``socketcan`` skip, saying why, where there is no usable ``vcan0``:
this machine's kernel may have no CAN at all. ``scripts/vcan-vm`` runs them where there
is one (natively, or inside a qemu VM) and sets ``MORCA_VCAN_REQUIRED=1``; then a missing
``vcan0`` or can-utils is a failure instead of a skip, so a run in which everything
skipped cannot pass for a real-kernel run.

Quirk worth knowing: python-can's ``socketcan`` bus marks frames from another local
socket ``is_rx=False`` (it derives the flag from MSG_DONTROUTE), and on ``vcan`` every
frame is local, so the tests never rely on ``is_rx``.
"""

from __future__ import annotations

import os
import shutil
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import can
import pytest

CHANNEL = "vcan0"
REQUIRED_ENV = "MORCA_VCAN_REQUIRED"
CAN_UTILS = ("cansend", "candump")
IFF_UP = 0x1


def vcan0_problem() -> str | None:
    """Why this process cannot use a real kernel ``vcan0``, or None when it can."""
    af_can = getattr(socket, "AF_CAN", None)
    if af_can is None:
        return "this Python has no socket.AF_CAN"
    try:
        probe = socket.socket(af_can, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError as error:
        return f"this kernel has no SocketCAN ({error.strerror})"
    with probe:
        try:
            probe.bind((CHANNEL,))
        except OSError as error:
            return f"no {CHANNEL} interface ({error.strerror})"
    flags = Path(f"/sys/class/net/{CHANNEL}/flags")
    if flags.exists() and not int(flags.read_text(), 16) & IFF_UP:
        return f"{CHANNEL} exists but is down"
    return None


def can_utils_problem() -> str | None:
    """Why can-utils cannot be run here, or None when ``cansend`` and ``candump`` can."""
    missing = [tool for tool in CAN_UTILS if shutil.which(tool) is None]
    return f"can-utils missing: {', '.join(missing)}" if missing else None


def require(problem: str | None) -> None:
    """Skip (or fail, under ``scripts/vcan-vm``) the calling test when ``problem`` is set."""
    if problem is None:
        return
    if os.environ.get(REQUIRED_ENV) == "1":
        pytest.fail(f"{problem}, although {REQUIRED_ENV}=1 (scripts/vcan-vm) promised it")
    pytest.skip(f"{problem}: run it with scripts/vcan-vm")


@contextmanager
def socketcan_bus(**options: Any) -> Iterator[can.BusABC]:
    """A python-can ``socketcan`` bus on ``vcan0``, shut down on exit."""
    bus = can.Bus(interface="socketcan", channel=CHANNEL, **options)
    try:
        yield bus
    finally:
        bus.shutdown()
