"""The PDOs the pilot maps on a CiA 402 drive, and where each object sits in a payload.

``PdoPlan`` says what a drive kind maps; ``save`` writes one map through the library's
``PdoMap.save`` (COB-ID invalid, transmission type, count 0, entries, count, COB-ID valid:
CiA 301's procedure); ``slots`` gives each mapped object's bytes, from the offsets the
library computed, which the drivers encode and decode with the object dictionary.
"""

from __future__ import annotations

from dataclasses import dataclass

from canopen.objectdictionary import ODVariable
from canopen.pdo.base import PDO_NOT_VALID, PdoMap
from canopen.sdo.exceptions import SdoAbortedError, SdoCommunicationError

from drivers.cia402.sdo_access import DriveConfigError, SdoAccess


@dataclass(frozen=True, slots=True)
class Slot:
    """Where one mapped object sits in a PDO's payload (the library's map, bytes)."""

    index: int
    start: int
    end: int
    variable: ODVariable


def slots(pdo: PdoMap) -> tuple[Slot, ...]:
    """The byte slots of a PDO map's objects, from the offsets the library computed.

    The profile maps whole objects only (CiA 301): every slot is byte-aligned.
    """
    found = []
    for variable in pdo.map:
        offset, length = int(variable.offset or 0), variable.length
        if offset % 8 or length % 8:
            raise DriveConfigError(f"{pdo.name}: 0x{variable.index:04X} is not byte-aligned")
        found.append(Slot(variable.index, offset // 8, (offset + length) // 8, variable.od))
    return tuple(found)


@dataclass(frozen=True, slots=True)
class PdoPlan:
    """One PDO the pilot maps: its number, the objects in it, its transmission type."""

    number: int
    objects: tuple[int, ...]
    transmission_type: int = 1
    per_sync: bool = True
    """Expected in every cycle's answers (False: diagnostics, taken when they come)."""


def save(
    sdo: SdoAccess,
    pdo: PdoMap,
    objects: tuple[int, ...],
    transmission_type: int,
    *,
    enabled: bool,
    sync_start: int | None = None,
) -> None:
    """Map ``objects`` into ``pdo`` (whole objects, in order) and write it to the drive."""
    pdo.clear()
    for index in objects:
        pdo.add_variable(index)
    pdo.trans_type = transmission_type
    pdo.inhibit_time = None
    pdo.event_timer = None
    pdo.sync_start_value = sync_start
    pdo.enabled = enabled
    if pdo.cob_id is None or pdo.cob_id == 0:
        pdo.cob_id = pdo.predefined_cob_id
    try:
        pdo.save()
    except (SdoAbortedError, SdoCommunicationError) as exc:
        raise sdo.fail(f"PDO mapping ({pdo.name})", pdo.com_record.od.index, None, exc) from exc


def disable(sdo: SdoAccess, pdo: PdoMap) -> None:
    """Make ``pdo`` invalid on the drive (bit 31 of its COB-ID): the pilot maps no more."""
    cob_id = int(pdo.cob_id or pdo.predefined_cob_id or 0)
    sdo.write(pdo.com_record.od.index, 1, cob_id | PDO_NOT_VALID)
