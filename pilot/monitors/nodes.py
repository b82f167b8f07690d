"""Silent or faulty CAN nodes: the node monitor."""

from __future__ import annotations

from typing import ClassVar

from pilot import events
from pilot.types import Event, EventSpec, EventValue, NodeHealth, Samples


class NodeMonitor:
    """Silent or faulty CAN nodes, as concluded by the drivers (``Samples.node_health``).

    Raises ``node.silent`` or ``node.fault`` when a node enters that condition (the fault
    text from ``Samples.node_faults`` in the message; a silent node whose answers arrive
    after the deadline, ``Samples.node_late``, is said to be *late*) and
    ``node.recovered`` when it is OK again.

    Recovery: safe stop — drives disabled, ``Setpoints.stop()`` every cycle, mission kept;
    nothing resumes until an operator disarms and re-arms, and arming is refused while a
    node is still silent or faulty.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (
        events.NODE_SILENT,
        events.NODE_FAULT,
        events.NODE_RECOVERED,
    )

    def __init__(self) -> None:
        self._health: dict[str, NodeHealth] = {}

    @property
    def unhealthy(self) -> tuple[str, ...]:
        """Names of the nodes currently silent or faulty, sorted."""
        return tuple(sorted(n for n, h in self._health.items() if h is not NodeHealth.OK))

    def update(self, now_s: float, samples: Samples) -> list[Event]:
        out: list[Event] = []
        for name in sorted(samples.node_health):
            health = samples.node_health[name]
            before = self._health.get(name, NodeHealth.OK)
            self._health[name] = health
            if health is before:
                continue
            fault = samples.node_faults.get(name, "")
            if health is NodeHealth.SILENT:
                late = name in samples.node_late
                text = (
                    f"node {name} late: its answers arrive after the deadline (a busy node "
                    "or a starved simulator, not a dead one)"
                    if late
                    else f"node {name} silent"
                )
                out.append(events.NODE_SILENT.make(now_s, text, node=name, late=late))
            elif health is NodeHealth.FAULT:
                text = f"node {name} fault" + (f": {fault}" if fault else "")
                out.append(events.NODE_FAULT.make(now_s, text, node=name, fault=fault))
            else:
                out.append(events.NODE_RECOVERED.make(now_s, f"node {name} OK again", node=name))
        return out

    def telemetry(self) -> dict[str, EventValue]:
        return {"unhealthy": ",".join(self.unhealthy)}
