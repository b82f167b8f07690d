"""SDO access to one drive for its set-up, with errors that name the drive and the object.

``read`` / ``write`` are the ``canopen`` library's SDO client (``RemoteNode.sdo``); an
abort, a timeout or an object the EDS lacks is a ``DriveConfigError`` of one line::

    WD_LF (node 1): SDO write of 240 of 0x1019 (Synchronous counter overflow value): ...
"""

from __future__ import annotations

import canopen
from canopen.sdo.base import SdoVariable
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError


class DriveConfigError(RuntimeError):
    """A drive's SDO configuration failed; the message names the drive and the object."""


class SdoAccess:
    """The SDO side of ``remote`` (drive ``node``), for its set-up. Blocking."""

    def __init__(self, node: str, remote: canopen.RemoteNode) -> None:
        self.node = node
        self.node_id = remote.id
        self.remote = remote
        self.od = remote.object_dictionary

    def where(self) -> str:
        return f"{self.node} (node {self.node_id})"

    def object_text(self, index: int, subindex: int | None) -> str:
        where = f"0x{index:04X}" if subindex is None else f"0x{index:04X}:{subindex:02X}"
        try:
            entry = self.od[index]
            name = entry.name if subindex is None else entry[subindex].name  # type: ignore[index]
        except KeyError:
            return where
        return f"{where} ({name})"

    def fail(self, what: str, index: int, subindex: int | None, exc: Exception) -> DriveConfigError:
        reason = "timed out" if isinstance(exc, SdoCommunicationError) else str(exc)
        return DriveConfigError(
            f"{self.where()}: SDO {what} of {self.object_text(index, subindex)}: {reason}"
        )

    def _variable(self, index: int, subindex: int | None) -> SdoVariable:
        try:
            entry = self.remote.sdo[index]
            variable = entry if subindex is None else entry[subindex]
        except KeyError:
            raise DriveConfigError(
                f"{self.where()}: the EDS has no object {self.object_text(index, subindex)}"
            ) from None
        assert isinstance(variable, SdoVariable)
        return variable

    def read(self, index: int, subindex: int | None = None) -> int:
        """SDO upload of an integer object; ``DriveConfigError`` naming it on failure."""
        variable = self._variable(index, subindex)
        try:
            value = variable.raw
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise self.fail("read", index, subindex, exc) from exc
        assert isinstance(value, int)
        return value

    def write(self, index: int, subindex: int | None, value: int) -> None:
        """SDO download of an integer object; ``DriveConfigError`` naming it on failure."""
        variable = self._variable(index, subindex)
        try:
            variable.raw = value
        except (SdoAbortedError, SdoCommunicationError) as exc:
            raise self.fail(f"write of {value}", index, subindex, exc) from exc

    def has(self, index: int, subindex: int | None = None) -> bool:
        if index not in self.od:
            return False
        if subindex is None:
            return True
        entry = self.od[index]
        return subindex in entry  # type: ignore[operator]
