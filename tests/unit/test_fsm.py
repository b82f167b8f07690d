"""Transition tables as data: validation when built, explicit wiring, firing, rendering."""

from __future__ import annotations

from pathlib import Path

import pytest

from pilot.fsm import State, StateMachine, TableError, Transition, TransitionTable, state_name
from pilot.reaction_table import DISARMED, IDLE, REACTION_TABLE, SAFE_STOP

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_two_initial_states_are_rejected() -> None:
    with pytest.raises(TableError, match="exactly one initial"):
        TransitionTable(
            states=[State("A", initial=True), State("B", initial=True)],
            transitions=[Transition("A", "go", "B"), Transition("B", "go", "A")],
        )


def test_no_initial_state_is_rejected() -> None:
    with pytest.raises(TableError, match="exactly one initial"):
        TransitionTable(states=[State("A")], transitions=[])


def test_an_unreachable_state_is_rejected() -> None:
    with pytest.raises(TableError, match=r"unreachable from A: \['C'\]"):
        TransitionTable(
            states=[State("A", initial=True), State("B"), State("C")],
            transitions=[
                Transition("A", "go", "B"),
                Transition("B", "back", "A"),
                Transition("C", "go", "A"),
            ],
        )


def test_a_trap_state_is_rejected() -> None:
    with pytest.raises(TableError, match=r"trap states .*\['T'\]"):
        TransitionTable(
            states=[State("A", initial=True), State("B"), State("T")],
            transitions=[
                Transition("A", "go", "B"),
                Transition("B", "back", "A"),
                Transition("B", "fall", "T"),
            ],
        )


def test_a_trap_cycle_is_rejected() -> None:
    """Two states that only lead to each other are a trap too."""
    with pytest.raises(TableError, match="trap states"):
        TransitionTable(
            states=[State("A", initial=True), State("X"), State("Y")],
            transitions=[
                Transition("A", "go", "X"),
                Transition("X", "go", "Y"),
                Transition("Y", "go", "X"),
            ],
        )


def test_a_final_state_is_not_a_trap() -> None:
    table = TransitionTable(
        states=[State("A", initial=True), State("END", final=True)],
        transitions=[Transition("A", "finish", "END")],
    )
    assert table.reachable_from("A") == {"A", "END"}


def test_unknown_and_duplicate_states_are_rejected() -> None:
    with pytest.raises(TableError, match="unknown state 'Z'"):
        TransitionTable(states=[State("A", initial=True)], transitions=[Transition("A", "go", "Z")])
    with pytest.raises(TableError, match="duplicate states"):
        TransitionTable(states=[State("A", initial=True), State("A")], transitions=[])


def test_a_transition_shadowed_by_an_unguarded_one_is_rejected() -> None:
    with pytest.raises(TableError, match="can never fire"):
        TransitionTable(
            states=[State("A", initial=True), State("B")],
            transitions=[
                Transition("A", "go", "B"),
                Transition("A", "go", "A", guard="never"),
                Transition("B", "go", "A"),
            ],
        )


def _guarded_table() -> TransitionTable[str]:
    return TransitionTable(
        states=[State("A", initial=True), State("B"), State("C")],
        transitions=[
            Transition("A", "go", "B", guard="to_b", action="log"),
            Transition("A", "go", "C", action="log"),
            Transition("B", "back", "A"),
            Transition("C", "back", "A"),
        ],
    )


def test_wiring_must_name_exactly_the_table_callbacks() -> None:
    table = _guarded_table()
    with pytest.raises(TableError, match=r"not wired: \['log'\]"):
        StateMachine[str, int](table, guards={"to_b": lambda _: True}, actions={})
    with pytest.raises(TableError, match=r"named by no transition: \['on_enter_drivng'\]"):
        StateMachine[str, int](
            table,
            guards={"to_b": lambda _: True},
            actions={"log": lambda _: None, "on_enter_drivng": lambda _: None},
        )


def test_guards_choose_in_table_order_and_actions_run_before_the_change() -> None:
    seen: list[tuple[int, str]] = []
    machine: StateMachine[str, int] = StateMachine(
        _guarded_table(),
        guards={"to_b": lambda payload: payload > 0},
        actions={"log": lambda payload: seen.append((payload, machine.state))},
    )
    t = machine.fire("go", 5)
    assert t is not None
    assert t.target == "B"
    assert machine.state == "B"
    assert machine.fire("go", 5) is None  # ignored: no "go" out of B
    assert machine.state == "B"
    machine.fire("back", 0)
    machine.fire("go", -1)
    assert machine.state == "C"
    assert seen == [(5, "A"), (-1, "A")]


def test_firing_from_inside_an_action_is_refused() -> None:
    table = TransitionTable(
        states=[State("A", initial=True), State("B")],
        transitions=[Transition("A", "go", "B", action="again"), Transition("B", "go", "A")],
    )
    holder: list[StateMachine[str, None]] = []

    def again(_: None) -> None:
        holder[0].fire("go", None)

    machine: StateMachine[str, None] = StateMachine(table, guards={}, actions={"again": again})
    holder.append(machine)
    with pytest.raises(RuntimeError, match="inside an action"):
        machine.fire("go", None)


def test_the_pilot_table_is_valid_and_every_state_can_be_disarmed() -> None:
    assert REACTION_TABLE.initial == DISARMED
    for state in REACTION_TABLE.state_names:
        if state != DISARMED:
            targets = {t.target for t in REACTION_TABLE.candidates(state, "disarm")}
            assert targets == {DISARMED}, state


def test_only_disarm_or_a_brief_silence_over_leaves_safe_stop() -> None:
    leaving = {
        (t.trigger, t.guard, t.target)
        for t in REACTION_TABLE.transitions
        if t.source == SAFE_STOP and t.target != SAFE_STOP
    }
    assert leaving == {("disarm", None, DISARMED), ("node_back", "silence_was_brief", IDLE)}


def test_the_renderings_name_every_state_and_transition() -> None:
    mermaid = REACTION_TABLE.to_mermaid()
    dot = REACTION_TABLE.to_dot()
    assert mermaid.startswith("stateDiagram-v2\n    [*] --> DISARMED\n")
    for state in map(state_name, REACTION_TABLE.state_names):
        assert f"{state} -->" in mermaid or f"--> {state}" in mermaid
        assert f"{state} [label=" in dot
    for t in REACTION_TABLE.transitions:
        assert t.label() in mermaid
        assert t.label() in dot


def test_the_docs_show_the_current_table() -> None:
    """docs/fsm.md and docs/fsm.dot are generated from REACTION_TABLE; they must not drift
    (regenerate with ``python -m pilot.reaction_table mermaid|dot`` after changing the table)."""
    assert REACTION_TABLE.to_mermaid() in (DOCS / "fsm.md").read_text()
    assert (DOCS / "fsm.dot").read_text() == REACTION_TABLE.to_dot()
