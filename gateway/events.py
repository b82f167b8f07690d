"""The events of the service runtime, and the catalogue of every event ``morca pilot``
emits.

Each layer declares its own once (``pilot.events``, ``drivers.events``,
``gateway.mavlink.events``, and the runtime's below); ``catalogue`` puts them together,
one spec per kind, for whoever reads events back by kind (the events JSON).
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from drivers import events as driver_events
from drivers.cia402 import events as cia402_events
from gateway.mavlink import events as mavlink_events
from pilot import events as pilot_events
from pilot.types import EventSpec, Severity

FRAME_MISSING = EventSpec(
    "perception.frame_missing",
    Severity.WARNING,
    "lockstep: the stereo frame the plant's schedule says was taken did not arrive in time",
)
FRAME_REJECTED = EventSpec(
    "perception.frame_rejected",
    Severity.WARNING,
    "a stereo payload could not be decoded or mapped (the reason is in the message)",
)
MISSION_RESTORED = EventSpec(
    "mission.restored",
    Severity.NOTICE,
    "the mission kept in state.dir was loaded at start; the rover is disarmed",
)
MISSION_RESTORE_FAILED = EventSpec(
    "mission.restore_failed",
    Severity.WARNING,
    "the mission kept in state.dir could not be loaded: none is",
)
MISSION_SAVE_FAILED = EventSpec(
    "mission.save_failed",
    Severity.WARNING,
    "the accepted mission could not be kept for a restart (it is still loaded)",
)

ALL: tuple[EventSpec, ...] = (
    FRAME_MISSING,
    FRAME_REJECTED,
    MISSION_RESTORED,
    MISSION_RESTORE_FAILED,
    MISSION_SAVE_FAILED,
)
"""The runtime's own events."""

SERVICE_EVENTS: tuple[EventSpec, ...] = (
    *pilot_events.ALL,
    *driver_events.ALL,
    *cia402_events.ALL,
    *mavlink_events.ALL,
    *ALL,
)
"""Every event ``morca pilot`` emits, layer by layer."""


def catalogue(specs: tuple[EventSpec, ...] = SERVICE_EVENTS) -> Mapping[str, EventSpec]:
    """``specs`` by kind; ``ValueError`` when a kind is declared twice."""
    by_kind: dict[str, EventSpec] = {}
    for spec in specs:
        if spec.kind in by_kind:
            raise ValueError(f"event kind {spec.kind!r} is declared twice")
        by_kind[spec.kind] = spec
    return MappingProxyType(by_kind)


def markdown_table(specs: tuple[EventSpec, ...] = SERVICE_EVENTS) -> str:
    """The events as a Markdown table (``docs/telemetry.md``)."""
    lines = [
        "| kind | severity | diagnosed by | meaning |",
        "|---|---|---|---|",
    ]
    for spec in specs:
        trigger = f"`{spec.trigger}`" if spec.trigger else ""
        lines.append(f"| `{spec.kind}` | {spec.severity.name} | {trigger} | {spec.description} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover - documentation helper
    import sys

    sys.stdout.write(markdown_table())
