"""``CommandQueues``: the mission queue, the GUIDED queue, and the mode that picks one.

Both are bounded FIFOs of queued items (``pilot.commands``) in pop order: the item at
the front runs. Recovery directives are inserted in front of the current command
(reasoning by queue manipulation, paper §2).
"""

from __future__ import annotations

from collections.abc import Callable

from pilot.commands import CommandKind, QueuedCommand
from pilot.outputs import Mode
from pilot.queues import BoundedFifo


def is_planner(item: QueuedCommand) -> bool:
    """Whether ``item`` is a planner command (not a directive)."""
    return item.kind is CommandKind.PLANNER


class CommandQueues:
    """The two command queues; ``mode`` says which one runs (none in HOLD)."""

    def __init__(self, *, mission_capacity: int, guided_capacity: int) -> None:
        self.mission: BoundedFifo[QueuedCommand] = BoundedFifo(
            "commands", capacity=mission_capacity
        )
        self.guided: BoundedFifo[QueuedCommand] = BoundedFifo("guided", capacity=guided_capacity)
        self.mode = Mode.HOLD

    def active(self) -> BoundedFifo[QueuedCommand] | None:
        """The queue the mode runs: the mission in AUTO, the target in GUIDED, none in HOLD."""
        if self.mode is Mode.AUTO:
            return self.mission
        if self.mode is Mode.GUIDED:
            return self.guided
        return None

    def front(self) -> QueuedCommand | None:
        """The item at the front of the active queue."""
        queue = self.active()
        return queue.peek() if queue is not None else None

    def current_planner(self) -> QueuedCommand | None:
        """The first planner command of the active queue (of the mission in HOLD)."""
        queue = self.active()
        if queue is None:
            queue = self.mission
        index = queue.index_of(is_planner)
        return queue.peek(index) if index is not None else None

    def running_manoeuvre(self) -> QueuedCommand | None:
        """The avoidance directive at the front of the active queue, if one runs."""
        front = self.front()
        if front is None or front.kind is not CommandKind.AVOIDANCE:
            return None
        return front

    def insert_in_front(self, kinds: tuple[CommandKind, ...], items: list[QueuedCommand]) -> bool:
        """Reasoning by queue manipulation: delete the active queue's items of ``kinds``
        (stale reactions), insert ``items`` in front; False when they do not fit."""
        queue = self.active()
        if queue is None:
            return True
        queue.delete_where(lambda c: c.kind in kinds)
        return queue.insert(0, items)

    def replace_guided(self, command: QueuedCommand) -> None:
        """``command`` is the GUIDED target: it replaces (modifies) the queued one."""
        index = self.guided.index_of(is_planner)
        if index is None:
            self.guided.add(command)
        else:
            self.guided.modify(index, lambda _old: command)

    def delete_where(self, predicate: Callable[[QueuedCommand], bool]) -> None:
        """Delete the items of both queues for which ``predicate`` holds."""
        for queue in (self.mission, self.guided):
            queue.delete_where(predicate)
