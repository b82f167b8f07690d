"""Finite state machines as data: a transition table validated when built.

A ``TransitionTable`` is plain data — states, and transitions ``(source, trigger) ->
target`` with an optional guard and action *named* in the table. Building it checks the
graph: exactly one initial state, every state reachable from it, no trap (from every
state the initial state or a final state stays reachable), no unknown state in a
transition, no transition shadowed by an unguarded one before it. ``StateMachine`` then
wires the guard and action names to callables given explicitly in two dictionaries;
a name in the table without a callable, or a callable that no transition names, is an
error at construction (a misspelt name never goes silently unused).

Both render to Mermaid (``to_mermaid``) and Graphviz DOT (``to_dot``) text, which is how
``docs/fsm.md`` shows the pilot's reaction FSM (``PILOT_TABLE`` below).

>>> table = TransitionTable(
...     states=[State("OFF", initial=True), State("ON")],
...     transitions=[Transition("OFF", "press", "ON"), Transition("ON", "press", "OFF")],
... )
>>> machine: StateMachine[None] = StateMachine(table, guards={}, actions={})
>>> machine.fire("press", None).target
'ON'
>>> machine.state
'ON'
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

C = TypeVar("C")


class TableError(ValueError):
    """A transition table that does not describe a valid state machine."""


@dataclass(frozen=True, slots=True)
class State:
    """One state; ``final`` states may have no way out (none in the pilot's table)."""

    name: str
    description: str = ""
    initial: bool = False
    final: bool = False


@dataclass(frozen=True, slots=True)
class Transition:
    """``source --trigger [guard] / action--> target``; guard and action are names."""

    source: str
    trigger: str
    target: str
    guard: str | None = None
    action: str | None = None

    def label(self) -> str:
        text = self.trigger
        if self.guard:
            text += f" [{self.guard}]"
        if self.action:
            text += f" / {self.action}"
        return text


class TransitionTable:
    """A validated transition table. Raises ``TableError`` when the graph is wrong."""

    def __init__(self, *, states: Sequence[State], transitions: Sequence[Transition]) -> None:
        self.states: tuple[State, ...] = tuple(states)
        self.transitions: tuple[Transition, ...] = tuple(transitions)
        self._by_name = {s.name: s for s in self.states}
        self._validate()
        self.initial: str = next(s.name for s in self.states if s.initial)
        self._outgoing: dict[tuple[str, str], tuple[Transition, ...]] = {}
        for t in self.transitions:
            key = (t.source, t.trigger)
            self._outgoing[key] = (*self._outgoing.get(key, ()), t)

    # --- queries ------------------------------------------------------------------------
    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def triggers(self) -> tuple[str, ...]:
        """Every trigger, in order of first appearance."""
        return tuple(dict.fromkeys(t.trigger for t in self.transitions))

    def candidates(self, state: str, trigger: str) -> tuple[Transition, ...]:
        """Transitions for ``trigger`` out of ``state``, in table order."""
        return self._outgoing.get((state, trigger), ())

    def guard_names(self) -> set[str]:
        return {t.guard for t in self.transitions if t.guard}

    def action_names(self) -> set[str]:
        return {t.action for t in self.transitions if t.action}

    def reachable_from(self, start: str) -> set[str]:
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
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise TableError(f"duplicate states: {duplicates}")
        initials = [s.name for s in self.states if s.initial]
        if len(initials) != 1:
            raise TableError(f"exactly one initial state is required, got {initials or 'none'}")
        for t in self.transitions:
            for end in (t.source, t.target):
                if end not in self._by_name:
                    raise TableError(
                        f"transition {t.source} --{t.trigger}--> {t.target}: unknown state {end!r}"
                    )
        self._check_shadowing()
        initial = initials[0]
        unreachable = [n for n in names if n not in self.reachable_from(initial)]
        if unreachable:
            raise TableError(f"states unreachable from {initial}: {unreachable}")
        exits = {initial} | {s.name for s in self.states if s.final}
        traps = [n for n in names if not (self.reachable_from(n) & exits)]
        if traps:
            raise TableError(
                f"trap states (neither {initial} nor a final state is reachable): {traps}"
            )

    def _check_shadowing(self) -> None:
        seen_unguarded: dict[tuple[str, str], Transition] = {}
        for t in self.transitions:
            key = (t.source, t.trigger)
            if key in seen_unguarded:
                first = seen_unguarded[key]
                raise TableError(
                    f"{t.source} --{t.trigger}--> {t.target} can never fire: the unguarded "
                    f"{first.source} --{first.trigger}--> {first.target} comes before it"
                )
            if t.guard is None:
                seen_unguarded[key] = t

    # --- rendering ----------------------------------------------------------------------
    def to_mermaid(self) -> str:
        """Mermaid ``stateDiagram-v2`` text (parallel edges merged into one label)."""
        lines = ["stateDiagram-v2", f"    [*] --> {self.initial}"]
        for s in self.states:
            if s.description:
                lines.append(f"    {s.name} : {s.name} — {s.description}")
        for (source, target), labels in self._edges().items():
            lines.append(f"    {source} --> {target} : {'<br/>'.join(labels)}")
        for s in self.states:
            if s.final:
                lines.append(f"    {s.name} --> [*]")
        return "\n".join(lines) + "\n"

    def to_dot(self) -> str:
        """Graphviz DOT text (parallel edges merged into one label)."""
        lines = ["digraph fsm {", "    rankdir=LR;", "    node [shape=box, style=rounded];"]
        lines.append('    __start [shape=point, label=""];')
        lines.append(f"    __start -> {self.initial};")
        for s in self.states:
            shape = ", peripheries=2" if s.final else ""
            lines.append(f'    {s.name} [label="{s.name}"{shape}];')
        for (source, target), labels in self._edges().items():
            label = "\\n".join(labels).replace('"', '\\"')
            lines.append(f'    {source} -> {target} [label="{label}"];')
        lines.append("}")
        return "\n".join(lines) + "\n"

    def _edges(self) -> dict[tuple[str, str], list[str]]:
        edges: dict[tuple[str, str], list[str]] = {}
        for t in self.transitions:
            edges.setdefault((t.source, t.target), []).append(t.label())
        return edges


class StateMachine(Generic[C]):
    """Runs a ``TransitionTable`` with guards and actions wired explicitly by name.

    Guards are ``Callable[[C], bool]``, actions ``Callable[[C], None]``, where ``C`` is
    the payload passed to ``fire`` (the event being reacted to, for the pilot). An action
    runs before the state changes; firing from inside an action is refused.
    """

    def __init__(
        self,
        table: TransitionTable,
        *,
        guards: Mapping[str, Callable[[C], bool]],
        actions: Mapping[str, Callable[[C], None]],
    ) -> None:
        _check_wiring("guard", table.guard_names(), guards)
        _check_wiring("action", table.action_names(), actions)
        self.table = table
        self._guards = dict(guards)
        self._actions = dict(actions)
        self.state = table.initial
        self._firing = False

    def can_fire(self, trigger: str) -> bool:
        """Whether some transition for ``trigger`` leaves the current state (guards aside)."""
        return bool(self.table.candidates(self.state, trigger))

    def fire(self, trigger: str, payload: C) -> Transition | None:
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


# --- the pilot's reaction FSM -----------------------------------------------------------

DISARMED = "DISARMED"
IDLE = "IDLE"
DRIVING = "DRIVING"
AVOIDING = "AVOIDING"
RECOVERING = "RECOVERING"
COOLING = "COOLING"
SAFE_STOP = "SAFE_STOP"

PILOT_STATES: tuple[State, ...] = (
    State(DISARMED, "drives disabled, nothing runs", initial=True),
    State(IDLE, "armed, holding still: nothing queued, held, or a command failed"),
    State(DRIVING, "executing a planner command (MOVE_TO, FOLLOW, BORDER, REACH, CLIMB)"),
    State(AVOIDING, "executing the avoidance manoeuvre inserted in front of the command"),
    State(RECOVERING, "executing a monitor's recovery (back down after a large tilt)"),
    State(COOLING, "paused, drives enabled at zero speed, until the motors cool"),
    State(
        SAFE_STOP,
        "drives disabled after a silent/faulty node; only disarm leaves, or every silent "
        "node answering again within silent_resume_s",
    ),
)

# Which dispatch trigger leads to which state: the state always names the kind of the
# item at the front of the active command queue.
DISPATCH_TRIGGERS: dict[str, str] = {
    "dispatch_planner": DRIVING,
    "dispatch_avoidance": AVOIDING,
    "dispatch_recovery": RECOVERING,
    "dispatch_cooling": COOLING,
}
_RUNNING = (DRIVING, AVOIDING, RECOVERING, COOLING)
_ARMED = (IDLE, *_RUNNING)


def _pilot_transitions() -> list[Transition]:
    t: list[Transition] = [Transition(DISARMED, "arm", IDLE)]
    # Dispatch: start the item at the front of the active queue.
    for source in _ARMED:
        for trigger, target in DISPATCH_TRIGGERS.items():
            t.append(Transition(source, trigger, target, action="start_front"))
    for source in _RUNNING:
        t.append(Transition(source, "queue_empty", IDLE))
        t.append(Transition(source, "hold", IDLE))
    # Non-nominal diagnosis and recovery by queue manipulation.
    for source in (DRIVING, AVOIDING):
        t.append(Transition(source, "obstacle", AVOIDING, action="insert_avoidance"))
    for source in (DRIVING, AVOIDING):
        t.append(
            Transition(
                source, "large_tilt", RECOVERING, guard="tilt_retry_left", action="insert_back_down"
            )
        )
        t.append(Transition(source, "large_tilt", IDLE, action="hold_after_tilt"))
    t.append(Transition(RECOVERING, "large_tilt", IDLE, action="hold_after_tilt"))
    for source in (DRIVING, AVOIDING, RECOVERING):
        t.append(Transition(source, "overtemp", COOLING, action="insert_wait_cool"))
    t.append(Transition(DRIVING, "passed_goal", DRIVING, action="complete_goal_command"))
    for source in _RUNNING:
        t.append(Transition(source, "command_failed", IDLE, action="fail_front"))
    for source in _ARMED:
        t.append(Transition(source, "node_lost", SAFE_STOP, action="safe_stop"))
        t.append(Transition(source, "queue_full", SAFE_STOP, action="safe_stop"))
    # A further cause while stopped is noted (it rules out resuming by itself).
    t.append(Transition(SAFE_STOP, "node_lost", SAFE_STOP, action="note_stop_cause"))
    t.append(Transition(SAFE_STOP, "queue_full", SAFE_STOP, action="note_stop_cause"))
    # A stop caused only by silent nodes that all answer again at once (a few lost
    # frames, not a lost node) resumes; anything else waits for the operator.
    t.append(
        Transition(SAFE_STOP, "node_back", IDLE, guard="silence_was_brief", action="end_safe_stop")
    )
    for source in (*_ARMED, SAFE_STOP):
        t.append(Transition(source, "disarm", DISARMED))
    return t


PILOT_TABLE = TransitionTable(states=PILOT_STATES, transitions=_pilot_transitions())
"""The reaction FSM of ``pilot.piloting.Pilot`` (rendered in ``docs/fsm.md``)."""


if __name__ == "__main__":  # pragma: no cover - documentation helper
    import sys

    fmt = sys.argv[1] if len(sys.argv) > 1 else "mermaid"
    sys.stdout.write(PILOT_TABLE.to_dot() if fmt == "dot" else PILOT_TABLE.to_mermaid())
