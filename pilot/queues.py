"""Bounded message queues with the paper's manipulation procedures.

The paper (§2) uses FIFOs for command sequences and nominal feedback, LIFOs for non-nominal
events, and the same procedures — *add, insert, delete, modify* — for "reasoning by queue
manipulation": a recovery strategy is a set of directives inserted in front of the current
command.

Both queues keep their items in *pop order*: index 0 is the item that comes out next.
- ``BoundedFifo.add`` appends at the back; when full it refuses the new item (a command
  sequence must not lose its oldest, still pending, command).
- ``BoundedLifo.add`` pushes on top; when full it drops the bottom item (the oldest: the
  newest event is the one that must be processed now).
Either way the overflow is counted (``overflow_count``, like F Prime's ComQueue
telemetry) and reported once as a ``queue.overflow`` event by ``overflow_events``.

>>> q: BoundedFifo[str] = BoundedFifo("commands", capacity=3)
>>> q.add("MOVE_TO 1"), q.add("MOVE_TO 2")
(True, True)
>>> q.insert(0, ["BACKUP", "TURN"])  # recovery in front of the current command
False
>>> q.insert(0, ["BACKUP"])
True
>>> list(q)
['BACKUP', 'MOVE_TO 1', 'MOVE_TO 2']
>>> q.overflow_count  # both refused items are counted
2
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import ClassVar, Generic, TypeVar

from pilot import events
from pilot.types import Event, EventSpec

T = TypeVar("T")


class _BoundedQueue(Generic[T]):
    """Shared storage and manipulation procedures; subclasses choose ``add`` and overflow."""

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.QUEUE_OVERFLOW,)

    def __init__(self, name: str, *, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"queue {name!r}: capacity must be >= 1, got {capacity}")
        self.name = name
        self.capacity = capacity
        self._items: list[T] = []
        self.overflow_count = 0
        """Items refused or dropped since the queue was built (never reset)."""
        self.high_water = 0
        """The largest length the queue ever had."""
        self._unreported = 0
        self._last_dropped = ""

    # --- reading ------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Iterator[T]:
        """Items in pop order (next out first)."""
        return iter(tuple(self._items))

    def __bool__(self) -> bool:
        return bool(self._items)

    @property
    def free(self) -> int:
        """How many more items fit."""
        return self.capacity - len(self._items)

    def peek(self, index: int = 0) -> T | None:
        """The item at ``index`` in pop order, or None when there is none."""
        if -len(self._items) <= index < len(self._items):
            return self._items[index]
        return None

    def index_of(self, predicate: Callable[[T], bool]) -> int | None:
        """Index (pop order) of the first item for which ``predicate`` holds."""
        for i, item in enumerate(self._items):
            if predicate(item):
                return i
        return None

    # --- manipulation procedures ---------------------------------------------------------
    def insert(self, index: int, items: Sequence[T]) -> bool:
        """Insert ``items`` (in their order) before position ``index`` (0 = the front).

        All or nothing: when they do not all fit, nothing is inserted, the overflow is
        counted and False is returned.
        """
        if not 0 <= index <= len(self._items):
            raise IndexError(f"queue {self.name!r}: insert index {index} out of range")
        if len(items) > self.free:
            self._count_overflow(len(items), repr(items[0]) if items else "")
            return False
        self._items[index:index] = list(items)
        self._note_length()
        return True

    def delete(self, index: int = 0) -> T:
        """Remove and return the item at ``index`` (pop order)."""
        if not -len(self._items) <= index < len(self._items):
            raise IndexError(f"queue {self.name!r}: delete index {index} out of range")
        return self._items.pop(index)

    def delete_where(self, predicate: Callable[[T], bool]) -> list[T]:
        """Remove every item for which ``predicate`` holds; return them in pop order."""
        kept: list[T] = []
        removed: list[T] = []
        for item in self._items:
            (removed if predicate(item) else kept).append(item)
        self._items = kept
        return removed

    def modify(self, index: int, change: Callable[[T], T]) -> T:
        """Replace the item at ``index`` by ``change(item)``; return the new item."""
        if not -len(self._items) <= index < len(self._items):
            raise IndexError(f"queue {self.name!r}: modify index {index} out of range")
        new = change(self._items[index])
        self._items[index] = new
        return new

    def pop(self) -> T | None:
        """Remove and return the next item, or None when empty."""
        return self._items.pop(0) if self._items else None

    def drain(self) -> list[T]:
        """Remove and return every item in pop order."""
        items, self._items = self._items, []
        return items

    def clear(self) -> int:
        """Remove everything; return how many items were removed."""
        n = len(self._items)
        self._items = []
        return n

    # --- overflow reporting --------------------------------------------------------------
    def overflow_events(self, now_s: float) -> list[Event]:
        """One ``queue.overflow`` event for the overflows since the last call, if any."""
        if not self._unreported:
            return []
        dropped, self._unreported = self._unreported, 0
        return [
            events.QUEUE_OVERFLOW.make(
                now_s,
                f"queue {self.name} full (capacity {self.capacity}): {dropped} item(s) dropped",
                queue=self.name,
                dropped=dropped,
                total=self.overflow_count,
                item=self._last_dropped,
            )
        ]

    def _count_overflow(self, n: int, what: str) -> None:
        self.overflow_count += n
        self._unreported += n
        self._last_dropped = what[:80]

    def _note_length(self) -> None:
        self.high_water = max(self.high_water, len(self._items))


class BoundedFifo(_BoundedQueue[T]):
    """First in, first out; refuses a new item when full."""

    def add(self, item: T) -> bool:
        """Append ``item`` at the back; False (and an overflow counted) when full."""
        if not self.free:
            self._count_overflow(1, repr(item))
            return False
        self._items.append(item)
        self._note_length()
        return True

    def extend(self, items: Iterable[T]) -> bool:
        """Append several items, all or nothing."""
        items = list(items)
        return self.insert(len(self._items), items)


class BoundedLifo(_BoundedQueue[T]):
    """Last in, first out; when full, the bottom (oldest) item is dropped to make room.

    ``rank``, when given, orders items that must not simply stack: the new item is placed
    below every item that ranks strictly before it (smaller key), above all the others,
    so among equal keys the newest comes out first.
    """

    def __init__(
        self,
        name: str,
        *,
        capacity: int,
        rank: Callable[[T], tuple[float, ...]] | None = None,
    ) -> None:
        super().__init__(name, capacity=capacity)
        self._rank = rank

    def add(self, item: T) -> bool:
        """Push ``item``; always accepted (True), possibly dropping the bottom item."""
        if not self.free:
            dropped = self._items.pop()
            self._count_overflow(1, repr(dropped))
        index = 0
        if self._rank is not None:
            key = self._rank(item)
            while index < len(self._items) and self._rank(self._items[index]) < key:
                index += 1
        self._items.insert(index, item)
        self._note_length()
        return True


def event_rank(event: Event) -> tuple[float, ...]:
    """Pop order of the event LIFO: newest first, then most urgent (lowest severity)."""
    return (-event.time_s, float(event.severity))


def event_lifo(*, capacity: int) -> BoundedLifo[Event]:
    """The non-nominal event LIFO: newest first, then by priority (severity)."""
    return BoundedLifo("events", capacity=capacity, rank=event_rank)
