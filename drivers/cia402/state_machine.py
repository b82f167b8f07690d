"""The CiA 402 power state machine (CiA 402-2 §6.3), as data both sides share.

``decode_statusword`` gives the state a statusword says (the masks are the ``canopen``
library's ``State402.SW_MASK``); ``decode_controlword`` the device control command a
controlword carries; ``TRANSITIONS`` is the drive's table (state, command) -> state,
validated when this module is imported; ``controlword_toward`` is the pilot's side: the
controlword that takes a drive one transition toward the power it wants.

>>> decode_statusword(0x0237) is State.OPERATION_ENABLED
True
>>> hex(controlword_toward(State.SWITCH_ON_DISABLED, want_power=True))
'0x6'
"""

from __future__ import annotations

import enum
from collections.abc import Mapping

from canopen.profiles.p402 import State402

from drivers.cia402.objects import (
    CW_ENABLE_OPERATION,
    CW_ENABLE_VOLTAGE,
    CW_FAULT_RESET,
    CW_QUICK_STOP,
    CW_SWITCH_ON,
)


class State(enum.Enum):
    """The states of CiA 402 §6.3.2 (values: the names the ``canopen`` library uses)."""

    NOT_READY_TO_SWITCH_ON = "NOT READY TO SWITCH ON"
    SWITCH_ON_DISABLED = "SWITCH ON DISABLED"
    READY_TO_SWITCH_ON = "READY TO SWITCH ON"
    SWITCHED_ON = "SWITCHED ON"
    OPERATION_ENABLED = "OPERATION ENABLED"
    QUICK_STOP_ACTIVE = "QUICK STOP ACTIVE"
    FAULT_REACTION_ACTIVE = "FAULT REACTION ACTIVE"
    FAULT = "FAULT"

    @property
    def powered(self) -> bool:
        """Whether the power stage drives the motor (torque available)."""
        return self in (State.OPERATION_ENABLED, State.QUICK_STOP_ACTIVE)

    @property
    def faulty(self) -> bool:
        return self in (State.FAULT, State.FAULT_REACTION_ACTIVE)


class Command(enum.Enum):
    """Device control commands (CiA 402 Table 30) a controlword carries."""

    SHUTDOWN = "shutdown"
    SWITCH_ON = "switch on"
    SWITCH_ON_AND_ENABLE = "switch on + enable operation"
    DISABLE_VOLTAGE = "disable voltage"
    QUICK_STOP = "quick stop"
    DISABLE_OPERATION = "disable operation"
    ENABLE_OPERATION = "enable operation"
    FAULT_RESET = "fault reset"


COMMAND_WORDS: Mapping[Command, int] = {
    Command.SHUTDOWN: CW_QUICK_STOP | CW_ENABLE_VOLTAGE,
    Command.SWITCH_ON: CW_QUICK_STOP | CW_ENABLE_VOLTAGE | CW_SWITCH_ON,
    Command.SWITCH_ON_AND_ENABLE: CW_ENABLE_OPERATION
    | CW_QUICK_STOP
    | CW_ENABLE_VOLTAGE
    | CW_SWITCH_ON,
    Command.DISABLE_VOLTAGE: 0x0000,
    Command.QUICK_STOP: CW_ENABLE_VOLTAGE,
    Command.DISABLE_OPERATION: CW_QUICK_STOP | CW_ENABLE_VOLTAGE | CW_SWITCH_ON,
    Command.ENABLE_OPERATION: CW_ENABLE_OPERATION
    | CW_QUICK_STOP
    | CW_ENABLE_VOLTAGE
    | CW_SWITCH_ON,
    Command.FAULT_RESET: CW_FAULT_RESET,
}
"""The controlword (low byte) of each command; FAULT_RESET acts on its rising edge."""

