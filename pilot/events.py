"""Every event the piloting layer emits, declared once (F Prime style).

Each kind is an ``pilot.types.EventSpec`` named ``component.kind``; the components list
the specs they emit in ``EMITS``. A spec with a ``trigger`` is non-nominal: its events go
through the event LIFO and the reaction FSM fires that trigger (``pilot.reactions``);
the others are reports that go straight to the cycle's output. ``docs/telemetry.md``
lists them all with the other layers' (``drivers.events``, ``gateway.events``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from pilot.types import EventSpec, PayloadEventSpec, Severity


@dataclass(frozen=True, slots=True)
class ObstacleSighting:
    """What obstacle detection saw in one elevation map: the payload of
    ``OBSTACLE_DETECTED`` that the avoidance expert system decides on.

    ``occupancy`` has the nine cell labels (``pilot.avoidance.grid.CELLS``);
    ``very_close``: the nearest obstacle that counts is within
    ``AvoidanceParams.very_close_m``; ``nearest_m`` its distance from the grid's near
    edge (None: unknown); ``map_cycle`` the SYNC counter of the map's frame.
    """

    occupancy: Mapping[str, bool]
    very_close: bool
    nearest_m: float | None
    map_cycle: int


# --- queues -------------------------------------------------------------------------------
QUEUE_OVERFLOW = EventSpec(
    "queue.overflow",
    Severity.ERROR,
    "a bounded queue was full: the item named in the data was dropped",
)

# --- perception, obstacle detection and avoidance ----------------------------------------
FRAME_SKIPPED = EventSpec(
    "perception.frame_skipped",
    Severity.WARNING,
    "the elevation mapper refused a stereo frame (the reason is in the message)",
)
PERCEPTION_STALE = EventSpec(
    "perception.stale",
    Severity.WARNING,
    "driving with no new elevation map for longer than PilotParams.max_map_age_s",
    trigger="perception_stale",
)
PERCEPTION_RESTORED = EventSpec(
    "perception.restored",
    Severity.NOTICE,
    "elevation maps arrive again after perception.stale; the operator resumes",
)
OBSTACLE_DETECTED = PayloadEventSpec(
    "obstacle.detected",
    Severity.WARNING,
    "a new elevation map has at least one occupied cell",
    trigger="obstacle",
    payload_type=ObstacleSighting,
)
AVOIDANCE_PLANNED = EventSpec(
    "avoidance.planned",
    Severity.NOTICE,
    "the avoidance expert system chose a manoeuvre (rule, action, selected cell)",
)

# --- monitors -----------------------------------------------------------------------------
LARGE_TILT = EventSpec(
    "tilt.large",
    Severity.CRITICAL,
    "roll or pitch exceeded the tilt limit",
    trigger="large_tilt",
)
TILT_CLEARED = EventSpec("tilt.cleared", Severity.INFO, "roll and pitch back under the limit")
MOTOR_OVERTEMP = EventSpec(
    "motor.overtemp",
    Severity.WARNING,
    "a wheel motor's winding temperature exceeded the hot limit",
    trigger="overtemp",
)
MOTOR_COOLED = EventSpec(
    "motor.cooled",
    Severity.INFO,
    "every wheel motor cooled below the resume temperature",
)
PASSED_GOAL = EventSpec(
    "goal.passed",
    Severity.NOTICE,
    "the goal of the current command fell behind the rover within the passed-goal radius",
    trigger="passed_goal",
)
TRAP_DETECTED = EventSpec(
    "trap.detected",
    Severity.WARNING,
    "over the last window of path driven the rover got hardly nearer its goal (boxed in)",
    trigger="trapped",
)
NODE_SILENT = EventSpec(
    "node.silent",
    Severity.CRITICAL,
    "a CAN node stopped answering SYNC",
    trigger="node_lost",
)
NODE_FAULT = EventSpec(
    "node.fault",
    Severity.CRITICAL,
    "a CAN node reported a fault",
    trigger="node_lost",
)
NODE_RECOVERED = EventSpec(
    "node.recovered",
    Severity.INFO,
    "a silent or faulty node is OK again (ends a safe stop only after a brief silence)",
    trigger="node_back",
)
STEERING_JAM = EventSpec(
    "steering.jammed",
    Severity.CRITICAL,
    "a steering drive stayed away from its commanded angle",
    trigger="node_lost",
)
DRIVES_DISOBEY = EventSpec(
    "drive.disobeyed",
    Severity.CRITICAL,
    "a drive moved against its command (sign or size beyond the drive model's lag)",
    trigger="node_lost",
)

# --- the position estimator (docs/estimator.md §9) ---------------------------------------
ENCODER_STUCK = EventSpec(
    "estimator.encoder_stuck",
    Severity.WARNING,
    "a wheel encoder rolls far less than the others: excluded from the odometry",
)
ENCODER_RECOVERED = EventSpec(
    "estimator.encoder_recovered",
    Severity.NOTICE,
    "an excluded encoder agrees with the others again: included",
)
ODOMETRY_DEGRADED = EventSpec(
    "estimator.odometry_degraded",
    Severity.ERROR,
    "fewer usable encoders than the estimator needs: the distance is a guess, so stop",
    trigger="node_lost",
)
ODOMETRY_RESTORED = EventSpec(
    "estimator.odometry_restored",
    Severity.NOTICE,
    "enough usable encoders again",
)
IMU_LOST = EventSpec(
    "estimator.imu_lost",
    Severity.WARNING,
    "the IMU is invalid: heading from odometry only, tilt frozen",
)
IMU_RESTORED = EventSpec("estimator.imu_restored", Severity.NOTICE, "IMU readings usable again")
GYRO_BIAS_REACQUIRED = EventSpec(
    "estimator.gyro_bias_reacquired",
    Severity.WARNING,
    "the gyro disagreed with the odometry long enough: its bias was measured again",
)

# --- commands and the mission -------------------------------------------------------------
COMMAND_STARTED = EventSpec("command.started", Severity.INFO, "a queued command was started")
COMMAND_DONE = EventSpec("command.done", Severity.INFO, "a queued command verified done")
COMMAND_FAILED = EventSpec(
    "command.failed",
    Severity.ERROR,
    "a queued command verified failed (timeout or no progress)",
    trigger="command_failed",
)
MISSION_COMPLETE = EventSpec(
    "mission.complete", Severity.INFO, "the last planner command of the queue was done"
)

# --- reactions and operator ---------------------------------------------------------------
STATE_CHANGED = EventSpec("fsm.state_changed", Severity.INFO, "the reaction FSM changed state")
SAFE_STOP = EventSpec(
    "recovery.safe_stop",
    Severity.CRITICAL,
    "drives disabled; the pilot stays stopped until an operator disarms and re-arms",
)
SAFE_STOP_OVER = EventSpec(
    "recovery.safe_stop_over",
    Severity.NOTICE,
    "a safe stop caused only by silent nodes ended: every node answered again within "
    "PilotParams.silent_resume_s, before any drive's own command timeout",
)
RECOVERY_HOLD = EventSpec(
    "recovery.mission_held",
    Severity.ERROR,
    "a recovery did not clear the condition; the mission is held for the operator",
)
ARM_REFUSED = EventSpec("operator.arm_refused", Severity.WARNING, "an arm request was refused")
OPERATOR = EventSpec("operator.input", Severity.INFO, "an operator input was applied")

ESTIMATOR_EVENTS: tuple[EventSpec, ...] = (
    ENCODER_STUCK,
    ENCODER_RECOVERED,
    ODOMETRY_DEGRADED,
    ODOMETRY_RESTORED,
    IMU_LOST,
    IMU_RESTORED,
    GYRO_BIAS_REACQUIRED,
)
"""What ``pilot.estimation.PositionEstimator`` emits."""

ALL: tuple[EventSpec, ...] = (
    QUEUE_OVERFLOW,
    FRAME_SKIPPED,
    PERCEPTION_STALE,
    PERCEPTION_RESTORED,
    OBSTACLE_DETECTED,
    AVOIDANCE_PLANNED,
    LARGE_TILT,
    TILT_CLEARED,
    MOTOR_OVERTEMP,
    MOTOR_COOLED,
    PASSED_GOAL,
    TRAP_DETECTED,
    NODE_SILENT,
    NODE_FAULT,
    NODE_RECOVERED,
    STEERING_JAM,
    DRIVES_DISOBEY,
    *ESTIMATOR_EVENTS,
    COMMAND_STARTED,
    COMMAND_DONE,
    COMMAND_FAILED,
    MISSION_COMPLETE,
    STATE_CHANGED,
    SAFE_STOP,
    SAFE_STOP_OVER,
    RECOVERY_HOLD,
    ARM_REFUSED,
    OPERATOR,
)
"""Every kind of this module, in the order above."""
