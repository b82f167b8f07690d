"""``Reactions``: the reaction FSM wired to its guards and actions, the recovery strategies.

The table is ``pilot.reaction_table.REACTION_TABLE``; here each guard and action it
names is a method, wired explicitly. The actions are the paper's recovery strategies,
applied by queue manipulation (insert in front of the current command, delete, modify)
on ``CommandQueues``: a manoeuvre around an obstacle, a back-down after a large tilt, a
pause while the motors cool, completing a passed goal, holding the mission, a safe stop.
``docs/fsm.md`` has the diagram, ``docs/piloting.md`` §3 the strategies.
"""

from __future__ import annotations

from pilot import events
from pilot.avoidance import ObstacleAvoidance
from pilot.avoidance.escape import BoundaryEscape, TrapRetrace, choose_side, is_narrow
from pilot.command_queues import CommandQueues, is_planner
from pilot.commands import CommandKind, QueuedCommand, SlopeBackDown, WaitCool
from pilot.forward import Side
from pilot.fsm import StateMachine, TableError, state_name
from pilot.monitors.nodes import NodeMonitor
from pilot.outputs import Mode
from pilot.queues import BoundedFifo
from pilot.reaction_table import REACTION_TABLE, ReactionState
from pilot.situation import Situation
from pilot.types import Event, EventSpec, EventValue

NO_EVENT = events.OPERATOR.make(0.0, "")
"""The payload of a trigger no event raised (operator inputs, dispatch)."""


