"""``StateDir``: the files ``morca pilot`` keeps in ``state.dir`` across restarts.

Every file is written whole and atomically: a temporary file in the same directory is
written, flushed and ``fsync``-ed, renamed over the old one, and the directory is
``fsync``-ed, so after a crash or a power cut at any moment the file is either the old
one or the new one, never a mix (``docs/deployment.md``, "What a restart keeps"). The
files (names below) are the pose checkpoint, the parameters set at run time, the
geodetic origin and home, and the mission as a QGroundControl WPL 110 file; the MAVLink
signing state is the endpoint's own (``gateway.mavlink.signing``).

The service never creates the directory (on the rover systemd's ``StateDirectory=``
does): when ``state.dir`` is not a directory nothing is kept (``enabled`` False).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

POSE_FILE = "pose.json"
PARAMS_FILE = "params.json"
PARAM_METADATA_FILE = "params.pdef.xml"
GEO_FILE = "geo.json"
MISSION_FILE = "mission.waypoints"
STATE_FILES = (POSE_FILE, PARAMS_FILE, GEO_FILE, MISSION_FILE)
"""The files this module writes (the kill campaign corrupts each mid-write)."""


class StateDir:
    """Reads and atomically writes the named files of one directory."""

    def __init__(self, directory: Path) -> None:
        self.path = directory
        self.enabled = directory.is_dir()
        self.writes = 0

    def remove_leftovers(self) -> list[str]:
        """Delete the temporary files of writes a crash interrupted; their names."""
        if not self.enabled:
            return []
        removed = []
        for tmp in self.path.glob(".*.tmp"):
            with contextlib.suppress(OSError):
                tmp.unlink()
                removed.append(tmp.name)
        return sorted(removed)

    def file(self, name: str) -> Path:
        return self.path / name

    def read(self, name: str) -> bytes | None:
        """The file's bytes; None when it does not exist (or nothing is kept)."""
        if not self.enabled:
            return None
        try:
            return self.file(name).read_bytes()
        except FileNotFoundError:
            return None

    def write(self, name: str, data: bytes) -> None:
        """Replace ``name`` by ``data`` atomically (see the module docstring); OSError
        when it cannot be written, the old file then left as it was."""
        if not self.enabled:
            return
        target = self.file(name)
        tmp = target.with_name(f".{name}.tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            try:
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view) :]
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, target)
        except OSError:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise
        self._sync_directory()
        self.writes += 1

    def _sync_directory(self) -> None:
        fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


__all__ = [
    "GEO_FILE",
    "MISSION_FILE",
    "PARAMS_FILE",
    "PARAM_METADATA_FILE",
    "POSE_FILE",
    "STATE_FILES",
    "StateDir",
]
