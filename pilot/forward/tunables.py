"""Tunable parameters: dataclass fields carrying their range, unit and meaning.

Each forward controller keeps its tunables in one frozen dataclass whose fields are made
with ``tunable``; values are checked against their ranges when the dataclass is built, and
``describe`` lists them (for the docs now, for the MAVLink PARAM protocol later). Angles
are in radians like everything inside the pilot; the docs show degrees too.
"""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields
from typing import Any


@dataclass(frozen=True, slots=True)
class TunableInfo:
    """One tunable as documented: name, default, allowed range, unit and meaning."""

    name: str
    default: float
    lo: float
    hi: float
    unit: str
    doc: str


def tunable(default: float, *, lo: float, hi: float, unit: str, doc: str) -> Any:
    """A dataclass field for a tunable with its default, closed range ``[lo, hi]`` and doc."""
    if not lo <= default <= hi:
        raise ValueError(f"default {default} outside its range [{lo}, {hi}]")
    return field(default=default, metadata={"range": (lo, hi), "unit": unit, "doc": doc})


def check_ranges(params: Any) -> None:
    """Raise ValueError naming the first tunable of ``params`` outside its range."""
    for f in fields(params):
        lo, hi = f.metadata["range"]
        value = getattr(params, f.name)
        if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
            raise ValueError(
                f"{type(params).__name__}.{f.name} = {value!r} outside [{lo:g}, {hi:g}] "
                f"{f.metadata['unit']}"
            )


def describe(params_type: type) -> list[TunableInfo]:
    """The tunables of a parameters dataclass, in field order."""
    infos = []
    for f in fields(params_type):
        assert f.default is not MISSING
        lo, hi = f.metadata["range"]
        infos.append(
            TunableInfo(f.name, float(f.default), lo, hi, f.metadata["unit"], f.metadata["doc"])
        )
    return infos
