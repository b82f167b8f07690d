"""What the runtime needs of a rover bus, whatever the drive profile (``docs/drives.md``).

``drivers.rover_bus.RoverBus`` (rocky7) and ``drivers.cia402.rover_bus.Cia402RoverBus``
(CiA 402) both have it; nothing above the drivers uses more.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import can

from drivers.bus_stats import BusStats, StatsSnapshot
from drivers.cycle import NodeCycleCounters
from drivers.lifecycle import LifecycleState
from pilot.types import Event, Samples, Setpoints


class RoverBusInterface(Protocol):
    """The cycle (SYNC, answers, setpoints), the drives' power and lifecycle, statistics."""

    @property
    def wheels(self) -> Sequence[object]: ...

    @property
    def steers(self) -> Sequence[object]: ...

    @property
    def stats(self) -> BusStats: ...

    @property
    def state(self) -> LifecycleState: ...

    @property
    def node_counters(self) -> dict[str, NodeCycleCounters]: ...

    def configure(self) -> None: ...

    def start_nodes(self, *, node: str | None = None) -> None: ...

    def stop_nodes(self, *, node: str | None = None) -> None: ...

    def activate(self) -> None: ...

    def deactivate(self) -> None: ...

    def disable_drives(self, *, node: str | None = None) -> None: ...

    def finalize(self) -> None: ...

    def add_listener(self, listener: can.Listener) -> None:
        """``listener`` sees every frame received and sent."""
        ...

    def send_sync(self) -> int: ...

    def collect(self, k: int, *, timeout_s: float) -> Samples: ...

    def send_setpoints(self, setpoints: Setpoints) -> None: ...

    def drain_events(self) -> list[Event]: ...

    def statistics(self) -> StatsSnapshot: ...
