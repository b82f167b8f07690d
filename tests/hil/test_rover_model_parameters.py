"""docs/parameters.md mirrors vcan_sim/plant/params.py: every parameter, with its default and a
source, and nothing the file does not have."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from vcan_sim.plant.params import DEFAULT_PARAMS

DOC = Path(__file__).parents[2] / "docs" / "parameters.md"
GROUPS = [f.name for f in dataclasses.fields(DEFAULT_PARAMS)]


def shown(name: str, value: object) -> str:
    """How the page writes a default (degrees in brackets for angles)."""
    text = f"{value:.6g}" if isinstance(value, float) else str(value)
    if name.endswith("_rad") and isinstance(value, float) and value != 0:
        text += f" ({math.degrees(value):.4g}°)"
    return text


def documented_rows(group: str) -> dict[str, tuple[str, str]]:
    """``name -> (default, source)`` from the table under ``## `group` — …``."""
    text = DOC.read_text(encoding="utf-8")
    match = re.search(rf"^## `{group}` — .*?$(.*?)(?=^## |\Z)", text, re.M | re.S)
    assert match, f"docs/parameters.md has no section for `{group}`"
    rows = {}
    for line in match.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`"):
            rows[cells[0].strip("`")] = (cells[1], cells[2])
    return rows


@pytest.mark.parametrize("group", GROUPS)
def test_every_parameter_is_documented_with_its_default_and_source(group: str) -> None:
    params = getattr(DEFAULT_PARAMS, group)
    rows = documented_rows(group)
    names = [f.name for f in dataclasses.fields(params)]
    assert sorted(rows) == sorted(names)
    for name in names:
        default, source = rows[name]
        assert default == shown(name, getattr(params, name)), f"{group}.{name}"
        assert source, f"{group}.{name} has no source"
