"""Bounded FIFO / LIFO and the paper's manipulation procedures (add, insert, delete, modify)."""

from __future__ import annotations

import doctest
import types

import pytest
from hypothesis import given
from hypothesis import strategies as st

import pilot.avoidance.rules
import pilot.fsm
import pilot.queues
from pilot.queues import BoundedFifo, BoundedLifo, event_lifo
from pilot.types import Event, EventSpec, Severity


def ev(kind: str, severity: Severity, time_s: float) -> Event:
    return EventSpec(f"test.{kind}", severity, "an event for the test").make(time_s, kind)


def test_fifo_pops_in_order_of_addition() -> None:
    q: BoundedFifo[int] = BoundedFifo("q", capacity=4)
    for i in range(3):
        assert q.add(i)
    assert list(q) == [0, 1, 2]
    assert [q.pop(), q.pop(), q.pop(), q.pop()] == [0, 1, 2, None]


def test_fifo_refuses_when_full_counts_and_reports_once() -> None:
    q: BoundedFifo[str] = BoundedFifo("commands", capacity=2)
    assert q.add("a")
    assert q.add("b")
    assert not q.add("c")
    assert not q.add("d")
    assert list(q) == ["a", "b"]  # the pending commands are kept
    assert q.overflow_count == 2
    (event,) = q.overflow_events(now_s=3.0)
    assert event.kind == "queue.overflow"
    assert event.severity is Severity.ERROR
    assert event.data["queue"] == "commands"
    assert event.data["dropped"] == 2
    assert event.time_s == 3.0
    assert q.overflow_events(now_s=4.0) == []  # reported once
    assert q.overflow_count == 2  # the counter is telemetry, never reset


def test_recovery_inserted_in_front_of_the_current_command() -> None:
    q: BoundedFifo[str] = BoundedFifo("commands", capacity=5)
    q.extend(["MOVE_TO 1", "MOVE_TO 2"])
    assert q.insert(0, ["TURN right", "TURN left"])
    assert list(q) == ["TURN right", "TURN left", "MOVE_TO 1", "MOVE_TO 2"]
    assert q.high_water == 4


def test_insert_is_all_or_nothing() -> None:
    q: BoundedFifo[str] = BoundedFifo("commands", capacity=3)
    q.extend(["a", "b"])
    assert not q.insert(0, ["x", "y"])
    assert list(q) == ["a", "b"]
    assert q.overflow_count == 2


def test_delete_and_delete_where_and_modify() -> None:
    q: BoundedFifo[str] = BoundedFifo("commands", capacity=8)
    q.extend(["turn1", "turn2", "MOVE_TO 1", "MOVE_TO 2"])
    assert q.delete_where(lambda c: c.startswith("turn")) == ["turn1", "turn2"]
    assert q.modify(1, lambda c: c + " fast") == "MOVE_TO 2 fast"
    assert q.delete(0) == "MOVE_TO 1"
    assert list(q) == ["MOVE_TO 2 fast"]
    assert q.index_of(lambda c: c.endswith("fast")) == 0
    assert q.index_of(lambda c: c == "nothing") is None


@pytest.mark.parametrize("index", [5, -6])
def test_out_of_range_manipulations_raise_and_change_nothing(index: int) -> None:
    q: BoundedFifo[int] = BoundedFifo("q", capacity=8)
    q.extend(range(5))
    with pytest.raises(IndexError):
        q.delete(index)
    with pytest.raises(IndexError):
        q.modify(index, lambda x: x)
    with pytest.raises(IndexError):
        q.insert(7, [9])
    assert list(q) == [0, 1, 2, 3, 4]


def test_capacity_must_be_positive() -> None:
    with pytest.raises(ValueError, match="capacity"):
        BoundedFifo[int]("q", capacity=0)


def test_lifo_pops_newest_first_and_drops_the_oldest_when_full() -> None:
    q: BoundedLifo[int] = BoundedLifo("events", capacity=3)
    for i in range(5):
        assert q.add(i)
    assert list(q) == [4, 3, 2]  # 0 and 1, the oldest, were dropped
    assert q.overflow_count == 2
    (event,) = q.overflow_events(now_s=1.0)
    assert event.data == {"queue": "events", "dropped": 2, "total": 2, "item": "1"}


def test_event_lifo_newest_first_then_priority() -> None:
    q = event_lifo(capacity=10)
    q.add(ev("old_critical", Severity.CRITICAL, 1.0))
    q.add(ev("obstacle", Severity.WARNING, 2.0))
    q.add(ev("tilt", Severity.CRITICAL, 2.0))
    q.add(ev("passed", Severity.NOTICE, 2.0))
    q.add(ev("node", Severity.CRITICAL, 2.0))
    kinds = [e.message for e in q.drain()]
    # Newest cycle first; within it by severity; equal severity: the last pushed first.
    assert kinds == ["node", "tilt", "obstacle", "passed", "old_critical"]


def test_lifo_insert_delete_modify_work_in_pop_order() -> None:
    q: BoundedLifo[str] = BoundedLifo("stack", capacity=5)
    for item in ("a", "b", "c"):
        q.add(item)
    assert q.insert(1, ["x"])
    assert list(q) == ["c", "x", "b", "a"]
    q.modify(0, str.upper)
    assert q.delete(-1) == "a"
    assert list(q) == ["C", "x", "b"]


@given(
    st.lists(
        st.one_of(
            st.tuples(st.just("add"), st.integers(0, 99)),
            st.tuples(st.just("insert"), st.integers(0, 99)),
            st.tuples(st.just("pop"), st.just(0)),
            st.tuples(st.just("delete"), st.integers(0, 10)),
        ),
        max_size=60,
    ),
    st.integers(1, 6),
)
def test_fifo_behaves_like_a_capped_list(ops: list[tuple[str, int]], capacity: int) -> None:
    """Model check: every procedure against a plain list with the documented policy."""
    q: BoundedFifo[int] = BoundedFifo("q", capacity=capacity)
    model: list[int] = []
    refused = 0
    for op, value in ops:
        if op == "add":
            if len(model) < capacity:
                model.append(value)
            else:
                refused += 1
            q.add(value)
        elif op == "insert":
            if len(model) < capacity:
                model.insert(0, value)
            else:
                refused += 1
            q.insert(0, [value])
        elif op == "pop":
            assert q.pop() == (model.pop(0) if model else None)
        elif value < len(model):
            assert q.delete(value) == model.pop(value)
        assert list(q) == model
        assert len(q) <= capacity
    assert q.overflow_count == refused


@pytest.mark.parametrize("module", [pilot.queues, pilot.fsm, pilot.avoidance.rules])
def test_docstring_examples_run(module: types.ModuleType) -> None:
    result = doctest.testmod(module)
    assert result.attempted > 0
    assert result.failed == 0