class Reactions:
    """The reaction FSM and the state its strategies keep between events."""

    EMITS = (
        events.COMMAND_STARTED,
        events.COMMAND_DONE,
        events.COMMAND_FAILED,
        events.MISSION_COMPLETE,
        events.STATE_CHANGED,
        events.SAFE_STOP,
        events.SAFE_STOP_OVER,
        events.RECOVERY_HOLD,
    )

    def __init__(
        self,
        situation: Situation,
        queues: CommandQueues,
        avoidance: ObstacleAvoidance,
        nodes: NodeMonitor,
    ) -> None:
        self._situation = situation
        self._queues = queues
        self._avoidance = avoidance
        self._nodes = nodes
        self.fsm: StateMachine[ReactionState, Event] = StateMachine(
            REACTION_TABLE,
            guards={
                "tilt_retry_left": self._tilt_retry_left,
                "silence_was_brief": self._silence_was_brief,
            },
            actions={
                "start_front": self._start_front,
                "insert_avoidance": self._insert_avoidance,
                "insert_back_down": self._insert_back_down,
                "insert_escape": self._insert_escape,
                "hold_after_tilt": self._hold_after_tilt,
                "insert_wait_cool": self._insert_wait_cool,
                "complete_goal_command": self._complete_goal_command,
                "fail_front": self._fail_front,
                "hold_blind": self._hold_blind,
                "safe_stop": self._safe_stop,
                "note_stop_cause": self._note_stop_cause,
                "end_safe_stop": self._end_safe_stop,
            },
        )
        self._tilt_recoveries: dict[QueuedCommand, int] = {}
        self._escape_sides: dict[QueuedCommand, Side] = {}
        """The side the last escape of a planner command kept the boundary on."""
        self._queue_full = False
        self._brief_silence_until_s: float | None = None
        """While a safe stop may still end by itself (caused only by silent nodes): the
        latest time every node must be answering again."""

    @staticmethod
    def check_triggers(specs: tuple[EventSpec, ...]) -> None:
        """``TableError`` when a spec names a trigger the table does not have."""
        known = set(REACTION_TABLE.triggers)
        unknown = sorted(f"{s.kind}: {s.trigger}" for s in specs if s.trigger not in known | {None})
        if unknown:
            raise TableError(f"events diagnosed by triggers the reaction FSM lacks: {unknown}")

    @property
    def state(self) -> ReactionState:
        return self.fsm.state

    def fire(self, trigger: str, payload: Event = NO_EVENT) -> None:
        """Fire ``trigger`` (reporting a change of state), then ``queue_full`` if a
        recovery could not be inserted."""
        situation = self._situation
        before = self.fsm.state
        transition = self.fsm.fire(trigger, payload)
        if transition is not None and transition.target != before:
            source, target = state_name(before), state_name(transition.target)
            situation.emit(
                events.STATE_CHANGED.make(
                    situation.now_s,
                    f"{source} -> {target} on {trigger}",
                    source=source,
                    target=target,
                    trigger=trigger,
                )
            )
        if self._queue_full and trigger != "queue_full":
            self.fire("queue_full")
        if trigger == "queue_full":
            self._queue_full = False

    def diagnose(self, event: Event) -> None:
        """Non-nominal diagnosis of one event from the LIFO: fire its declared trigger."""
        assert event.spec.trigger is not None
        self.fire(event.spec.trigger, event)

    def cool_down(self) -> bool:
        """Never drive hot: insert a WAIT_COOL in front, whatever the state; False (and
        a safe stop) when it does not fit."""
        self._insert_wait_cool(NO_EVENT)
        if self._queue_full:
            self.fire("queue_full")
            return False
        return True

    def fail(self, item: QueuedCommand) -> None:
        """``item`` verified FAILED: report it and fire its trigger."""
        failed = events.COMMAND_FAILED.make(
            self._situation.now_s, f"{item.describe()} failed: {item.failure}", **_data(item)
        )
        self._situation.emit(failed)
        self.diagnose(failed)

    def complete(self, queue: BoundedFifo[QueuedCommand], item: QueuedCommand, *, how: str) -> None:
        """Delete ``item`` from ``queue`` as done (``how``: done, passed, given up …)."""
        situation = self._situation
        index = queue.index_of(lambda c: c is item)
        if index is not None:
            queue.delete(index)
        situation.emit(
            events.COMMAND_DONE.make(
                situation.now_s, f"{item.describe()} {how}", how=how, **_data(item)
            )
        )
        self._tilt_recoveries.pop(item, None)
        self._escape_sides.pop(item, None)
        manoeuvre_over = all(c.kind is not CommandKind.AVOIDANCE for c in queue)
        if item.kind is CommandKind.AVOIDANCE and manoeuvre_over:
            self._avoidance.manoeuvre_ended(situation.cycle)
        last = queue is self._queues.mission and queue.index_of(is_planner) is None
        if item.kind is CommandKind.PLANNER and last:
            situation.emit(events.MISSION_COMPLETE.make(situation.now_s, "no planner command left"))

    def forget_recoveries(self) -> None:
        """The queues were rebuilt or emptied of directives: no recovery is counted."""
        self._tilt_recoveries.clear()
        self._escape_sides.clear()

    # --- guards ---------------------------------------------------------------------------

    def _tilt_retry_left(self, _event: Event) -> bool:
        planner = self._queues.current_planner()
        used = self._tilt_recoveries.get(planner, 0) if planner is not None else 0
        return used < self._situation.params.tilt_recoveries

    def _silence_was_brief(self, _event: Event) -> bool:
        until = self._brief_silence_until_s
        return until is not None and self._situation.now_s <= until and not self._nodes.unhealthy

    # --- actions --------------------------------------------------------------------------

    def _start_front(self, _event: Event) -> None:
        situation = self._situation
        front = self._queues.front()
        if front is None or front.started or situation.context is None:
            return
        front.start(situation.context)
        situation.emit(
            events.COMMAND_STARTED.make(
                situation.now_s, f"{front.describe()} started", **_data(front)
            )
        )

    def _insert_in_front(self, kinds: tuple[CommandKind, ...], items: list[QueuedCommand]) -> None:
        if not self._queues.insert_in_front(kinds, items):
            self._queue_full = True

    def _insert_avoidance(self, event: Event) -> None:
        situation = self._situation
        plan = self._avoidance.plan(
            situation.now_s,
            events.OBSTACLE_DETECTED.payload(event),
            pose=situation.pose,
            reference_xy=situation.reference_xy(),
            cycle=situation.cycle,
            cruise_speed_m_s=situation.cruise_speed_m_s,
            params=situation.params.avoidance,
        )
        if plan is None:
            return
        items, planned = plan
        self._insert_in_front((CommandKind.AVOIDANCE,), items)
        situation.emit(planned)

    def _insert_back_down(self, _event: Event) -> None:
        situation = self._situation
        planner = self._queues.current_planner()
        if planner is not None:
            self._tilt_recoveries[planner] = self._tilt_recoveries.get(planner, 0) + 1
            planner.on_back_down()
        item = SlopeBackDown(
            distance_m=situation.params.back_down_m,
            speed_fraction=situation.params.back_down_speed_fraction,
            cruise_speed_m_s=situation.cruise_speed_m_s,
        )
        self._insert_in_front((CommandKind.AVOIDANCE, CommandKind.RECOVERY), [item])

    def _insert_escape(self, _event: Event) -> None:
        situation = self._situation
        planner = self._queues.current_planner()
        goal = planner.goal_xy if planner is not None else None
        if planner is None or goal is None:
            return
        memory = self._avoidance.memory
        last = self._escape_sides.get(planner)
        if last is None:
            side = choose_side(memory.points(), situation.pose, goal)
        else:  # the last escape did not get out: the other way round
            side = Side.LEFT if last is Side.RIGHT else Side.RIGHT
        self._escape_sides[planner] = side
        tuning = situation.tuning
        escape = BoundaryEscape(
            memory=memory,
            goal_xy=goal,
            side=side,
            params=situation.params.trap,
            avoidance=situation.params.avoidance,
            border=tuning.border,
            geometry=tuning.geometry,
        )
        items: list[QueuedCommand] = [escape]
        ref = situation.reference_xy()
        track_m = self._avoidance.track.length_m(ref)
        avoid = situation.params.avoidance
        narrow = is_narrow(
            memory.points(),
            situation.pose,
            half_length_m=avoid.body_half_length_m,
            half_width_m=avoid.body_half_width_m,
        )
        if narrow and track_m > 0.5:
            # A dead end too narrow to turn round in: out the way it came first.
            retrace = TrapRetrace(
                distance_m=track_m - 0.1,
                speed_fraction=1.0,
                cruise_speed_m_s=situation.cruise_speed_m_s,
                track_xy=self._avoidance.track.behind(ref),
                pivot_x_m=tuning.geometry.pivot_x_m,
            )
            items = [retrace, escape]
        self._insert_in_front((CommandKind.AVOIDANCE, CommandKind.RECOVERY), items)

    def _hold_after_tilt(self, event: Event) -> None:
        queue = self._queues.active()
        self._queues.mode = Mode.HOLD
        if queue is not None:
            queue.delete_where(lambda c: c.kind in (CommandKind.AVOIDANCE, CommandKind.RECOVERY))
        self._situation.emit(
            events.RECOVERY_HOLD.make(
                self._situation.now_s, f"large tilt again ({event.message}): mission held"
            )
        )

    def _insert_wait_cool(self, _event: Event) -> None:
        timeout_s = self._situation.params.cool_timeout_s
        self._insert_in_front((CommandKind.COOLING,), [WaitCool(timeout_s=timeout_s)])

    def _complete_goal_command(self, _event: Event) -> None:
        queue = self._queues.active()
        front = queue.peek() if queue is not None else None
        if queue is not None and front is not None and front.kind is CommandKind.PLANNER:
            self.complete(queue, front, how="passed")

    def _fail_front(self, _event: Event) -> None:
        queue = self._queues.active()
        if queue is not None and queue.peek() is not None:
            queue.delete(0)
        self._queues.mode = Mode.HOLD
        self._situation.emit(
            events.RECOVERY_HOLD.make(self._situation.now_s, "command failed: mission held")
        )

    def _hold_blind(self, _event: Event) -> None:
        self._queues.mode = Mode.HOLD  # the event says why; the operator resumes

    def _safe_stop(self, event: Event) -> None:
        situation = self._situation
        silence = event.spec is events.NODE_SILENT
        self._brief_silence_until_s = (
            situation.now_s + situation.params.silent_resume_s if silence else None
        )
        situation.emit(
            events.SAFE_STOP.make(
                situation.now_s, f"safe stop: {event.message}; disarm and re-arm to resume"
            )
        )

    def _note_stop_cause(self, event: Event) -> None:
        if event.spec is not events.NODE_SILENT:
            self._brief_silence_until_s = None

    def _end_safe_stop(self, event: Event) -> None:
        situation = self._situation
        self._brief_silence_until_s = None
        situation.emit(
            events.SAFE_STOP_OVER.make(
                situation.now_s,
                f"safe stop over: {event.message} within "
                f"{situation.params.silent_resume_s * 1000:.0f} ms; resuming",
            )
        )


def _data(item: QueuedCommand) -> dict[str, EventValue]:
    data: dict[str, EventValue] = {"command": item.describe(), "kind": item.kind.value}
    if item.seq is not None:
        data["seq"] = item.seq
    return data
