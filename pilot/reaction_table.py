"""The pilot's reaction FSM as data: its states, and its transition table.

Dispatch, non-nominal diagnosis and recovery (paper §2) are one table
(``REACTION_TABLE``): triggers come from the dispatcher, the operator and the diagnosed
events (``pilot.types.EventSpec.trigger``); the guards and actions it names are wired in
``pilot.reactions``. ``python -m pilot.reaction_table mermaid|dot`` renders it
(``docs/fsm.md``, ``docs/fsm.dot``).
"""

from __future__ import annotations

import enum

from pilot.fsm import State, Transition, TransitionTable


class ReactionState(enum.Enum):
    """The states of the pilot's reaction FSM."""

    DISARMED = "DISARMED"
    IDLE = "IDLE"
    DRIVING = "DRIVING"
    AVOIDING = "AVOIDING"
    RECOVERING = "RECOVERING"
    COOLING = "COOLING"
    SAFE_STOP = "SAFE_STOP"


DISARMED = ReactionState.DISARMED
IDLE = ReactionState.IDLE
DRIVING = ReactionState.DRIVING
AVOIDING = ReactionState.AVOIDING
RECOVERING = ReactionState.RECOVERING
COOLING = ReactionState.COOLING
SAFE_STOP = ReactionState.SAFE_STOP

REACTION_STATES: tuple[State[ReactionState], ...] = (
    State(DISARMED, "drives disabled, nothing runs", initial=True),
    State(IDLE, "armed, holding still: nothing queued, held, or a command failed"),
    State(DRIVING, "executing a planner command (MOVE_TO, FOLLOW, BORDER, REACH, CLIMB)"),
    State(AVOIDING, "executing the avoidance manoeuvre inserted in front of the command"),
    State(
        RECOVERING,
        "executing a monitor's recovery (back down after a large tilt, escape from a trap)",
    ),
    State(COOLING, "paused, drives enabled at zero speed, until the motors cool"),
    State(
        SAFE_STOP,
        "drives disabled after a silent/faulty node; only disarm leaves, or every silent "
        "node answering again within silent_resume_s",
    ),
)

# Which dispatch trigger leads to which state: the state always names the kind of the
# item at the front of the active command queue.
DISPATCH_TRIGGERS: dict[str, ReactionState] = {
    "dispatch_planner": DRIVING,
    "dispatch_avoidance": AVOIDING,
    "dispatch_recovery": RECOVERING,
    "dispatch_cooling": COOLING,
}
RUNNING: tuple[ReactionState, ...] = (DRIVING, AVOIDING, RECOVERING, COOLING)
"""The states that execute the item at the front of the active queue."""
STOPPED: tuple[ReactionState, ...] = (DISARMED, SAFE_STOP)
"""The states whose output is ``Setpoints.stop()``."""
_ARMED = (IDLE, *RUNNING)


def _transitions() -> list[Transition[ReactionState]]:
    t: list[Transition[ReactionState]] = [Transition(DISARMED, "arm", IDLE)]
    # Dispatch: start the item at the front of the active queue.
    for source in _ARMED:
        for trigger, target in DISPATCH_TRIGGERS.items():
            t.append(Transition(source, trigger, target, action="start_front"))
    for source in RUNNING:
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
    # Boxed in: follow the boundary of the obstacle memory out (a recovery).
    for source in (DRIVING, AVOIDING):
        t.append(Transition(source, "trapped", RECOVERING, action="insert_escape"))
    for source in (DRIVING, AVOIDING, RECOVERING):
        t.append(Transition(source, "overtemp", COOLING, action="insert_wait_cool"))
    t.append(Transition(DRIVING, "passed_goal", DRIVING, action="complete_goal_command"))
    for source in RUNNING:
        t.append(Transition(source, "command_failed", IDLE, action="fail_front"))
    # Driving blind: the mission is held wherever the rover is (even in a safe stop).
    for source in RUNNING:
        t.append(Transition(source, "perception_stale", IDLE, action="hold_blind"))
    for source in (IDLE, SAFE_STOP):
        t.append(Transition(source, "perception_stale", source, action="hold_blind"))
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


REACTION_TABLE = TransitionTable(states=REACTION_STATES, transitions=_transitions())
"""The reaction FSM of ``pilot.layer.PilotingLayer`` (rendered in ``docs/fsm.md``)."""


if __name__ == "__main__":  # pragma: no cover - documentation helper
    import sys

    fmt = sys.argv[1] if len(sys.argv) > 1 else "mermaid"
    sys.stdout.write(REACTION_TABLE.to_dot() if fmt == "dot" else REACTION_TABLE.to_mermaid())
