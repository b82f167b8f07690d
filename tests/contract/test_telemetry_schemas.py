"""The JSON Schemas of ``gateway/schemas/`` are real, strict schemas for every zenoh topic.

``validate(topic, message)`` is the check the service tests apply to what the running
service really publishes (``tests/hil/test_service_zenoh.py``); this module makes sure
that check means something: each schema is valid JSON Schema 2020-12, closed (no
undocumented keys pass) and requires every key it describes, and it rejects messages
with a key missing, an extra key or a value of the wrong kind.
"""

from __future__ import annotations

import jsonschema  # type: ignore[import-untyped]  # jsonschema ships no type information
import pytest

from tests.support.telemetry_schemas import ROOT, SCHEMAS, TOPICS, errors, schema, validate


@pytest.mark.parametrize("name", sorted(set(TOPICS.values())))
def test_each_schema_is_valid_closed_and_requires_what_it_describes(name: str) -> None:
    body = schema(name)
    jsonschema.Draft202012Validator.check_schema(body)
    assert body["type"] == "object"
    assert body["additionalProperties"] is False
    assert set(body["required"]) == set(body["properties"])
    assert body["$id"] == f"morca/{name}.schema.json"


def test_every_schema_file_is_a_documented_topic() -> None:
    files = {p.name.removesuffix(".schema.json") for p in SCHEMAS.glob("*.schema.json")}
    assert files == set(TOPICS.values())
    page = (ROOT / "docs" / "telemetry.md").read_text()
    for topic, name in TOPICS.items():
        assert f"`{topic}`" in page
        assert f"`{name}.schema.json`" in page


EVENT = {
    "stamp_s": 1.5,
    "kind": "estimator.gyro_bias_step",
    "severity": 4,
    "severity_name": "WARNING",
    "message": "gyro bias reacquired",
    "data": {"bias_rad_s": 0.01, "wheel": "LF", "count": 2, "held": True, "missing": None},
}


def test_a_good_event_passes_and_broken_ones_fail() -> None:
    validate("events", EVENT)
    assert errors("events", {k: v for k, v in EVENT.items() if k != "kind"})
    assert errors("events", {**EVENT, "extra": 1})
    assert errors("events", {**EVENT, "severity": "high"})
    assert errors("events", {**EVENT, "severity": 9})
    assert errors("events", {**EVENT, "data": [1, 2]})


def test_the_occupancy_needs_all_nine_cells_as_booleans() -> None:
    cells = ("CL", "CF", "CR", "ML", "MF", "MR", "FL", "FF", "FR")
    good = {
        "stamp_s": 2.04,
        "cycle": 102,
        "frame_cycle": 100,
        "occupancy": dict.fromkeys(cells, False),
        "counts": dict.fromkeys(cells, 0),
        "nearest_obstacle_m": None,
        "valid_fraction": 0.9,
        "grid": {
            "near_x_m": 0.3,
            "width_m": 1.0,
            "rows": 1,
            "columns": 2,
            "cell_x_m": 1.5,
            "cell_y_m": 0.5,
            "height_m": [0.01, None],
        },
    }
    validate("telemetry/elevation", good)
    assert errors("telemetry/elevation", {k: v for k, v in good.items() if k != "grid"})
    assert errors("telemetry/elevation", {**good, "occupancy": dict.fromkeys(cells[:8], False)})
    assert errors("telemetry/elevation", {**good, "occupancy": dict.fromkeys(cells, 1)})
    assert errors("telemetry/elevation", {**good, "frame_cycle": 1.5})
