"""The MAVLink standard modes protocol: AVAILABLE_MODES, CURRENT_MODE, AVAILABLE_MODES_MONITOR.

A generic ground station names the rover's modes from these messages instead of from a
table of ArduPilot's numbers. The pilot's modes, their custom numbers (ArduPilot
Rover's, which MAVProxy's names need) and the standard modes they are:

| mode | custom_mode | standard_mode |
|---|---|---|
| HOLD | 4 | MAV_STANDARD_MODE_POSITION_HOLD (stopped where it is) |
| AUTO | 10 | MAV_STANDARD_MODE_MISSION |
| GUIDED | 15 | MAV_STANDARD_MODE_NON_STANDARD (no standard mode drives to a target) |

The messages are in MAVLink's development dialect (pymavlink 2.4.50), not yet in common:
they are built with that dialect's classes and sent through the endpoint's encoder (a
message packs itself with its own id and CRC). AVAILABLE_MODES answers
MAV_CMD_REQUEST_MESSAGE (p1 435, p2 the mode index from 1, 0 for all); the set of modes
never changes, so AVAILABLE_MODES_MONITOR's ``seq`` is constant.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import development

from pilot.outputs import Mode

MSG_ID_AVAILABLE_MODES: int = development.MAVLINK_MSG_ID_AVAILABLE_MODES
MSG_ID_CURRENT_MODE: int = development.MAVLINK_MSG_ID_CURRENT_MODE
MSG_ID_AVAILABLE_MODES_MONITOR: int = development.MAVLINK_MSG_ID_AVAILABLE_MODES_MONITOR

CUSTOM_MODE: dict[Mode, int] = {Mode.HOLD: 4, Mode.AUTO: 10, Mode.GUIDED: 15}
STANDARD_MODE: dict[Mode, int] = {
    Mode.HOLD: development.MAV_STANDARD_MODE_POSITION_HOLD,
    Mode.AUTO: development.MAV_STANDARD_MODE_MISSION,
    Mode.GUIDED: development.MAV_STANDARD_MODE_NON_STANDARD,
}
MODES: tuple[Mode, ...] = (Mode.HOLD, Mode.AUTO, Mode.GUIDED)
"""The modes in the order AVAILABLE_MODES numbers them (mode_index from 1)."""
MONITOR_SEQ = 1


def available_modes(index: int) -> Any:
    """AVAILABLE_MODES for mode ``index`` (1-based); IndexError outside 1..len(MODES)."""
    if not 1 <= index <= len(MODES):
        raise IndexError(f"no mode {index}: modes are 1..{len(MODES)}")
    mode = MODES[index - 1]
    return development.MAVLink_available_modes_message(
        len(MODES), index, STANDARD_MODE[mode], CUSTOM_MODE[mode], 0, mode.value.encode()
    )


def current_mode(mode: Mode) -> Any:
    """CURRENT_MODE for the mode in force (no mode change is ever pending)."""
    return development.MAVLink_current_mode_message(
        STANDARD_MODE[mode], CUSTOM_MODE[mode], CUSTOM_MODE[mode]
    )


def available_modes_monitor() -> Any:
    return development.MAVLink_available_modes_monitor_message(MONITOR_SEQ)
