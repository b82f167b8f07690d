"""The pilot's cyclic dataflow: one ``Pilot.step`` per SYNC (paper §2, DESIGN §3, §7).

Each step runs, in this fixed order (``docs/piloting.md`` §1 has the diagram):

1. **Nominal feedback** — the position estimator on this cycle's samples; the elevation
   map when a stereo frame (or a map computed off the cycle) is given. Results go into
   the nominal-feedback FIFO in order of occurrence.
2. **Non-nominal feedback** — the nominal FIFO is drained: each new elevation map goes
   through obstacle detection. The monitors (passed goal, motor temperature, tilt,
   steering, nodes) run. Every non-nominal event is pushed on the event LIFO; the LIFO
   is then drained (newest first, then by priority) and each event is diagnosed by the
   reaction FSM, whose actions apply the recovery strategies by manipulating the
   command queue (insert in front of the current command, delete, modify).
3. **Forward control** — dispatch: the front of the active command queue is started (the
   FSM state follows its kind), verified (done → deleted, the next one dispatched in the
   same cycle; failed → the mission is held), and asked for this cycle's body motion,
   which the wheel coordinator turns into ``Setpoints``. Disarmed or in a safe stop the
   output is ``Setpoints.stop()``.

Operator inputs (arm, disarm, mode, mission, speed, GUIDED target, and the live tunables:
``retune`` for the forward controllers, ``reconfigure`` for the rest, listed flat in
``pilot.tunables``) are methods applied at once between steps, in effect from the next
step; their events come out with it. Not thread-safe: the service calls everything from
its cycle thread.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

from pilot import events
from pilot.avoidance import (
    CELLS,
    Action,
    AvoidanceParams,
    Decision,
    DrivenTrack,
    clear_backup_m,
    decide,
    gated_curvature_1_m,
    manoeuvre,
    obstacle_detected,
    occupancy_from_bits,
    sweep_is_clear,
)
from pilot.commands import (
    CommandContext,
    CommandKind,
    ForwardTuning,
    MoveTo,
    MoveToCommand,
    PlannerCommand,
    QueuedCommand,
    SlopeBackDown,
    Status,
    WaitCool,
    build,
)
from pilot.elevation import ElevationMap, ElevationMapper, ObstacleMemory
from pilot.estimation import EstimatorOutput, PositionEstimator
from pilot.events import EventSpec, EventValue
from pilot.fsm import (
    AVOIDING,
    DISARMED,
    DISPATCH_TRIGGERS,
    DRIVING,
    IDLE,
    PILOT_TABLE,
    SAFE_STOP,
    StateMachine,
)
from pilot.geometry import STEER_NAMES, WHEEL_NAMES
from pilot.monitors import (
    NodeMonitor,
    OverTemperatureMonitor,
    PassedGoalMonitor,
    SteeringJamMonitor,
    TiltMonitor,
)
from pilot.motion import BodyMotion, WheelCoordinator
from pilot.queues import BoundedFifo, BoundedLifo, event_lifo
from pilot.stereo_frame import StereoFrame
from pilot.types import Event, Pose2D, Samples, Setpoints

# --- parameters, telemetry, output ------------------------------------------------------


class Mode(enum.Enum):
    """Operator modes (MAVLink edge): HOLD runs nothing, AUTO the mission, GUIDED a target."""

    HOLD = "HOLD"
    AUTO = "AUTO"
    GUIDED = "GUIDED"


@dataclass(frozen=True, slots=True, kw_only=True)
class PilotParams:
    """Tunables of the reasoning half of the pilot (SI units; defaults are the design).

    Speeds: ``cruise_speed_m_s`` (the paper's 0.1 m/s) up to ``max_speed_m_s``.
    Queues: ``mission_capacity`` planner commands, plus ``recovery_reserve`` slots kept
    free for recovery directives; ``event_capacity`` for the event LIFO;
    ``nominal_capacity`` for the nominal-feedback FIFO.
    Tilt: ``tilt_limit_rad`` / ``tilt_clear_rad`` (hysteresis); recovery backs down
    ``back_down_m`` at ``back_down_speed_fraction`` of cruise, at most
    ``tilt_recoveries`` times per planner command before the mission is held.
    Temperature: pause over ``hot_c``, resume at or under ``resume_c`` (°C), hold the
    mission if cooling takes longer than ``cool_timeout_s``.
    Final condition: ``passed_goal_radius_m`` for the passed-goal monitor;
    ``final_condition_enabled`` False deactivates the whole detector — arrival within a
    goal's tolerance and passing it — as in the paper's Fig. 11 experiment.
    Steering jam: ``steer_jam_tolerance_rad`` for longer than ``steer_jam_timeout_s``.
    Silent nodes: a safe stop caused only by silent nodes ends by itself when every node
    answers again within ``silent_resume_s`` of the stop (0: never). The default, 0.1 s
    after a 3-cycle (60 ms) detection, keeps the whole silence under the drives' 200 ms
    command timeout: no drive has acted on its own, so the lost answers were lost
    frames, not a lost node, and driving on is as safe as before them.
    ``max_dispatch_per_cycle``: commands completed and dispatched within one cycle.

    ``Pilot.reconfigure`` replaces them while the pilot runs, except the queue sizes
    (``FIXED_WHILE_RUNNING``); ``pilot.tunables`` lists those an operator may change.
    """

    FIXED_WHILE_RUNNING: ClassVar[tuple[str, ...]] = (
        "mission_capacity",
        "recovery_reserve",
        "event_capacity",
        "nominal_capacity",
    )

    cruise_speed_m_s: float = 0.10
    max_speed_m_s: float = 0.50
    mission_capacity: int = 256
    recovery_reserve: int = 8
    event_capacity: int = 64
    nominal_capacity: int = 16
    avoidance: AvoidanceParams = field(default_factory=AvoidanceParams)
    tilt_limit_rad: float = math.radians(25.0)
    tilt_clear_rad: float = math.radians(20.0)
    back_down_m: float = 0.50
    back_down_speed_fraction: float = 0.5
    tilt_recoveries: int = 1
    hot_c: float = 70.0
    resume_c: float = 55.0
    cool_timeout_s: float = 900.0
    passed_goal_radius_m: float = 0.30
    final_condition_enabled: bool = True
    steer_jam_tolerance_rad: float = math.radians(10.0)
    steer_jam_timeout_s: float = 1.0
    silent_resume_s: float = 0.1
    max_dispatch_per_cycle: int = 4

    def __post_init__(self) -> None:
        if not 0 < self.cruise_speed_m_s <= self.max_speed_m_s:
            raise ValueError(
                f"need 0 < cruise_speed_m_s <= max_speed_m_s, got {self.cruise_speed_m_s}, "
                f"{self.max_speed_m_s}"
            )
        for name in (
            "mission_capacity",
            "recovery_reserve",
            "event_capacity",
            "nominal_capacity",
            "max_dispatch_per_cycle",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        if self.tilt_recoveries < 0:
            raise ValueError("tilt_recoveries must be >= 0")
        floats = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        bad = [n for n, v in floats.items() if isinstance(v, float) and not math.isfinite(v)]
        if bad:
            raise ValueError(f"must be finite: {', '.join(bad)}")
        if self.back_down_m <= 0 or not 0 < self.back_down_speed_fraction <= 1:
            raise ValueError("need back_down_m > 0 and 0 < back_down_speed_fraction <= 1")
        if not 0 < self.tilt_clear_rad <= self.tilt_limit_rad < math.pi / 2:
            raise ValueError(
                "need 0 < tilt_clear_rad <= tilt_limit_rad < pi/2, got "
                f"{self.tilt_clear_rad:.4f}, {self.tilt_limit_rad:.4f} rad"
            )
        if self.silent_resume_s < 0:
            raise ValueError(f"silent_resume_s must be >= 0, got {self.silent_resume_s}")
        if not self.resume_c < self.hot_c:
            raise ValueError(f"need resume_c < hot_c, got {self.resume_c}, {self.hot_c} degC")
        for name in (
            "cool_timeout_s",
            "passed_goal_radius_m",
            "steer_jam_tolerance_rad",
            "steer_jam_timeout_s",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


@dataclass(frozen=True, slots=True)
class QueueTelemetry:
    """Length, capacity and overflow counter of one queue (F Prime ComQueue style)."""

    length: int
    capacity: int
    overflows: int
    high_water: int


@dataclass(frozen=True, slots=True, kw_only=True)
class Telemetry:
    """The pilot's state after one cycle (the service maps it to Zenoh and MAVLink).

    ``command`` describes the planner command being executed (the first planner command
    of the active queue, even while a manoeuvre runs in front of it) and ``activity`` the
    item at the front; ``mission_index`` is that planner command's mission item number.
    ``occupancy`` is the last elevation map's grid (None before the first map);
    ``estimate`` the estimator's output of this cycle (speed, gyro bias, excluded wheels).
    """

    cycle: int
    stamp_s: float
    pose: Pose2D
    odometer_m: float
    armed: bool
    mode: str
    fsm_state: str
    command: str | None
    activity: str | None
    mission_index: int | None
    mission_count: int
    distance_to_goal_m: float | None
    cruise_speed_m_s: float
    motion: BodyMotion
    occupancy: dict[str, bool] | None
    nearest_obstacle_m: float | None
    queues: dict[str, QueueTelemetry]
    monitors: dict[str, dict[str, EventValue]]
    estimate: EstimatorOutput | None


@dataclass(frozen=True, slots=True)
class CycleOutput:
    """What one step returns: the setpoints to send, telemetry, and this cycle's events."""

    setpoints: Setpoints
    telemetry: Telemetry
    events: tuple[Event, ...]


@dataclass(frozen=True, slots=True)
class Reply:
    """The answer to an operator input (the MAVLink edge turns it into COMMAND_ACK)."""

    accepted: bool
    reason: str = ""


@dataclass(frozen=True, slots=True)
class _MapUpdate:
    """A nominal-feedback item: an elevation map, tagged with the cycle its frame was taken."""

    map: ElevationMap


@dataclass(frozen=True, slots=True)
class _PoseUpdate:
    """A nominal-feedback item: the estimator's output for a cycle."""

    cycle: int
    estimate: EstimatorOutput


_NominalItem = _MapUpdate | _PoseUpdate

DIAGNOSIS: dict[str, str] = {
    events.OBSTACLE_DETECTED.kind: "obstacle",
    events.LARGE_TILT.kind: "large_tilt",
    events.MOTOR_OVERTEMP.kind: "overtemp",
    events.PASSED_GOAL.kind: "passed_goal",
    events.NODE_SILENT.kind: "node_lost",
    events.NODE_FAULT.kind: "node_lost",
    # A node answering again ends a safe stop only if it was a brief silence (SAFE_STOP's
    # guarded ``node_back``); in any other state it changes nothing.
    events.NODE_RECOVERED.kind: "node_back",
    events.STEERING_JAM.kind: "node_lost",
    # Fewer usable encoders than the estimator needs: the distance is a guess, so stop.
    "estimator.odometry_degraded": "node_lost",
    # The estimator's other events are reported, not diagnosed: each describes a fault
    # it has already compensated for (a stuck encoder excluded, heading from odometry
    # while the IMU is lost, a stepped gyro bias reacquired), so there is nothing left to
    # recover from; docs/piloting.md §5 says why.
}
"""Non-nominal diagnosis: which FSM trigger each non-nominal event kind fires."""

_STOPPED_STATES = (DISARMED, SAFE_STOP)
_MIN_BACKUP_M = 0.02
"""A backup blocked behind still moves this far: it ends, and the next map decides."""
_NO_PAYLOAD = events.OPERATOR.make(0.0, "")


class Pilot:
    """The MORCA piloting layer: queues, reaction FSM and the cyclic dataflow.

    Components are passed in (one composition root, in ``gateway``): the estimator, the
    wheel coordinator, the elevation mapper (only needed when stereo frames are given)
    and the forward tuning the planner commands build their controllers with. The
    tuning and the parameters can change while the pilot runs (``retune``,
    ``reconfigure``; ``pilot.tunables`` lists them flat for the operator edge).
    Starts DISARMED, in HOLD, with an empty mission.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (
        events.STEREO_SKIPPED,
        events.OBSTACLE_DETECTED,
        events.AVOIDANCE_PLANNED,
        events.COMMAND_STARTED,
        events.COMMAND_DONE,
        events.COMMAND_FAILED,
        events.MISSION_COMPLETE,
        events.STATE_CHANGED,
        events.SAFE_STOP,
        events.SAFE_STOP_OVER,
        events.RECOVERY_HOLD,
        events.ARM_REFUSED,
        events.OPERATOR,
        *BoundedFifo.EMITS,
        *TiltMonitor.EMITS,
        *OverTemperatureMonitor.EMITS,
        *PassedGoalMonitor.EMITS,
        *NodeMonitor.EMITS,
        *SteeringJamMonitor.EMITS,
    )

    def __init__(
        self,
        *,
        estimator: PositionEstimator,
        coordinator: WheelCoordinator,
        tuning: ForwardTuning | None = None,
        mapper: ElevationMapper | None = None,
        params: PilotParams | None = None,
    ) -> None:
        self.params = params or PilotParams()
        p = self.params
        self._estimator = estimator
        self._coordinator = coordinator
        self._tuning = tuning or ForwardTuning(geometry=coordinator.geometry)
        if self._tuning.geometry != coordinator.geometry:
            raise ValueError("the forward tuning and the wheel coordinator disagree on geometry")
        self._mapper = mapper
        self._memory = ObstacleMemory(mapper.params if mapper is not None else None)
        self._track = DrivenTrack()
        self._n_wheels = len(WHEEL_NAMES)
        self._n_steers = len(STEER_NAMES)

        command_capacity = p.mission_capacity + p.recovery_reserve
        self.mission_queue: BoundedFifo[QueuedCommand] = BoundedFifo(
            "commands", capacity=command_capacity
        )
        self.guided_queue: BoundedFifo[QueuedCommand] = BoundedFifo(
            "guided", capacity=1 + p.recovery_reserve
        )
        self.event_queue: BoundedLifo[Event] = event_lifo(capacity=p.event_capacity)
        self.nominal_queue: BoundedFifo[_NominalItem] = BoundedFifo(
            "nominal", capacity=p.nominal_capacity
        )

        self.tilt = TiltMonitor(limit_rad=p.tilt_limit_rad, clear_rad=p.tilt_clear_rad)
        self.temperature = OverTemperatureMonitor(hot_c=p.hot_c, resume_c=p.resume_c)
        self.passed_goal = PassedGoalMonitor(
            radius_m=p.passed_goal_radius_m, enabled=p.final_condition_enabled
        )
        self.nodes = NodeMonitor()
        self.steering = SteeringJamMonitor(
            tolerance_rad=p.steer_jam_tolerance_rad, timeout_s=p.steer_jam_timeout_s
        )

        self.fsm: StateMachine[Event] = StateMachine(
            PILOT_TABLE,
            guards={
                "tilt_retry_left": self._tilt_retry_left,
                "silence_was_brief": self._silence_was_brief,
            },
            actions={
                "start_front": self._start_front,
                "insert_avoidance": self._insert_avoidance,
                "insert_back_down": self._insert_back_down,
                "hold_after_tilt": self._hold_after_tilt,
                "insert_wait_cool": self._insert_wait_cool,
                "complete_goal_command": self._complete_goal_command,
                "fail_front": self._fail_front,
                "safe_stop": self._safe_stop,
                "note_stop_cause": self._note_stop_cause,
                "end_safe_stop": self._end_safe_stop,
            },
        )

        self.mode = Mode.HOLD
        self.cruise_speed_m_s = p.cruise_speed_m_s
        self._mission: tuple[PlannerCommand, ...] = ()
        self._now_s = 0.0
        self._cycle = 0
        self._pose = Pose2D(0.0, 0.0, 0.0)
        self._odometer_m = 0.0
        self._roll_rad = 0.0
        self._pitch_rad = 0.0
        self._last_map: ElevationMap | None = None
        self._last_decision_cycle = -1
        self._manoeuvre_end_cycle = -1
        self._last_steer_cmd: tuple[float, ...] = (0.0,) * self._n_steers
        self._last_drive_enabled = False
        self._motion = BodyMotion.stop()
        self._tilt_recoveries: dict[QueuedCommand, int] = {}
        self._pending: list[Event] = []
        self._cycle_events: list[Event] = []
        self._ctx: CommandContext | None = None
        self._new_maps: list[ElevationMap] = []
        self._estimate: EstimatorOutput | None = None
        self._queue_full = False
        self._brief_silence_until_s: float | None = None
        """While a safe stop may still end by itself (caused only by silent nodes): the
        latest time every node must be answering again."""

    # =====================================================================================
    # Operator inputs
    # =====================================================================================

    @property
    def state(self) -> str:
        """The reaction FSM's state (see ``pilot.fsm.PILOT_STATES``)."""
        return self.fsm.state

    @property
    def armed(self) -> bool:
        return self.fsm.state not in (DISARMED,)

    @property
    def mission(self) -> tuple[PlannerCommand, ...]:
        """The loaded mission (specs, with their ``seq``), as last loaded."""
        return self._mission

    def arm(self) -> Reply:
        """Arm: refused unless DISARMED and every node is healthy."""
        if self.fsm.state == SAFE_STOP:
            return self._refuse_arm("in SAFE_STOP: disarm first, then arm")
        if self.fsm.state != DISARMED:
            return Reply(True, "already armed")
        unhealthy = self.nodes.unhealthy
        if unhealthy:
            return self._refuse_arm(f"nodes not healthy: {', '.join(unhealthy)}")
        self._coordinator.reset()  # the drives start from rest, steering straight
        self._memory.clear()  # the rover may have been moved while disarmed
        self._track.clear()
        self._fire("arm")
        self._note("armed")
        return Reply(True)

    def disarm(self) -> Reply:
        """Disarm from any state: drives disabled, reactions dropped, mission kept."""
        if self.fsm.state == DISARMED:
            return Reply(True, "already disarmed")
        self._fire("disarm")
        for queue in (self.mission_queue, self.guided_queue):
            queue.delete_where(lambda c: c.kind is not CommandKind.PLANNER)
        self._tilt_recoveries.clear()
        self._note("disarmed")
        return Reply(True)

    def set_mode(self, mode: Mode) -> Reply:
        """HOLD pauses (state IDLE, zero speed, drives on), AUTO runs the mission, GUIDED
        the GUIDED target; switching holds first, then dispatches from the new queue."""
        if mode is self.mode:
            return Reply(True, "unchanged")
        self.mode = mode
        if self.fsm.can_fire("hold"):
            self._fire("hold")
        self._note(f"mode {mode.value}")
        return Reply(True)

    def set_speed(self, speed_m_s: float) -> Reply:
        """Cruise speed (m/s), 0 < speed <= ``params.max_speed_m_s``."""
        if not (math.isfinite(speed_m_s) and 0 < speed_m_s <= self.params.max_speed_m_s):
            return Reply(False, f"speed must be in (0, {self.params.max_speed_m_s}] m/s")
        self.cruise_speed_m_s = speed_m_s
        self._note(f"cruise speed {speed_m_s:.3f} m/s")
        return Reply(True)

    @property
    def tuning(self) -> ForwardTuning:
        """The forward tuning the planner commands run with now (see ``retune``)."""
        return self._tuning

    @property
    def mapper(self) -> ElevationMapper | None:
        """The elevation mapper stereo frames go through (None: maps come ready-made)."""
        return self._mapper

    def retune(self, tuning: ForwardTuning) -> Reply:
        """Replace the forward tuning while the pilot runs.

        From the next cycle the running planner command, every queued one (mission and
        GUIDED) and every one built later steer with ``tuning``; each keeps its progress
        (``pilot.commands.QueuedPlannerCommand``: a FOLLOW its start point, a BORDER its swept
        angle, a MOVE_TO its goal, all their start time). Refused, nothing changed, if
        the geometry is not the wheel coordinator's or a queued command cannot run with
        it. ``tuning`` is validated when it is built (``ForwardTuning``, the params).
        """
        if tuning.geometry != self._coordinator.geometry:
            return Reply(False, "the forward tuning must keep the wheel coordinator's geometry")
        queued = [c for queue in (self.mission_queue, self.guided_queue) for c in queue]
        try:
            for command in queued:  # all or nothing: check every one first
                command.check_tuning(tuning)
        except ValueError as exc:
            return Reply(False, f"tuning refused: {exc}")
        for command in queued:
            command.retune(tuning)
        self._tuning = tuning
        self._note("forward tuning changed")
        return Reply(True)

    def reconfigure(self, params: PilotParams) -> Reply:
        """Replace the pilot's parameters while it runs, from the next cycle.

        Monitors take their new thresholds at once and keep their state (a tilted rover
        stays tilted until under the new clear level); avoidance and recovery settings
        apply to the next decision (directives already queued keep theirs). The queue
        sizes (``PilotParams.FIXED_WHILE_RUNNING``) cannot change: refused, nothing
        changed. ``params.cruise_speed_m_s`` is the configured default; the live cruise
        speed is ``set_speed``'s, which must stay within the new ``max_speed_m_s``.
        """
        fixed = [
            name
            for name in PilotParams.FIXED_WHILE_RUNNING
            if getattr(params, name) != getattr(self.params, name)
        ]
        if fixed:
            return Reply(False, f"fixed while running: {', '.join(fixed)}")
        if self.cruise_speed_m_s > params.max_speed_m_s:
            return Reply(
                False,
                f"max_speed_m_s {params.max_speed_m_s} is under the cruise speed "
                f"{self.cruise_speed_m_s} m/s: lower the speed first",
            )
        self.params = params
        self._configure_monitors(params)
        self._note("pilot parameters changed")
        return Reply(True)

    def _configure_monitors(self, p: PilotParams) -> None:
        """The monitors' thresholds from ``p`` (validated by ``PilotParams``)."""
        self.tilt.limit_rad, self.tilt.clear_rad = p.tilt_limit_rad, p.tilt_clear_rad
        self.temperature.hot_c, self.temperature.resume_c = p.hot_c, p.resume_c
        self.passed_goal.radius_m = p.passed_goal_radius_m
        self.passed_goal.enabled = p.final_condition_enabled
        self.steering.tolerance_rad = p.steer_jam_tolerance_rad
        self.steering.timeout_s = p.steer_jam_timeout_s

    def load_mission(self, commands: Sequence[PlannerCommand]) -> Reply:
        """Replace the mission; the command queue restarts at its first item.

        Items without a ``seq`` get their index. Refused (nothing changed) when longer
        than ``params.mission_capacity``.
        """
        if len(commands) > self.params.mission_capacity:
            return Reply(
                False,
                f"mission of {len(commands)} items exceeds capacity {self.params.mission_capacity}",
            )
        mission = tuple(
            c if c.seq is not None else dataclasses.replace(c, seq=i)
            for i, c in enumerate(commands)
        )
        try:
            queued = [build(spec, self._tuning) for spec in mission]
        except (TypeError, ValueError) as exc:
            return Reply(False, f"mission refused: {exc}")
        self._mission = mission
        self.mission_queue.clear()
        self.mission_queue.extend(queued)
        self._tilt_recoveries.clear()
        self._note(f"mission loaded: {len(commands)} items", count=len(commands))
        return Reply(True)

    def clear_mission(self) -> Reply:
        """Empty the mission and its queue (the rover then idles in AUTO)."""
        self._mission = ()
        self.mission_queue.clear()
        self._note("mission cleared")
        return Reply(True)

    def set_current(self, index: int) -> Reply:
        """Restart the mission queue at mission item ``index`` (MISSION_SET_CURRENT)."""
        if not 0 <= index < len(self._mission):
            return Reply(False, f"no mission item {index} (mission has {len(self._mission)})")
        self._rebuild_mission_queue(index)
        self._note(f"mission current item {index}", index=index)
        return Reply(True)

    def set_guided_target(self, x_m: float, y_m: float, *, tolerance_m: float = 0.10) -> Reply:
        """The GUIDED target (world frame, m): a MOVE_TO run while the mode is GUIDED.

        A new target replaces (modifies) the queued one; the rover stops there.
        """
        try:
            spec = MoveTo(x_m, y_m, tolerance_m=tolerance_m)
        except ValueError as exc:
            return Reply(False, str(exc))
        fresh = MoveToCommand(spec, self._tuning)
        index = self.guided_queue.index_of(lambda c: c.kind is CommandKind.PLANNER)
        if index is None:
            self.guided_queue.add(fresh)
        else:
            self.guided_queue.modify(index, lambda _old: fresh)
        self._note(f"guided target ({x_m:.2f}, {y_m:.2f}) m", x_m=x_m, y_m=y_m)
        return Reply(True)

    def _rebuild_mission_queue(self, start: int) -> None:
        # Specs were built once at load time, so building them again cannot fail.
        self.mission_queue.clear()
        self.mission_queue.extend(build(s, self._tuning) for s in self._mission[start:])
        self._tilt_recoveries.clear()

    def _refuse_arm(self, reason: str) -> Reply:
        self._pending.append(events.ARM_REFUSED.make(self._now_s, f"arm refused: {reason}"))
        return Reply(False, reason)

    def _note(self, message: str, **data: EventValue) -> None:
        self._pending.append(events.OPERATOR.make(self._now_s, message, **data))

    # =====================================================================================
    # The cycle
    # =====================================================================================

    def step(
        self,
        now_s: float,
        dt_s: float,
        samples: Samples,
        *,
        stereo: StereoFrame | None = None,
        elevation: ElevationMap | None = None,
    ) -> CycleOutput:
        """One cycle on this SYNC's ``samples`` (``now_s``, ``dt_s`` in s).

        ``stereo`` is processed into an elevation map here; ``elevation`` is a map already
        computed off the cycle (wall mode). At most one of them. A bad stereo frame
        (ValueError from the mapper) is reported as an event and skipped.
        """
        if not (math.isfinite(now_s) and math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"step needs finite now_s and dt_s > 0, got {now_s}, {dt_s}")
        if stereo is not None and elevation is not None:
            raise ValueError("give either a stereo frame or an elevation map, not both")
        if len(samples.wheels) != self._n_wheels or len(samples.steers) != self._n_steers:
            raise ValueError(
                f"samples need {self._n_wheels} wheels and {self._n_steers} steers, got "
                f"{len(samples.wheels)} and {len(samples.steers)}"
            )
        self._now_s = now_s
        self._cycle = samples.cycle
        self._cycle_events = [
            dataclasses.replace(e, time_s=now_s) if e.time_s < now_s else e for e in self._pending
        ]
        self._pending = []

        self._nominal_feedback(now_s, dt_s, samples, stereo, elevation)
        ctx = self._context(now_s)
        self._non_nominal_feedback(now_s, samples, ctx)
        setpoints = self._forward_control(dt_s, ctx)

        for queue in (self.mission_queue, self.guided_queue, self.event_queue, self.nominal_queue):
            self._cycle_events.extend(queue.overflow_events(now_s))
        return CycleOutput(setpoints, self._telemetry(now_s), tuple(self._cycle_events))

    # --- 1. nominal feedback ------------------------------------------------------------

    def _nominal_feedback(
        self,
        now_s: float,
        dt_s: float,
        samples: Samples,
        stereo: StereoFrame | None,
        elevation: ElevationMap | None,
    ) -> None:
        steer_angles = tuple(
            s.angle_rad if s.valid else cmd
            for s, cmd in zip(samples.steers, self._last_steer_cmd, strict=True)
        )
        estimate = self._estimator.update(
            now_s=now_s, dt_s=dt_s, samples=samples, steer_angles_rad=steer_angles
        )
        self._estimate = estimate
        self.nominal_queue.add(_PoseUpdate(samples.cycle, estimate))
        if stereo is not None:
            if self._mapper is None:
                raise ValueError("a stereo frame was given but the pilot has no mapper")
            try:
                elevation = self._mapper.process(stereo)
            except ValueError as exc:
                self._cycle_events.append(
                    events.STEREO_SKIPPED.make(
                        now_s, f"stereo frame {stereo.cycle} skipped: {exc}", frame=stereo.cycle
                    )
                )
        if elevation is not None:
            self.nominal_queue.add(_MapUpdate(elevation))

    def _context(self, now_s: float) -> CommandContext:
        # The nominal FIFO is consumed in order: poses update the pilot's world model;
        # maps are kept in order for obstacle detection.
        self._new_maps = []
        for item in self.nominal_queue.drain():
            if isinstance(item, _PoseUpdate):
                est = item.estimate
                self._pose, self._odometer_m = est.pose, est.distance_m
                self._track.update(
                    self._tuning.reference_xy(est.pose), est.pose.heading_rad, est.speed_m_s
                )
                self._roll_rad, self._pitch_rad = est.roll_rad, est.pitch_rad
            else:
                self._new_maps.append(item.map)
        self._ctx = CommandContext(
            now_s=now_s,
            pose=self._pose,
            odometer_m=self._odometer_m,
            roll_rad=self._roll_rad,
            pitch_rad=self._pitch_rad,
            cruise_speed_m_s=self.cruise_speed_m_s,
            motors_hot=self.temperature.hot,
            final_condition=self.passed_goal.enabled,
        )
        return self._ctx

    # --- 2. non-nominal feedback ---------------------------------------------------------

    def _non_nominal_feedback(self, now_s: float, samples: Samples, ctx: CommandContext) -> None:
        raised: list[Event] = []
        # Pushed from least to most urgent so that, among equal severities, the LIFO
        # gives the most consequential first.
        planner = self._current_planner()
        reference = Pose2D(*self._tuning.reference_xy(ctx.pose), ctx.pose.heading_rad)
        raised += self.passed_goal.update(
            now_s, reference, planner.goal_xy if planner is not None else None
        )
        raised += self.temperature.update(now_s, samples.wheels, names=WHEEL_NAMES)
        for elevation_map in self._new_maps:
            raised += self._detect_obstacle(now_s, elevation_map, ctx)
        raised += self.tilt.update(now_s, samples.imu)
        raised += self.steering.update(
            now_s,
            commanded_rad=self._last_steer_cmd,
            steers=samples.steers,
            drive_enabled=self._last_drive_enabled,
            names=STEER_NAMES,
        )
        raised += self.nodes.update(now_s, samples)
        if self._estimate is not None:
            raised += self._estimate.events

        for event in raised:
            self._cycle_events.append(event)
            if event.kind in DIAGNOSIS:
                self.event_queue.add(event)
        # Diagnosis: the newest event first, then by priority.
        while (pending := self.event_queue.pop()) is not None:
            self._fire(DIAGNOSIS[pending.kind], pending)

    def _detect_obstacle(
        self, now_s: float, elevation_map: ElevationMap, ctx: CommandContext
    ) -> list[Event]:
        self._last_map = elevation_map
        self._remember(elevation_map)
        cells = elevation_map.cells
        if not obstacle_detected(cells):
            return []
        if elevation_map.cycle <= max(self._last_decision_cycle, self._manoeuvre_end_cycle):
            # Taken before the last decision, or while the last manoeuvre ran (from
            # another heading): that view has been acted on.
            return []
        if self.fsm.state not in (DRIVING, AVOIDING):
            return []
        planner = self._current_planner()
        if planner is not None and not planner.avoids_obstacles(ctx):
            return []
        very_close_m = self.params.avoidance.very_close_m
        running = self._running_manoeuvre_item()
        if running is not None:
            # A started manoeuvre is completed (paper §5: the same procedure is repeated
            # when an obstacle is detected *again*, after it) unless a new danger appears:
            # an obstacle very close in the cells the arc now sweeps the front across (a
            # backup, away from what the cameras see, has none).
            danger = running.danger_cells()
            near = elevation_map.nearest_in_m(danger) if danger else None
            if near is None or near > very_close_m:
                return []
            nearest: float | None = near
        else:
            nearest = elevation_map.nearest_obstacle_m
        very_close = nearest is not None and nearest <= very_close_m
        bits = sum(1 << i for i, c in enumerate(CELLS) if cells[c])
        occupied = ",".join(c for c in CELLS if cells[c])
        data: dict[str, EventValue] = {"pattern": bits, "cells": occupied, "very_close": very_close}
        if nearest is not None:
            data["nearest_m"] = nearest
        data["map_cycle"] = elevation_map.cycle
        return [events.OBSTACLE_DETECTED.make(now_s, f"obstacle in {occupied}", **data)]

    # --- 3. forward control --------------------------------------------------------------

    def _forward_control(self, dt_s: float, ctx: CommandContext) -> Setpoints:
        front = self._dispatch(ctx)
        if self.fsm.state in _STOPPED_STATES:
            self._motion = BodyMotion.stop()
            self._coordinator.setpoints(self._motion, dt_s=dt_s, drive_enabled=False)
            setpoints = Setpoints.stop(self._n_wheels, self._n_steers)
        else:
            running = front is not None and self.fsm.state != IDLE
            self._motion = front.motion(ctx) if running and front else BodyMotion.stop()
            gate = front.obstacle_gate() if running and front else None
            if front is not None and gate is not None:
                gated = self._gate_goal_seeking(
                    self._motion, min_fraction=gate.min_fraction, turn_away=gate.turn_away
                )
                if gated is None and gate.give_up_when_blocked:
                    # Even the least of the turn sweeps into a remembered rock: the item
                    # is given up and MOVE_TO's gated steering takes over.
                    queue = self._active_queue()
                    if queue is not None:
                        self._complete(queue, front, how="given up: a remembered rock ahead")
                    gated = BodyMotion(self._motion.speed_m_s, 0.0)
                if gated is not None:  # else blocked every way: the rules act on the maps
                    self._motion = gated
            setpoints = self._coordinator.setpoints(self._motion, dt_s=dt_s, drive_enabled=True)
        self._last_steer_cmd = setpoints.steer_angle_rad
        self._last_drive_enabled = setpoints.drive_enabled
        return setpoints

    def _dispatch(self, ctx: CommandContext) -> QueuedCommand | None:
        """Start, verify and complete queue items; return the one driving this cycle."""
        for _ in range(self.params.max_dispatch_per_cycle):
            if self.fsm.state in _STOPPED_STATES:
                return None
            queue = self._active_queue()
            if queue is None:
                if self.fsm.can_fire("hold"):
                    self._fire("hold")
                return None
            front = queue.peek()
            if front is None:
                if self.fsm.can_fire("queue_empty"):
                    self._fire("queue_empty")
                return None
            if self.temperature.hot and front.kind is not CommandKind.COOLING:
                # Never drive hot: whatever the state when the motors overheated.
                self._insert_wait_cool(_NO_PAYLOAD)
                if self._queue_full:
                    self._fire("queue_full")
                    return None
                continue
            trigger = front.kind.dispatch_trigger
            if not front.started or self.fsm.state != DISPATCH_TRIGGERS[trigger]:
                self._fire(trigger)
            status = front.verify(ctx)
            if status is Status.RUNNING:
                return front
            if status is Status.FAILED:
                self._emit(
                    events.COMMAND_FAILED.make(
                        ctx.now_s,
                        f"{front.describe()} failed: {front.failure}",
                        **_command_data(front),
                    )
                )
                self._fire("command_failed")
                return None
            self._complete(queue, front, how="done")
        # Out of dispatches for this cycle: drive only an item that is already running.
        front = self._active_queue_front()
        if front is not None and front.started:
            return front
        return None

    def _complete(
        self, queue: BoundedFifo[QueuedCommand], item: QueuedCommand, *, how: str
    ) -> None:
        index = queue.index_of(lambda c: c is item)
        if index is not None:
            queue.delete(index)
        self._emit(
            events.COMMAND_DONE.make(
                self._now_s, f"{item.describe()} {how}", how=how, **_command_data(item)
            )
        )
        self._tilt_recoveries.pop(item, None)
        manoeuvre_over = all(c.kind is not CommandKind.AVOIDANCE for c in queue)
        if item.kind is CommandKind.AVOIDANCE and manoeuvre_over:
            self._manoeuvre_end_cycle = self._cycle
        last = queue is self.mission_queue and queue.index_of(_is_planner) is None
        if item.kind is CommandKind.PLANNER and last:
            self._emit(events.MISSION_COMPLETE.make(self._now_s, "no planner command left"))

    # =====================================================================================
    # FSM wiring: guards and actions (explicit, see __init__)
    # =====================================================================================

    def _fire(self, trigger: str, payload: Event = _NO_PAYLOAD) -> None:
        before = self.fsm.state
        transition = self.fsm.fire(trigger, payload)
        if transition is not None and transition.target != before:
            self._emit(
                events.STATE_CHANGED.make(
                    self._now_s,
                    f"{before} -> {transition.target} on {trigger}",
                    source=before,
                    target=transition.target,
                    trigger=trigger,
                )
            )
        if self._queue_full and trigger != "queue_full":
            self._fire("queue_full")
        if trigger == "queue_full":
            self._queue_full = False

    def _emit(self, event: Event) -> None:
        self._cycle_events.append(event)

    def _tilt_retry_left(self, _event: Event) -> bool:
        planner = self._current_planner()
        used = self._tilt_recoveries.get(planner, 0) if planner is not None else 0
        return used < self.params.tilt_recoveries

    def _start_front(self, _event: Event) -> None:
        front = self._active_queue_front()
        if front is None or front.started or self._ctx is None:
            return
        front.start(self._ctx)
        self._emit(
            events.COMMAND_STARTED.make(
                self._now_s, f"{front.describe()} started", **_command_data(front)
            )
        )

    def _insert_in_front(self, kinds: tuple[CommandKind, ...], items: list[QueuedCommand]) -> None:
        """Reasoning by queue manipulation: delete stale reactions, insert the new ones."""
        queue = self._active_queue()
        if queue is None:
            return
        queue.delete_where(lambda c: c.kind in kinds)
        if not queue.insert(0, items):
            self._queue_full = True

    def _insert_avoidance(self, event: Event) -> None:
        very_close = bool(event.data.get("very_close", False))
        occupancy = occupancy_from_bits(int(event.data["pattern"]))
        decision = decide(
            occupancy,
            very_close=very_close,
            grid_width_m=self.params.avoidance.grid_width_m,
            reachable=self._reachable,
        )
        if decision is None:  # the event is only raised with an occupied cell
            return
        self._last_decision_cycle = self._cycle
        params = self.params.avoidance
        ref_xy = self._tuning.reference_xy(self._pose)
        track: tuple[tuple[float, float], ...] = ()
        if decision.action is Action.BACKUP:
            if self._track.length_m(ref_xy) >= params.backup_m:
                # Back along the path just driven: ground the body has covered.
                track = self._track.behind(ref_xy)
            else:
                # Straight back only as far as the remembered obstacles allow (a rock
                # passed in a turn can be behind); at least one step, so that the next
                # map decides again.
                clear_m = clear_backup_m(
                    pose_xyh=(self._pose.x_m, self._pose.y_m, self._pose.heading_rad),
                    obstacles_xy=self._memory.points(),
                    params=params,
                )
                params = dataclasses.replace(params, backup_m=max(clear_m, _MIN_BACKUP_M))
        items = manoeuvre(
            decision,
            heading_rad=self._pose.heading_rad,
            cruise_speed_m_s=self.cruise_speed_m_s,
            params=params,
            track_xy=track,
            pivot_x_m=self._coordinator.geometry.pivot_x_m,
        )
        self._insert_in_front((CommandKind.AVOIDANCE,), items)
        self._emit(
            events.AVOIDANCE_PLANNED.make(
                self._now_s,
                f"rule {decision.rule}: {decision.action.value}"
                + (f" via {decision.cell}" if decision.cell else ""),
                rule=decision.rule,
                action=decision.action.value,
                cell=decision.cell or "",
                lateral_shift_m=decision.lateral_shift_m,
            )
        )

    def _insert_back_down(self, _event: Event) -> None:
        planner = self._current_planner()
        if planner is not None:
            self._tilt_recoveries[planner] = self._tilt_recoveries.get(planner, 0) + 1
        if planner is not None:
            planner.on_back_down()
        item = SlopeBackDown(
            distance_m=self.params.back_down_m,
            speed_fraction=self.params.back_down_speed_fraction,
            cruise_speed_m_s=self.cruise_speed_m_s,
        )
        self._insert_in_front((CommandKind.AVOIDANCE, CommandKind.RECOVERY), [item])

    def _hold_after_tilt(self, event: Event) -> None:
        queue = self._active_queue()
        self.mode = Mode.HOLD
        if queue is not None:
            queue.delete_where(lambda c: c.kind in (CommandKind.AVOIDANCE, CommandKind.RECOVERY))
        self._emit(
            events.RECOVERY_HOLD.make(
                self._now_s, f"large tilt again ({event.message}): mission held"
            )
        )

    def _insert_wait_cool(self, _event: Event) -> None:
        self._insert_in_front(
            (CommandKind.COOLING,), [WaitCool(timeout_s=self.params.cool_timeout_s)]
        )

    def _complete_goal_command(self, _event: Event) -> None:
        queue = self._active_queue()
        front = queue.peek() if queue is not None else None
        if queue is not None and front is not None and front.kind is CommandKind.PLANNER:
            self._complete(queue, front, how="passed")

    def _fail_front(self, _event: Event) -> None:
        queue = self._active_queue()
        if queue is not None and queue.peek() is not None:
            queue.delete(0)
        self.mode = Mode.HOLD
        self._emit(events.RECOVERY_HOLD.make(self._now_s, "command failed: mission held"))

    def _safe_stop(self, event: Event) -> None:
        silence = event.kind == events.NODE_SILENT.kind
        self._brief_silence_until_s = self._now_s + self.params.silent_resume_s if silence else None
        self._emit(
            events.SAFE_STOP.make(
                self._now_s, f"safe stop: {event.message}; disarm and re-arm to resume"
            )
        )

    def _note_stop_cause(self, event: Event) -> None:
        if event.kind != events.NODE_SILENT.kind:
            self._brief_silence_until_s = None

    def _silence_was_brief(self, _event: Event) -> bool:
        until = self._brief_silence_until_s
        return until is not None and self._now_s <= until and not self.nodes.unhealthy

    def _end_safe_stop(self, event: Event) -> None:
        self._brief_silence_until_s = None
        self._emit(
            events.SAFE_STOP_OVER.make(
                self._now_s,
                f"safe stop over: {event.message} within "
                f"{self.params.silent_resume_s * 1000:.0f} ms; resuming",
            )
        )

    # =====================================================================================
    # Helpers
    # =====================================================================================

    def _remember(self, elevation_map: ElevationMap) -> None:
        """Add a map's obstacles to the memory, seen from the current pose estimate (a
        frame is a few cycles old: centimetres at the paper's speed)."""
        if self._mapper is not None:
            self._memory.params = self._mapper.params
        try:
            self._memory.add(elevation_map, self._pose, odometer_m=self._odometer_m)
        except ValueError:
            self._memory.clear()  # a map of another grid: what was kept no longer fits

    def _reachable(self, decision: Decision) -> bool:
        """Rule 2's test of a cell: its manoeuvre sweeps no remembered obstacle."""
        return sweep_is_clear(
            decision,
            pose_xyh=(self._pose.x_m, self._pose.y_m, self._pose.heading_rad),
            obstacles_xy=self._memory.points(),
            params=self.params.avoidance,
            pivot_x_m=self._coordinator.geometry.pivot_x_m,
        )

    def _gate_goal_seeking(
        self, motion: BodyMotion, *, min_fraction: float = 0.0, turn_away: bool = False
    ) -> BodyMotion | None:
        """The turn back toward the goal (MOVE_TO's, or a manoeuvre's return arc), eased
        — or, with ``turn_away``, turned the other way — where it would swing the rover
        into a remembered obstacle (``gated_curvature_1_m``; ``docs/piloting.md`` §4);
        None when no candidate is clear."""
        curvature = gated_curvature_1_m(
            motion.curvature_1_m,
            pose_xyh=(self._pose.x_m, self._pose.y_m, self._pose.heading_rad),
            obstacles_xy=self._memory.points(),
            params=self.params.avoidance,
            pivot_x_m=self._coordinator.geometry.pivot_x_m,
            min_fraction=min_fraction,
            turn_away=turn_away,
        )
        if curvature is None:
            return None
        if curvature == motion.curvature_1_m:
            return motion
        return BodyMotion(motion.speed_m_s, curvature)

    def _running_manoeuvre_item(self) -> QueuedCommand | None:
        """The avoidance directive at the front of the active queue, if one runs."""
        front = self._active_queue_front()
        if front is None or front.kind is not CommandKind.AVOIDANCE:
            return None
        return front

    def _active_queue(self) -> BoundedFifo[QueuedCommand] | None:
        """The queue the mode runs: the mission in AUTO, the target in GUIDED, none in HOLD."""
        if self.mode is Mode.AUTO:
            return self.mission_queue
        if self.mode is Mode.GUIDED:
            return self.guided_queue
        return None

    def _active_queue_front(self) -> QueuedCommand | None:
        queue = self._active_queue()
        return queue.peek() if queue is not None else None

    def _current_planner(self) -> QueuedCommand | None:
        queue = self._active_queue()
        if queue is None:
            queue = self.mission_queue
        index = queue.index_of(_is_planner)
        return queue.peek(index) if index is not None else None

    def _telemetry(self, now_s: float) -> Telemetry:
        planner = self._current_planner()
        front = self._active_queue_front()
        goal = planner.goal_xy if planner is not None else None
        ref_x, ref_y = self._tuning.reference_xy(self._pose)
        last = self._last_map
        return Telemetry(
            cycle=self._cycle,
            stamp_s=now_s,
            pose=self._pose,
            odometer_m=self._odometer_m,
            armed=self.armed,
            mode=self.mode.value,
            fsm_state=self.fsm.state,
            command=planner.describe() if planner is not None else None,
            activity=front.describe() if front is not None else None,
            mission_index=planner.seq if planner is not None else None,
            mission_count=len(self._mission),
            distance_to_goal_m=(
                math.hypot(goal[0] - ref_x, goal[1] - ref_y) if goal is not None else None
            ),
            cruise_speed_m_s=self.cruise_speed_m_s,
            motion=self._motion,
            occupancy=last.cells if last is not None else None,
            nearest_obstacle_m=last.nearest_obstacle_m if last is not None else None,
            queues={
                q.name: QueueTelemetry(len(q), q.capacity, q.overflow_count, q.high_water)
                for q in (
                    self.mission_queue,
                    self.guided_queue,
                    self.event_queue,
                    self.nominal_queue,
                )
            },
            monitors={
                "tilt": self.tilt.telemetry(),
                "temperature": self.temperature.telemetry(),
                "passed_goal": self.passed_goal.telemetry(),
                "nodes": self.nodes.telemetry(),
                "steering": self.steering.telemetry(),
            },
            estimate=self._estimate,
        )


def _is_planner(item: QueuedCommand) -> bool:
    return item.kind is CommandKind.PLANNER


def _command_data(item: QueuedCommand) -> dict[str, EventValue]:
    data: dict[str, EventValue] = {"command": item.describe(), "kind": item.kind.value}
    if item.seq is not None:
        data["seq"] = item.seq
    return data


__all__ = [
    "DIAGNOSIS",
    "CycleOutput",
    "Mode",
    "Pilot",
    "PilotParams",
    "QueueTelemetry",
    "Reply",
    "Telemetry",
]
