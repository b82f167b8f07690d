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

POSE_RESTORED = EventSpec(
    "restart.pose_restored",
    Severity.WARNING,
    "the pose was restored from the checkpoint in state.dir (its age and the wheels' motion "
    "since are in the message); arming is refused until the operator confirms or re-localizes",
)
POSE_UNKNOWN = EventSpec(
    "restart.pose_unknown",
    Severity.WARNING,
    "a mission was kept but no usable pose checkpoint: the pose starts at the world origin; "
    "arming is refused until the operator confirms or re-localizes",
)
POSE_CONFIRMED = EventSpec(
    "restart.pose_confirmed", Severity.NOTICE, "the operator accepted the restored pose"
)
RELOCALIZED = EventSpec("restart.relocalized", Severity.NOTICE, "the operator set the rover's pose")
PARAMS_RESTORED = EventSpec(
    "params.restored", Severity.NOTICE, "parameters set before the restart were applied"
)
PARAMS_RESTORE_FAILED = EventSpec(
    "params.restore_failed",
    Severity.WARNING,
    "a kept parameter could not be applied (named in the message): its default is in force",
)
ORIGIN_SET = EventSpec(
    "geo.origin_set", Severity.NOTICE, "the world frame's geodetic origin was moved"
)
HOME_SET = EventSpec("geo.home_set", Severity.NOTICE, "home was moved")
STATE_WRITE_FAILED = EventSpec(
    "state.write_failed",
    Severity.WARNING,
    "a file in state.dir could not be written (named in the message); the old one is kept",
)

ALL: tuple[EventSpec, ...] = (
    FRAME_MISSING,
    FRAME_REJECTED,
    MISSION_RESTORED,
    MISSION_RESTORE_FAILED,
    MISSION_SAVE_FAILED,
    POSE_RESTORED,
    POSE_UNKNOWN,
    POSE_CONFIRMED,
    RELOCALIZED,
    PARAMS_RESTORED,
    PARAMS_RESTORE_FAILED,
    ORIGIN_SET,
    HOME_SET,
    STATE_WRITE_FAILED,
)
"""The runtime's own events."""

RESTATED: frozenset[EventSpec] = frozenset(
    {driver_events.NODE_SILENT, driver_events.NODE_ANSWERING}
)
"""Driver reports the pilot restates as its own event (``node.silent``, ``node.recovered``):
journal and zenoh carry both, the operators get one STATUSTEXT per dropout, the pilot's."""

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