S, C = State, Command
TRANSITIONS: Mapping[tuple[State, Command], State] = {
    (S.SWITCH_ON_DISABLED, C.SHUTDOWN): S.READY_TO_SWITCH_ON,  # 2
    (S.READY_TO_SWITCH_ON, C.SWITCH_ON): S.SWITCHED_ON,  # 3
    (S.READY_TO_SWITCH_ON, C.SWITCH_ON_AND_ENABLE): S.OPERATION_ENABLED,  # 3 + 4
    (S.SWITCHED_ON, C.ENABLE_OPERATION): S.OPERATION_ENABLED,  # 4
    (S.SWITCHED_ON, C.SWITCH_ON_AND_ENABLE): S.OPERATION_ENABLED,  # 4
    (S.OPERATION_ENABLED, C.DISABLE_OPERATION): S.SWITCHED_ON,  # 5
    (S.OPERATION_ENABLED, C.SWITCH_ON): S.SWITCHED_ON,  # 5
    (S.SWITCHED_ON, C.SHUTDOWN): S.READY_TO_SWITCH_ON,  # 6
    (S.READY_TO_SWITCH_ON, C.DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,  # 7
    (S.READY_TO_SWITCH_ON, C.QUICK_STOP): S.SWITCH_ON_DISABLED,  # 7
    (S.OPERATION_ENABLED, C.SHUTDOWN): S.READY_TO_SWITCH_ON,  # 8
    (S.OPERATION_ENABLED, C.DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,  # 9
    (S.SWITCHED_ON, C.DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,  # 10
    (S.SWITCHED_ON, C.QUICK_STOP): S.SWITCH_ON_DISABLED,  # 10
    (S.OPERATION_ENABLED, C.QUICK_STOP): S.QUICK_STOP_ACTIVE,  # 11
    (S.QUICK_STOP_ACTIVE, C.DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,  # 12
    (S.FAULT, C.FAULT_RESET): S.SWITCH_ON_DISABLED,  # 15
}
"""The commanded transitions (CiA 402 numbers in the comments). The automatic ones are the
drive's own: 0/1 at power-up (-> SWITCH ON DISABLED), 12 when a quick stop with option
code 1 or 2 has stopped the motor, 13/14 on a fault (-> FAULT REACTION ACTIVE -> FAULT)."""


def _validate(table: Mapping[tuple[State, Command], State]) -> None:
    reached = {State.SWITCH_ON_DISABLED}
    changed = True
    while changed:
        changed = False
        for (source, _), target in table.items():
            if source in reached and target not in reached:
                reached.add(target)
                changed = True
    automatic = {State.NOT_READY_TO_SWITCH_ON, State.FAULT_REACTION_ACTIVE, State.FAULT}
    missing = set(State) - reached - automatic
    if missing:
        raise ValueError(f"402 states unreachable by command: {sorted(s.name for s in missing)}")
    if State.OPERATION_ENABLED not in reached:
        raise ValueError("OPERATION ENABLED is unreachable")


_validate(TRANSITIONS)


def decode_statusword(statusword: int) -> State:
    """The state a statusword shows (CiA 402 Table 31); NOT READY for none that fits."""
    for state in State:
        mask, value = State402.SW_MASK[state.value]
        if statusword & mask == value:
            return state
    return State.NOT_READY_TO_SWITCH_ON


def decode_controlword(controlword: int, *, previous: int) -> Command | None:
    """The command in ``controlword`` (``previous``: the one before, for the reset edge)."""
    if controlword & CW_FAULT_RESET and not previous & CW_FAULT_RESET:
        return Command.FAULT_RESET
    if not controlword & CW_ENABLE_VOLTAGE:
        return Command.DISABLE_VOLTAGE
    if not controlword & CW_QUICK_STOP:
        return Command.QUICK_STOP
    if not controlword & CW_SWITCH_ON:
        return Command.SHUTDOWN
    if controlword & CW_ENABLE_OPERATION:
        return Command.ENABLE_OPERATION
    return Command.SWITCH_ON


def apply(state: State, command: Command | None) -> State:
    """The drive's state after ``command`` (unchanged when the table has no transition).

    ENABLE_OPERATION from READY TO SWITCH ON is transitions 3 + 4 in one step.
    """
    if command is None:
        return state
    if command is Command.ENABLE_OPERATION and state is State.READY_TO_SWITCH_ON:
        command = Command.SWITCH_ON_AND_ENABLE
    return TRANSITIONS.get((state, command), state)


def controlword_toward(state: State, *, want_power: bool, reset_fault: bool = False) -> int:
    """The pilot's next controlword for a drive in ``state``.

    ``want_power``: toward OPERATION ENABLED (shutdown, then switch on + enable operation,
    transitions 3 + 4 in one step, so a drive ready to switch on is powered at the next
    SYNC); otherwise toward READY TO SWITCH ON (power stage off, the motor
    coasts). A drive in FAULT gets a fault reset only with ``reset_fault`` (the operator's
    re-arm), else it stays in FAULT with voltage disabled. A quick stop that the drive
    holds (option codes 5..8) is left through SWITCH ON DISABLED.
    """
    if state is State.FAULT:
        return COMMAND_WORDS[Command.FAULT_RESET] if reset_fault else 0
    if state in (State.FAULT_REACTION_ACTIVE, State.NOT_READY_TO_SWITCH_ON):
        return 0
    if state is State.QUICK_STOP_ACTIVE:
        return COMMAND_WORDS[Command.DISABLE_VOLTAGE]
    if not want_power:
        return COMMAND_WORDS[Command.SHUTDOWN]
    if state is State.SWITCH_ON_DISABLED:
        return COMMAND_WORDS[Command.SHUTDOWN]
    return COMMAND_WORDS[Command.ENABLE_OPERATION]


def expected_after(state: State, controlword: int, *, previous: int) -> State:
    """The state the pilot expects a drive in ``state`` to report after ``controlword``."""
    return apply(state, decode_controlword(controlword, previous=previous))
