"""``Dispatcher``: forward control's dispatch over the active command queue.

ArduPilot's start / verify pattern: the item at the front of the active queue is started
(the reaction FSM's state follows its kind), verified each cycle (done → deleted and the
next one dispatched in the same cycle; failed → the mission is held), and asked for this
cycle's body motion — gated by the remembered obstacles when the item asks for it
(``QueuedCommand.obstacle_gate``; ``docs/piloting.md`` §4).
"""

from __future__ import annotations

from pilot.avoidance import ObstacleAvoidance
from pilot.command_queues import CommandQueues
from pilot.commands import CommandContext, CommandKind, QueuedCommand, Status
from pilot.motion import BodyMotion
from pilot.reaction_table import DISPATCH_TRIGGERS, STOPPED
from pilot.reactions import Reactions
from pilot.situation import Situation


class Dispatcher:
    """Starts, verifies and completes the items of the active queue."""

    def __init__(
        self,
        situation: Situation,
        queues: CommandQueues,
        reactions: Reactions,
        avoidance: ObstacleAvoidance,
    ) -> None:
        self._situation = situation
        self._queues = queues
        self._reactions = reactions
        self._avoidance = avoidance

    def dispatch(self, ctx: CommandContext, *, motors_hot: bool) -> QueuedCommand | None:
        """Start, verify and complete queue items; return the one driving this cycle."""
        reactions = self._reactions
        for _ in range(self._situation.params.max_dispatch_per_cycle):
            if reactions.state in STOPPED:
                return None
            queue = self._queues.active()
            if queue is None:
                if reactions.fsm.can_fire("hold"):
                    reactions.fire("hold")
                return None
            front = queue.peek()
            if front is None:
                if reactions.fsm.can_fire("queue_empty"):
                    reactions.fire("queue_empty")
                return None
            if motors_hot and front.kind is not CommandKind.COOLING:
                # Never drive hot: whatever the state when the motors overheated.
                if not reactions.cool_down():
                    return None
                continue
            trigger = front.kind.dispatch_trigger
            if not front.started or reactions.state is not DISPATCH_TRIGGERS[trigger]:
                reactions.fire(trigger)
            status = front.verify(ctx)
            if status is Status.RUNNING:
                return front
            if status is Status.FAILED:
                reactions.fail(front)
                return None
            reactions.complete(queue, front, how="done")
        # Out of dispatches for this cycle: drive only an item that is already running.
        front = self._queues.front()
        if front is not None and front.started:
            return front
        return None

    def motion(self, front: QueuedCommand, ctx: CommandContext) -> BodyMotion:
        """``front``'s motion this cycle, gated by the remembered obstacles as it asks."""
        motion = front.motion(ctx)
        gate = front.obstacle_gate()
        if gate is None:
            return motion
        situation = self._situation
        gated = self._avoidance.gate(
            motion, gate, pose=situation.pose, params=situation.params.avoidance
        )
        if gated is None and gate.give_up_when_blocked:
            # Even the least of the turn sweeps into a remembered rock: the item is
            # given up and MOVE_TO's gated steering takes over.
            queue = self._queues.active()
            if queue is not None:
                self._reactions.complete(queue, front, how="given up: a remembered rock ahead")
            return BodyMotion(motion.speed_m_s, 0.0)
        return gated if gated is not None else motion  # else: the rules act on the maps
