"""The accepted mission, kept in ``state.dir`` so that a restarted service still has it.

The file holds the items as the ground station uploaded them (MISSION_ITEM_INT fields, so a
download after a restart returns the same bytes), rewritten whole and atomically whenever
the endpoint's stored mission changes. ``docs/deployment.md`` says what a restart keeps.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

from gateway import events as service_events
from gateway.mavlink.mission_codec import MissionItemError, WireItem, decode
from gateway.mavlink.missions import MissionService
from gateway.mavlink.model import VehicleModel
from pilot.types import Event

MISSION_STATE_FILE = "mission.json"


class MissionStore:
    """``state.dir/mission.json``; keeps nothing when ``state.dir`` is not a directory
    (the service never creates it: on the rover systemd's ``StateDirectory=`` does)."""

    def __init__(self, directory: Path) -> None:
        self.path = directory / MISSION_STATE_FILE
        self._enabled = directory.is_dir()
        self._saved: tuple[WireItem, ...] | None = None
        self.failures = 0

    def load(self) -> tuple[WireItem, ...]:
        """The kept items (none when there is no file); ValueError for a file that is not
        one this class wrote (it is left as it is until a mission is accepted)."""
        self._saved = ()  # what the service starts with: a bad file is not overwritten
        if not self._enabled or not self.path.exists():
            return ()
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            items = tuple(WireItem(**item) for item in data["items"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{self.path}: not a kept mission: {exc}") from exc
        return items

    def restored(self, items: tuple[WireItem, ...]) -> None:
        """``items`` (from ``load``) are the service's mission now: nothing to write."""
        self._saved = items

    def save_if_changed(self, items: tuple[WireItem, ...]) -> Event | None:
        """Write ``items`` when they are not what was last loaded or written; an event
        when writing fails (the service carries on: the mission is still loaded)."""
        if not self._enabled or items is self._saved or items == self._saved:
            self._saved = items
            return None
        self._saved = items
        tmp = self.path.with_suffix(".tmp")
        try:
            tmp.write_text(
                json.dumps({"items": [dataclasses.asdict(i) for i in items]}), encoding="utf-8"
            )
            os.replace(tmp, self.path)
        except OSError as exc:
            self.failures += 1
            return service_events.MISSION_SAVE_FAILED.make(
                0.0, f"mission not kept for a restart: {exc}"
            )
        return None


def restore_mission(
    store: MissionStore,
    model: VehicleModel,
    missions: MissionService,
    *,
    max_distance_m: float,
) -> list[Event]:
    """Load the kept mission into ``model`` and the endpoint's ``missions``; the events
    to report at the first cycle. A kept mission that cannot be loaded leaves none loaded."""
    try:
        items = store.load()
        commands = [
            decode(item, seq=seq, max_distance_m=max_distance_m) for seq, item in enumerate(items)
        ]
    except (ValueError, MissionItemError) as exc:
        return [service_events.MISSION_RESTORE_FAILED.make(0.0, str(exc))]
    if not items:
        return []
    outcome = model.load_mission(commands)
    if not outcome.accepted:
        text = f"kept mission refused: {outcome.reason}"
        return [service_events.MISSION_RESTORE_FAILED.make(0.0, text)]
    missions.items = items
    store.restored(items)
    return [
        service_events.MISSION_RESTORED.make(
            0.0,
            f"mission of {len(items)} items kept from before the restart; disarmed",
            items=len(items),
        )
    ]
