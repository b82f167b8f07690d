"""The telemetry JSON schemas of docs/schemas/ and a check of a message against its topic's."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import jsonschema  # type: ignore[import-untyped]  # jsonschema ships no type information

from gateway.zenoh_link import TELEMETRY_TOPICS

ROOT = Path(__file__).resolve().parents[2]

SCHEMAS = ROOT / "gateway" / "schemas"

TOPICS = {
    **{f"telemetry/{t}": t for t in TELEMETRY_TOPICS},
    "events": "events",
    "status": "state",
    "sim/truth": "truth",
}
"""zenoh key suffix -> schema name (the ``status`` queryable answers a state message)."""


@cache
def schema(name: str) -> dict[str, Any]:
    loaded: dict[str, Any] = json.loads((SCHEMAS / f"{name}.schema.json").read_text())
    return loaded


def errors(topic: str, message: object) -> list[str]:
    """Every way ``message`` fails the schema of zenoh key suffix ``topic`` (empty: valid)."""
    validator = jsonschema.Draft202012Validator(schema(TOPICS[topic]))
    return [
        f"{'/'.join(map(str, e.absolute_path))}: {e.message}"
        for e in validator.iter_errors(message)
    ]


def validate(topic: str, message: object) -> None:
    found = errors(topic, message)
    assert not found, f"{topic}: {found}"
