"""``PilotingLayer``: the MORCA piloting layer — operator inputs and the cycle.

One ``step`` per SYNC runs nominal feedback (``pilot.nominal``), non-nominal feedback
(obstacle detection in ``pilot.avoidance``, the monitors, diagnosis of the event LIFO by
the reaction FSM in ``pilot.reactions``) and forward control (``pilot.dispatcher``, then
the wheel coordinator), in that order (``docs/piloting.md`` §1). Operator inputs apply
at once between steps, in effect from the next one; their events come out with it.
Not thread-safe: the service calls everything from its cycle thread.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import ClassVar

from pilot import events
from pilot.avoidance import ObstacleAvoidance
from pilot.command_queues import CommandQueues
from pilot.commands import (
    CommandContext,
    CommandKind,
    ForwardTuning,
    MoveTo,
    MoveToCommand,
    PlannerCommand,
    build,
)
from pilot.dispatcher import Dispatcher
from pilot.elevation import ElevationMap, ElevationMapper
from pilot.estimation import PositionEstimator
from pilot.geometry import STEER_NAMES, WHEEL_NAMES
from pilot.monitors import Monitors
from pilot.motion import BodyMotion, WheelCoordinator
from pilot.nominal import NominalFeedback
from pilot.outputs import CycleOutput, Mode, QueueTelemetry, Reply, Telemetry
from pilot.params import PilotParams
from pilot.queues import BoundedFifo, BoundedLifo, event_lifo
from pilot.reaction_table import (
    AVOIDING,
    DISARMED,
    DRIVING,
    IDLE,
    SAFE_STOP,
    STOPPED,
    ReactionState,
)
from pilot.reactions import Reactions
from pilot.situation import Situation
from pilot.stereo_frame import StereoFrame
from pilot.types import Event, EventSpec, EventValue, Pose2D, Samples, Setpoints


class PilotingLayer:
    """The MORCA piloting layer: queues, monitors, reactions and the cyclic dataflow.

    Components are passed in (one composition root, in ``gateway``): the estimator, the
    wheel coordinator, the elevation mapper (only needed when stereo frames are given)
    and the forward tuning the planner commands build their controllers with. Starts
    DISARMED, in HOLD, with an empty mission.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (
        events.FRAME_SKIPPED,
        events.ARM_REFUSED,
        events.OPERATOR,
        *BoundedFifo.EMITS,
        *ObstacleAvoidance.EMITS,
        *Reactions.EMITS,
        *Monitors.EMITS,
        *NominalFeedback.EMITS,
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
        p = params or PilotParams()
        tuning = tuning or ForwardTuning(geometry=coordinator.geometry)
        if tuning.geometry != coordinator.geometry:
            raise ValueError("the forward tuning and the wheel coordinator disagree on geometry")
        Reactions.check_triggers(self.EMITS)
        self._coordinator = coordinator
        self._n_wheels = len(WHEEL_NAMES)
        self._n_steers = len(STEER_NAMES)
        self._situation = Situation(params=p, tuning=tuning, cruise_speed_m_s=p.cruise_speed_m_s)

        self._queues = CommandQueues(
            mission_capacity=p.mission_capacity + p.recovery_reserve,
            guided_capacity=1 + p.recovery_reserve,
        )
        self.mission_queue = self._queues.mission
        self.guided_queue = self._queues.guided
        self.event_queue: BoundedLifo[Event] = event_lifo(capacity=p.event_capacity)

        self.monitors = Monitors(p)
        self.avoidance = ObstacleAvoidance(
            pivot_x_m=coordinator.geometry.pivot_x_m,
            map_params=mapper.params if mapper is not None else None,
        )
        self.reactions = Reactions(
            self._situation, self._queues, self.avoidance, self.monitors.nodes
        )
        self._dispatcher = Dispatcher(self._situation, self._queues, self.reactions, self.avoidance)
        self._nominal = NominalFeedback(
            self._situation,
            self.avoidance,
            estimator=estimator,
            mapper=mapper,
            capacity=p.nominal_capacity,
        )
        self.nominal_queue = self._nominal.queue

        self._mission: tuple[PlannerCommand, ...] = ()
        self._last_wheel_cmd: tuple[float, ...] = (0.0,) * self._n_wheels
        self._last_steer_cmd: tuple[float, ...] = (0.0,) * self._n_steers
        self._last_drive_enabled = False
        self._motion = BodyMotion.stop()
        self._pending: list[Event] = []
        self._situation.events = self._pending  # between steps, what is raised waits here
        self._new_maps: list[ElevationMap] = []

    # =====================================================================================
    # Operator inputs
    # =====================================================================================

    @property
    def params(self) -> PilotParams:
        """The parameters in use (see ``reconfigure``)."""
        return self._situation.params

    @property
    def mode(self) -> Mode:
        """The operator mode: which command queue runs."""
        return self._queues.mode

    @property
    def cruise_speed_m_s(self) -> float:
        """The live cruise speed (m/s; see ``set_speed``)."""
        return self._situation.cruise_speed_m_s

    @property
    def state(self) -> ReactionState:
        """The reaction FSM's state."""
        return self.reactions.state

    @property
    def armed(self) -> bool:
        return self.reactions.state is not DISARMED

    @property
    def mission(self) -> tuple[PlannerCommand, ...]:
        """The loaded mission (specs, with their ``seq``), as last loaded."""
        return self._mission

    @property
    def tuning(self) -> ForwardTuning:
        """The forward tuning the planner commands run with now (see ``retune``)."""
        return self._situation.tuning

    @property
    def mapper(self) -> ElevationMapper | None:
        """The elevation mapper stereo frames go through (None: maps come ready-made)."""
        return self._nominal.mapper

    def arm(self) -> Reply:
        """Arm: refused unless DISARMED and every node is healthy."""
        if self.state is SAFE_STOP:
            return self._refuse_arm("in SAFE_STOP: disarm first, then arm")
        if self.state is not DISARMED:
            return Reply(True, "already armed")
        unhealthy = self.monitors.nodes.unhealthy
        if unhealthy:
            return self._refuse_arm(f"nodes not healthy: {', '.join(unhealthy)}")
        self._coordinator.reset()  # the drives start from rest, steering straight
        self.avoidance.reset()  # the rover may have been moved while disarmed
        self.reactions.fire("arm")
        self._note("armed")
        return Reply(True)

    def disarm(self) -> Reply:
        """Disarm from any state: drives disabled, reactions dropped, mission kept."""
        if self.state is DISARMED:
            return Reply(True, "already disarmed")
        self.reactions.fire("disarm")
        self._queues.delete_where(lambda c: c.kind is not CommandKind.PLANNER)
        self.reactions.forget_recoveries()
        self._note("disarmed")
        return Reply(True)

    def set_mode(self, mode: Mode) -> Reply:
        """HOLD pauses (state IDLE, zero speed, drives on), AUTO runs the mission, GUIDED
        the GUIDED target; switching holds first, then dispatches from the new queue."""
        if mode is self.mode:
            return Reply(True, "unchanged")
        self._queues.mode = mode
        if self.reactions.fsm.can_fire("hold"):
            self.reactions.fire("hold")
        self._note(f"mode {mode.value}")
        return Reply(True)

    def set_speed(self, speed_m_s: float) -> Reply:
        """Cruise speed (m/s), 0 < speed <= ``params.max_speed_m_s``."""
        if not (math.isfinite(speed_m_s) and 0 < speed_m_s <= self.params.max_speed_m_s):
            return Reply(False, f"speed must be in (0, {self.params.max_speed_m_s}] m/s")
        self._situation.cruise_speed_m_s = speed_m_s
        self._note(f"cruise speed {speed_m_s:.3f} m/s")
        return Reply(True)

    def retune(self, tuning: ForwardTuning) -> Reply:
        """Replace the forward tuning while the pilot runs.

        From the next cycle the running planner command, every queued one (mission and
        GUIDED) and every one built later steer with ``tuning``; each keeps its progress
        (``pilot.commands.QueuedPlannerCommand``). Refused, nothing changed, if the
        geometry is not the wheel coordinator's or a queued command cannot run with it.
        """
        if tuning.geometry != self._coordinator.geometry:
            return Reply(False, "the forward tuning must keep the wheel coordinator's geometry")
        queued = [*self.mission_queue, *self.guided_queue]
        try:
            for command in queued:  # all or nothing: check every one first
                command.check_tuning(tuning)
        except ValueError as exc:
            return Reply(False, f"tuning refused: {exc}")
        for command in queued:
            command.retune(tuning)
        self._situation.tuning = tuning
        self._note("forward tuning changed")
        return Reply(True)

    def reconfigure(self, params: PilotParams) -> Reply:
        """Replace the pilot's parameters while it runs, from the next cycle.

        Monitors take their new thresholds at once and keep their state; avoidance and
        recovery settings apply to the next decision (directives already queued keep
        theirs). The queue sizes (``PilotParams.FIXED_WHILE_RUNNING``) cannot change:
        refused, nothing changed. ``params.cruise_speed_m_s`` is the configured default;
        the live cruise speed is ``set_speed``'s, which must stay within the new
        ``max_speed_m_s``.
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
        self._situation.params = params
        self.monitors.configure(params)
        self._note("pilot parameters changed")
        return Reply(True)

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
            queued = [build(spec, self.tuning) for spec in mission]
        except (TypeError, ValueError) as exc:
            return Reply(False, f"mission refused: {exc}")
        self._mission = mission
        self.mission_queue.clear()
        self.mission_queue.extend(queued)
        self.reactions.forget_recoveries()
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
        # Specs were built once at load time, so building them again cannot fail.
        self.mission_queue.clear()
        self.mission_queue.extend(build(s, self.tuning) for s in self._mission[index:])
        self.reactions.forget_recoveries()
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
        self._queues.replace_guided(MoveToCommand(spec, self.tuning))
        self._note(f"guided target ({x_m:.2f}, {y_m:.2f}) m", x_m=x_m, y_m=y_m)
        return Reply(True)

    def relocalize(self, pose: Pose2D) -> Reply:
        """The rover is at ``pose`` (body origin, world frame; an operator's fix, or the
        pose kept across a restart): the estimate starts again from it. Refused while
        armed; remembered obstacles are forgotten (they were seen from the old pose)."""
        if self.armed:
            return Reply(False, "disarm before re-localizing")
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.heading_rad)):
            return Reply(False, "the pose must be finite")
        self._nominal.relocalize(pose)
        self.avoidance.reset()
        self._note(
            f"pose set to ({pose.x_m:.3f}, {pose.y_m:.3f}) m, {pose.heading_rad:.4f} rad",
            x_m=pose.x_m,
            y_m=pose.y_m,
            heading_rad=pose.heading_rad,
        )
        return Reply(True)

    def _refuse_arm(self, reason: str) -> Reply:
        self._pending.append(
            events.ARM_REFUSED.make(self._situation.now_s, f"arm refused: {reason}")
        )
        return Reply(False, reason)

    def _note(self, message: str, **data: EventValue) -> None:
        self._pending.append(events.OPERATOR.make(self._situation.now_s, message, **data))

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
        situation = self._situation
        situation.now_s = now_s
        situation.cycle = samples.cycle
        # What operator inputs raised between steps (their notes, the state changes they
        # fired) comes out with this one, at its time.
        situation.events = [
            dataclasses.replace(e, time_s=now_s) if e.time_s < now_s else e for e in self._pending
        ]
        self._pending = []

        steer_angles = tuple(
            s.angle_rad if s.valid else cmd
            for s, cmd in zip(samples.steers, self._last_steer_cmd, strict=True)
        )
        self._nominal.sense(
            samples, dt_s=dt_s, steer_angles_rad=steer_angles, stereo=stereo, elevation=elevation
        )
        self._new_maps = self._nominal.consume()
        ctx = situation.new_context(
            motors_hot=self.monitors.temperature.hot,
            final_condition=self.monitors.passed_goal.enabled,
        )
        self._non_nominal_feedback(now_s, samples, ctx)
        setpoints = self._forward_control(dt_s, ctx)

        for queue in (self.mission_queue, self.guided_queue, self.event_queue, self.nominal_queue):
            situation.events.extend(queue.overflow_events(now_s))
        output = CycleOutput(setpoints, self._telemetry(now_s), tuple(situation.events))
        situation.events = self._pending
        return output

    # --- 2. non-nominal feedback ---------------------------------------------------------

    def _non_nominal_feedback(self, now_s: float, samples: Samples, ctx: CommandContext) -> None:
        situation = self._situation
        monitors = self.monitors
        raised: list[Event] = []
        # Pushed from least to most urgent so that, among equal severities, the LIFO
        # gives the most consequential first.
        planner = self._queues.current_planner()
        reference = Pose2D(*situation.tuning.reference_xy(ctx.pose), ctx.pose.heading_rad)
        raised += monitors.passed_goal.update(
            now_s, reference, planner.goal_xy if planner is not None else None
        )
        raised += monitors.trap.update(
            now_s,
            reference_xy=(reference.x_m, reference.y_m),
            goal_xy=planner.goal_xy if planner is not None else None,
            odometer_m=ctx.odometer_m,
            escaping=self.state not in (DRIVING, AVOIDING),
        )
        raised += monitors.temperature.update(now_s, samples.wheels, names=WHEEL_NAMES)
        for elevation_map in self._new_maps:
            raised += self._detect_obstacle(now_s, elevation_map, ctx)
        driving = self.armed and self.mode is not Mode.HOLD
        raised += monitors.perception.update(now_s, new_map=bool(self._new_maps), driving=driving)
        raised += monitors.tilt.update(now_s, samples.imu)
        raised += monitors.steering.update(
            now_s,
            commanded_rad=self._last_steer_cmd,
            steers=samples.steers,
            drive_enabled=self._last_drive_enabled,
            names=STEER_NAMES,
        )
        raised += monitors.obedience.update(
            now_s,
            wheel_cmd_rad_s=self._last_wheel_cmd,
            wheels=samples.wheels,
            steer_cmd_rad=self._last_steer_cmd,
            steers=samples.steers,
            drive_enabled=self._last_drive_enabled,
            wheel_names=WHEEL_NAMES,
            steer_names=STEER_NAMES,
        )
        raised += monitors.nodes.update(now_s, samples)
        estimate = self._nominal.estimate
        if estimate is not None:
            raised += estimate.events

        for event in raised:
            situation.emit(event)
            if event.spec.trigger is not None:
                self.event_queue.add(event)
        # Diagnosis: the newest event first, then by priority.
        while (pending := self.event_queue.pop()) is not None:
            self.reactions.diagnose(pending)

    def _detect_obstacle(
        self, now_s: float, elevation_map: ElevationMap, ctx: CommandContext
    ) -> list[Event]:
        situation = self._situation
        taken = self._nominal.pose_at(elevation_map.cycle)
        pose, odometer_m = taken if taken is not None else (situation.pose, situation.odometer_m)
        self.avoidance.observe(
            elevation_map,
            pose,
            odometer_m=odometer_m,
            map_params=self.mapper.params if self.mapper is not None else None,
        )
        planner = self._queues.current_planner()
        may_avoid = self.state in (DRIVING, AVOIDING) and (
            planner is None or planner.avoids_obstacles(ctx)
        )
        event = self.avoidance.detect(
            now_s,
            elevation_map,
            params=situation.params.avoidance,
            may_avoid=may_avoid,
            running=self._queues.running_manoeuvre(),
        )
        return [event] if event is not None else []

    # --- 3. forward control --------------------------------------------------------------

    def _forward_control(self, dt_s: float, ctx: CommandContext) -> Setpoints:
        dispatcher = self._dispatcher
        front = dispatcher.dispatch(ctx, motors_hot=self.monitors.temperature.hot)
        if self.state in STOPPED:
            self._motion = BodyMotion.stop()
            self._coordinator.setpoints(self._motion, dt_s=dt_s, drive_enabled=False)
            setpoints = Setpoints.stop(self._n_wheels, self._n_steers)
        else:
            running = front is not None and self.state is not IDLE
            self._motion = dispatcher.motion(front, ctx) if running and front else BodyMotion.stop()
            setpoints = self._coordinator.setpoints(self._motion, dt_s=dt_s, drive_enabled=True)
        if self.monitors.obedience.disobeyed and not setpoints.drive_enabled:
            setpoints = dataclasses.replace(setpoints, release_now=True)
        self._last_wheel_cmd = setpoints.wheel_velocity_rad_s
        self._last_steer_cmd = setpoints.steer_angle_rad
        self._last_drive_enabled = setpoints.drive_enabled
        return setpoints

    def _telemetry(self, now_s: float) -> Telemetry:
        situation = self._situation
        planner = self._queues.current_planner()
        front = self._queues.front()
        goal = planner.goal_xy if planner is not None else None
        ref_x, ref_y = situation.reference_xy()
        last = self.avoidance.last_map
        return Telemetry(
            cycle=situation.cycle,
            stamp_s=now_s,
            pose=situation.pose,
            odometer_m=situation.odometer_m,
            armed=self.armed,
            mode=self.mode,
            fsm_state=self.state,
            command=planner.describe() if planner is not None else None,
            activity=front.describe() if front is not None else None,
            mission_index=planner.seq if planner is not None else None,
            mission_count=len(self._mission),
            distance_to_goal_m=(
                math.hypot(goal[0] - ref_x, goal[1] - ref_y) if goal is not None else None
            ),
            cruise_speed_m_s=situation.cruise_speed_m_s,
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
            monitors=self.monitors.telemetry(),
            estimate=self._nominal.estimate,
        )


__all__ = ["PilotingLayer"]
