"""The accepted mission, kept in ``state.dir`` so that a restarted service still has it.

The file is ``mission.waypoints``, a QGroundControl WPL 110 text (``gateway.mavlink.wpl``:
MAVProxy's ``wp load`` reads it as it is) holding the items exactly as the ground station
uploaded them, so a download after a restart returns the same items; it is rewritten
whole and atomically (``gateway.state_dir``, off the cycle: ``gateway.state_writer``)
whenever the endpoint's stored mission changes. ``docs/deployment.md`` says what a restart keeps.
"""

from __future__ import annotations

from gateway import events as service_events
from gateway.mavlink.mission_codec import MissionItemError, WireItem
from gateway.mavlink.missions import MissionService
from gateway.mavlink.model import VehicleModel
from gateway.mavlink.wpl import WplError, dumps, loads
from gateway.state_dir import MISSION_FILE, StateDir
from gateway.state_writer import StateWriter
from pilot.types import Event


class MissionStore:
    """``state.dir/mission.waypoints`` (nothing is kept when ``state.dir`` is not a
    directory: see ``StateDir``)."""

    def __init__(self, state: StateDir, writer: StateWriter) -> None:
        self._state = state
        self._writer = writer
        self.path = state.file(MISSION_FILE)
        self._saved: tuple[WireItem, ...] | None = None
        self.failures = 0

    def load(self) -> tuple[WireItem, ...]:
        """The kept items (none when there is no file); ValueError for a file that is not
        a WPL 110 mission (it is left as it is until a mission is accepted)."""
        self._saved = ()  # what the service starts with: a bad file is not overwritten
        data = self._state.read(MISSION_FILE)
        if data is None:
            return ()
        try:
            return loads(data.decode("utf-8"))
        except (UnicodeDecodeError, WplError) as exc:
            raise ValueError(f"{self.path}: not a kept mission: {exc}") from exc

    def restored(self, items: tuple[WireItem, ...]) -> None:
        """``items`` (from ``load``) are the service's mission now: nothing to write."""
        self._saved = items

    def save_if_changed(self, items: tuple[WireItem, ...]) -> None:
        """Have ``items`` written when they are not what was last loaded or written (a
        failed write is reported by the writer's owner; the mission stays loaded)."""
        if not self._state.enabled or items is self._saved or items == self._saved:
            self._saved = items
            return
        self._saved = items
        self._writer.submit(MISSION_FILE, dumps(items).encode("utf-8"))


def restore_mission(
    store: MissionStore, model: VehicleModel, missions: MissionService
) -> list[Event]:
    """Load the kept mission into ``model`` and the endpoint's ``missions``; the events
    to report at the first cycle. A kept mission that cannot be loaded leaves none loaded."""
    try:
        items = store.load()
        commands = [missions.decode(item, seq) for seq, item in enumerate(items)]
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
