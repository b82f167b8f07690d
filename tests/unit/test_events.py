"""One event vocabulary: every kind declared once, named component.kind, routed by the
flags it declares."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from drivers import events as driver_events
from drivers.rover_bus import RoverBus
from gateway import events as service_events
from gateway.mavlink import events as mavlink_events
from pilot import events as pilot_events
from pilot.avoidance.grid import occupancy_from_bits
from pilot.events import ObstacleSighting
from pilot.layer import PilotingLayer
from pilot.reaction_table import REACTION_TABLE, ReactionState
from pilot.types import EventSpec, Severity

DOCS = Path(__file__).resolve().parents[2] / "docs"
SCHEMAS = Path(__file__).resolve().parents[2] / "gateway" / "schemas"


def test_every_kind_is_declared_once_in_the_catalogue() -> None:
    by_kind = service_events.catalogue()
    assert len(by_kind) == len(service_events.SERVICE_EVENTS)
    assert by_kind["obstacle.detected"] is pilot_events.OBSTACLE_DETECTED
    twice = (pilot_events.COMMAND_DONE, EventSpec("command.done", Severity.INFO, "again"))
    with pytest.raises(ValueError, match="declared twice"):
        service_events.catalogue(twice)


def test_what_each_component_emits_is_declared_by_its_layer() -> None:
    assert set(PilotingLayer.EMITS) == set(pilot_events.ALL)
    assert set(RoverBus.EMITS) == set(driver_events.ALL)
    assert set(service_events.SERVICE_EVENTS) >= set(mavlink_events.ALL)


@pytest.mark.parametrize("kind", ["stale", "Perception.stale", "perception.", "a.b.c", "a-b.c"])
def test_a_kind_must_be_component_dot_kind(kind: str) -> None:
    with pytest.raises(ValueError, match=r"component\.kind"):
        EventSpec(kind, Severity.INFO, "a badly named event")


def test_diagnosed_events_name_triggers_of_the_reaction_fsm() -> None:
    diagnosed = [s for s in service_events.SERVICE_EVENTS if s.trigger is not None]
    assert {s.trigger for s in diagnosed} <= set(REACTION_TABLE.triggers)
    assert all(s in pilot_events.ALL for s in diagnosed)  # only the pilot reacts to events
    assert {s.kind for s in diagnosed if s.trigger == "node_lost"} == {
        "node.silent",
        "node.fault",
        "steering.jammed",
        "drive.disobeyed",
        "estimator.odometry_degraded",
    }


def test_only_the_endpoints_events_are_texted_by_it() -> None:
    texted = {s for s in service_events.SERVICE_EVENTS if s.texted_by_endpoint}
    assert texted == set(mavlink_events.ALL)


def test_the_obstacle_payload_is_typed_and_checked() -> None:
    sighting = ObstacleSighting(
        occupancy=occupancy_from_bits(0b000_010_000), very_close=False, nearest_m=1.0, map_cycle=7
    )
    event = pilot_events.OBSTACLE_DETECTED.make_with(1.0, "obstacle in MF", sighting, cells="MF")
    assert pilot_events.OBSTACLE_DETECTED.payload(event) is sighting
    assert event.data == {"cells": "MF"}  # the wire sees only the data
    with pytest.raises(TypeError, match=r"obstacle\.detected"):
        pilot_events.OBSTACLE_DETECTED.payload(pilot_events.TILT_CLEARED.make(1.0, "level"))
    with pytest.raises(TypeError):
        pilot_events.OBSTACLE_DETECTED.payload(pilot_events.OBSTACLE_DETECTED.make(1.0, "none"))


def test_the_docs_list_every_event() -> None:
    """docs/telemetry.md's table is generated: ``python -m gateway.events``."""
    assert service_events.markdown_table() in (DOCS / "telemetry.md").read_text()


def test_the_schemas_name_the_kinds_and_states_as_declared() -> None:
    events_schema = json.loads((SCHEMAS / "events.schema.json").read_text())
    pattern = re.compile(events_schema["properties"]["kind"]["pattern"])
    assert all(pattern.match(s.kind) for s in service_events.SERVICE_EVENTS)
    state_schema = json.loads((SCHEMAS / "state.schema.json").read_text())
    assert state_schema["properties"]["fsm_state"]["enum"] == [s.value for s in ReactionState]
