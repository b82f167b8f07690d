"""pybullet imported without the build-time banner its C code prints on stderr."""

from __future__ import annotations

import ctypes
import os
import sys


def import_pybullet_quietly() -> None:
    """Import pybullet with file descriptor 2 on /dev/null meanwhile: its module init
    prints "pybullet build time: …" with C stdio, below Python's ``sys.stderr``, so only
    the descriptor can hide it. ImportError propagates (no sim extra)."""
    if "pybullet" in sys.modules:
        return
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet  # noqa: F401, PLC0415 (the import is the point)
    finally:
        ctypes.CDLL(None).fflush(None)  # whatever C stdio still holds goes there too
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
