"""Finite state machines as data: a transition table validated when built.

A ``TransitionTable`` is plain data — states, and transitions ``(source, trigger) ->
target`` with an optional guard and action *named* in the table. Building it checks the
graph: exactly one initial state, every state reachable from it, no trap (from every
state the initial state or a final state stays reachable), no unknown state in a
transition, no transition shadowed by an unguarded one before it. ``StateMachine`` then
wires the guard and action names to callables given explicitly in two dictionaries;
a name in the table without a callable, or a callable that no transition names, is an
error at construction (a misspelt name never goes silently unused).

States are any hashable values — enum members for a real machine (the pilot's
``pilot.reaction_table.ReactionState``), rendered by member name. Both render to Mermaid
(``to_mermaid``) and Graphviz DOT (``to_dot``) text, which is how ``docs/fsm.md`` shows
the pilot's reaction FSM.

>>> class Switch(enum.Enum):
...     OFF = "OFF"
...     ON = "ON"
>>> table = TransitionTable(
...     states=[State(Switch.OFF, initial=True), State(Switch.ON)],
...     transitions=[
...         Transition(Switch.OFF, "press", Switch.ON),
...         Transition(Switch.ON, "press", Switch.OFF),
...     ],
... )
>>> machine: StateMachine[Switch, None] = StateMachine(table, guards={}, actions={})
>>> machine.fire("press", None).target
<Switch.ON: 'ON'>
>>> machine.state
<Switch.ON: 'ON'>
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

S = TypeVar("S", bound=Hashable)
C = TypeVar("C")


def state_name(state: Hashable) -> str:
    """How a state is written in messages and diagrams: an enum member by its name."""
    return state.name if isinstance(state, enum.Enum) else str(state)


class TableError(ValueError):
    """A transition table that does not describe a valid state machine."""


@dataclass(frozen=True, slots=True)
class State(Generic[S]):
    """One state; ``final`` states may have no way out (none in the pilot's table)."""

    name: S
    description: str = ""
    initial: bool = False
    final: bool = False


@dataclass(frozen=True, slots=True)
class Transition(Generic[S]):
    """``source --trigger [guard] / action--> target``; guard and action are names."""

    source: S
    trigger: str
    target: S
    guard: str | None = None
    action: str | None = None

    def label(self) -> str:
        text = self.trigger
        if self.guard:
            text += f" [{self.guard}]"
        if self.action:
            text += f" / {self.action}"
        return text


class TransitionTable(Generic[S]):
    """A validated transition table. Raises ``TableError`` when the graph is wrong."""

    def __init__(self, *, states: Sequence[State[S]], transitions: Sequence[Transition[S]]) -> None:
        self.states: tuple[State[S], ...] = tuple(states)
        self.transitions: tuple[Transition[S], ...] = tuple(transitions)
        self._by_name = {s.name: s for s in self.states}
        self._validate()
        self.initial: S = next(s.name for s in self.states if s.initial)
        self._outgoing: dict[tuple[S, str], tuple[Transition[S], ...]] = {}
        for t in self.transitions:
            key = (t.source, t.trigger)
            self._outgoing[key] = (*self._outgoing.get(key, ()), t)

    # --- queries ------------------------------------------------------------------------
    @property
    def state_names(self) -> tuple[S, ...]:
        return tuple(s.name for s in self.states)

    @property
    def triggers(self) -> tuple[str, ...]:
        """Every trigger, in order of first appearance."""
        return tuple(dict.fromkeys(t.trigger for t in self.transitions))

    def candidates(self, state: S, trigger: str) -> tuple[Transition[S], ...]:
        """Transitions for ``trigger`` out of ``state``, in table order."""
        return self._outgoing.get((state, trigger), ())

    def guard_names(self) -> set[str]:
        return {t.guard for t in self.transitions if t.guard}

    def action_names(self) -> set[str]:
        return {t.action for t in self.transitions if t.action}

    def reachable_from(self, start: S) -> set[S]:
        """States reachable from ``start`` (guards ignored), ``start`` included."""
        seen = {start}
        frontier = [start]
        while frontier:
            here = frontier.pop()
            for t in self.transitions:
                if t.source == here and t.target not in seen:
                    seen.add(t.target)
                    frontier.append(t.target)
        return seen

    # --- validation ---------------------------------------------------------------------
    def _validate(self) -> None:
        names = [s.name for s in self.states]
        if not names:
            raise TableError("a state machine needs at least one state")
        duplicates = sorted({state_name(n) for n in names if names.count(n) > 1})
        if duplicates:
            raise TableError(f"duplicate states: {duplicates}")
        initials = [s.name for s in self.states if s.initial]
        if len(initials) != 1:
            got = [state_name(n) for n in initials] or "none"
            raise TableError(f"exactly one initial state is required, got {got}")
        for t in self.transitions:
            for end in (t.source, t.target):
                if end not in self._by_name:
                    raise TableError(
                        f"transition {state_name(t.source)} --{t.trigger}--> "
                        f"{state_name(t.target)}: unknown state {state_name(end)!r}"
                    )
        self._check_shadowing()
        initial = initials[0]
        unreachable = [state_name(n) for n in names if n not in self.reachable_from(initial)]
        if unreachable:
            raise TableError(f"states unreachable from {state_name(initial)}: {unreachable}")
        exits = {initial} | {s.name for s in self.states if s.final}
        traps = [state_name(n) for n in names if not (self.reachable_from(n) & exits)]
        if traps:
            raise TableError(
                f"trap states (neither {state_name(initial)} nor a final state is reachable): "
                f"{traps}"
            )

    def _check_shadowing(self) -> None:
        seen_unguarded: dict[tuple[S, str], Transition[S]] = {}
        for t in self.transitions:
            key = (t.source, t.trigger)
            if key in seen_unguarded:
                first = seen_unguarded[key]
                raise TableError(
                    f"{state_name(t.source)} --{t.trigger}--> {state_name(t.target)} can never "
                    f"fire: the unguarded {state_name(first.source)} --{first.trigger}--> "
                    f"{state_name(first.target)} comes before it"
                )
            if t.guard is None:
                seen_unguarded[key] = t

    # --- rendering ----------------------------------------------------------------------
    def to_mermaid(self) -> str:
        """Mermaid ``stateDiagram-v2`` text (parallel edges merged into one label)."""
        lines = ["stateDiagram-v2", f"    [*] --> {state_name(self.initial)}"]
        for s in self.states:
            if s.description:
                name = state_name(s.name)
                lines.append(f"    {name} : {name} — {s.description}")
        for (source, target), labels in self._edges().items():
            lines.append(f"    {source} --> {target} : {'<br/>'.join(labels)}")
        for s in self.states:
            if s.final:
                lines.append(f"    {state_name(s.name)} --> [*]")
        return "\n".join(lines) + "\n"

    def to_dot(self) -> str:
        """Graphviz DOT text (parallel edges merged into one label)."""
        lines = ["digraph fsm {", "    rankdir=LR;", "    node [shape=box, style=rounded];"]
        lines.append('    __start [shape=point, label=""];')
        lines.append(f"    __start -> {state_name(self.initial)};")
        for s in self.states:
            shape = ", peripheries=2" if s.final else ""
            name = state_name(s.name)
            lines.append(f'    {name} [label="{name}"{shape}];')
        for (source, target), labels in self._edges().items():
            label = "\\n".join(labels).replace('"', '\\"')
            lines.append(f'    {source} -> {target} [label="{label}"];')
        lines.append("}")
        return "\n".join(lines) + "\n"

    def _edges(self) -> dict[tuple[str, str], list[str]]:
        edges: dict[tuple[str, str], list[str]] = {}
        for t in self.transitions:
            key = (state_name(t.source), state_name(t.target))
            edges.setdefault(key, []).append(t.label())
        return edges


class StateMachine(Generic[S, C]):
    """Runs a ``TransitionTable`` with guards and actions wired explicitly by name.

    Guards are ``Callable[[C], bool]``, actions ``Callable[[C], None]``, where ``C`` is
    the payload passed to ``fire`` (the event being reacted to, for the pilot). An action
    runs before the state changes; firing from inside an action is refused.
    """

    def __init__(
        self,
        table: TransitionTable[S],
        *,
        guards: Mapping[str, Callable[[C], bool]],
        actions: Mapping[str, Callable[[C], None]],
    ) -> None:
        _check_wiring("guard", table.guard_names(), guards)
        _check_wiring("action", table.action_names(), actions)
        self.table = table
        self._guards = dict(guards)
        self._actions = dict(actions)
        self.state: S = table.initial
        self._firing = False

    def can_fire(self, trigger: str) -> bool:
        """Whether some transition for ``trigger`` leaves the current state (guards aside)."""
        return bool(self.table.candidates(self.state, trigger))

    def fire(self, trigger: str, payload: C) -> Transition[S] | None:
        """Take the first transition whose guard holds; None when the trigger is ignored."""
        if self._firing:
            raise RuntimeError(f"fire({trigger!r}) from inside an action is not allowed")
        for t in self.table.candidates(self.state, trigger):
            if t.guard is None or self._guards[t.guard](payload):
                if t.action is not None:
                    self._firing = True
                    try:
                        self._actions[t.action](payload)
                    finally:
                        self._firing = False
                self.state = t.target
                return t
        return None

    def reset(self) -> None:
        self.state = self.table.initial


def _check_wiring(what: str, named: set[str], given: Iterable[str]) -> None:
    given = set(given)
    missing = sorted(named - given)
    unused = sorted(given - named)
    if missing:
        raise TableError(f"{what}s named in the table but not wired: {missing}")
    if unused:
        raise TableError(f"{what}s wired but named by no transition: {unused}")
