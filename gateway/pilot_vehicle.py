"""``PilotVehicle``: the MAVLink endpoint's ``VehicleModel``, implemented on the pilot.

The endpoint decodes and validates the wire; this adapter turns its requests into the
pilot's operator inputs (``PilotingLayer.arm``, ``set_mode``, ``load_mission`` …) and the pilot's
telemetry into the endpoint's snapshot. Parameters are the pilot's live tunables
(``pilot.tunables``), each effective from the next cycle.
"""

from __future__ import annotations

from collections.abc import Sequence

from gateway.mavlink.model import ACCEPTED, MissionState, Outcome, ParamSpec, Result, Snapshot
from pilot.commands import PlannerCommand
from pilot.layer import PilotingLayer
from pilot.outputs import Mode, Reply, RoverStatus, Telemetry
from pilot.reaction_table import ReactionState
from pilot.tunables import pilot_tunables
from pilot.types import ImuSample, Pose2D


def _outcome(reply: Reply, *, refused: Result = Result.DENIED) -> Outcome:
    return ACCEPTED if reply.accepted else Outcome(refused, reply.reason)


class PilotVehicle:
    """``VehicleModel`` over a ``PilotingLayer`` (called from the service loop's thread only)."""

    def __init__(self, pilot: PilotingLayer) -> None:
        self._pilot = pilot
        self._default_speed_m_s = pilot.params.cruise_speed_m_s
        self._last: Telemetry | None = None
        self._imu: ImuSample | None = None
        self._complete = False
        self._started = False
        self._arming_refused: str | None = None
        self._tunables = {t.name: t for t in pilot_tunables(pilot)}

    # -- fed by the runtime every cycle ------------------------------------------------

    def update(self, telemetry: Telemetry, imu: ImuSample | None) -> None:
        """The pilot's telemetry and the IMU sample of the cycle just run."""
        self._last = telemetry
        if imu is not None:
            self._imu = imu
        if telemetry.mode is Mode.AUTO and telemetry.command is not None:
            self._started = True  # the pilot has dispatched a mission item

    def refuse_arming(self, reason: str) -> None:
        """From now on, arm requests are refused with ``reason`` (the service is stopping)."""
        self._arming_refused = reason

    def mission_complete(self) -> None:
        """The pilot reported the mission complete (its MISSION_COMPLETE event)."""
        self._complete = True

    # -- VehicleModel --------------------------------------------------------------------

    def snapshot(self) -> Snapshot:
        pilot, last = self._pilot, self._last
        pose = last.pose if last is not None else Pose2D(0.0, 0.0, 0.0)  # before a cycle
        estimate = last.estimate if last is not None else None
        speed = estimate.speed_m_s if estimate is not None else 0.0  # measured, not commanded
        status = RoverStatus(
            mode=pilot.mode,
            armed=pilot.armed,
            pose=pose,
            healthy=pilot.state is not ReactionState.SAFE_STOP,
            speed_m_s=speed,
            mission_index=self._mission_index(),
            distance_to_goal_m=last.distance_to_goal_m if last is not None else None,
        )
        return Snapshot(status=status, imu=self._imu, mission_state=self._mission_state())

    def _mission_index(self) -> int | None:
        """The item being executed; once the mission is complete, its last item (as
        ArduPilot reports it), not the 'no item' the pilot's queue shows then."""
        if self._complete and self._pilot.mission:
            return len(self._pilot.mission) - 1
        last = self._last
        return last.mission_index if last is not None else None

    def _mission_state(self) -> MissionState:
        pilot = self._pilot
        if not pilot.mission:
            return MissionState.NO_MISSION
        if self._complete:
            return MissionState.COMPLETE
        if not self._started:
            return MissionState.NOT_STARTED
        running = (
            pilot.mode is Mode.AUTO and pilot.armed and pilot.state is not ReactionState.SAFE_STOP
        )
        return MissionState.ACTIVE if running else MissionState.PAUSED

    def arm(self, armed: bool) -> Outcome:
        if armed and self._arming_refused is not None:
            return Outcome(Result.TEMPORARILY_REJECTED, self._arming_refused)
        return _outcome(self._pilot.arm() if armed else self._pilot.disarm())

    def set_mode(self, mode: Mode) -> Outcome:
        return _outcome(self._pilot.set_mode(mode))

    def load_mission(self, commands: Sequence[PlannerCommand]) -> Outcome:
        pilot = self._pilot
        if pilot.armed and pilot.mode is Mode.AUTO and pilot.mission:
            return Outcome(
                Result.TEMPORARILY_REJECTED,
                "a mission cannot be replaced while running: HOLD first",
            )
        reply = pilot.load_mission(commands) if commands else pilot.clear_mission()
        if reply.accepted:
            self._complete = self._started = False
        return _outcome(reply)

    def start_mission(self, first_index: int) -> Outcome:
        pilot = self._pilot
        if not pilot.mission:
            return Outcome(Result.DENIED, "no mission loaded")
        reply = pilot.set_current(first_index)
        if not reply.accepted:
            return _outcome(reply)
        self._complete = False
        return _outcome(pilot.set_mode(Mode.AUTO))

    def set_current_index(self, index: int) -> Outcome:
        reply = self._pilot.set_current(index)
        if reply.accepted:
            self._complete = False
        return _outcome(reply)

    def set_speed(self, speed_m_s: float | None) -> Outcome:
        target = self._default_speed_m_s if speed_m_s is None else speed_m_s
        return _outcome(self._pilot.set_speed(target))

    def set_guided_target(self, x_m: float, y_m: float) -> Outcome:
        if self._pilot.mode is not Mode.GUIDED:
            return Outcome(Result.DENIED, "guided targets need GUIDED mode")
        return _outcome(self._pilot.set_guided_target(x_m, y_m))

    def parameters(self) -> Sequence[ParamSpec]:
        return [
            ParamSpec(t.name, t.default, t.min_value, t.max_value, t.unit, t.description)
            for t in self._tunables.values()
        ]

    def get_param(self, name: str) -> float:
        return self._tunables[name].get()

    def set_param(self, name: str, value: float) -> Outcome:
        tunable = self._tunables.get(name)
        if tunable is None:
            return Outcome(Result.DENIED, f"no parameter {name}")
        try:
            tunable.set(value)
        except ValueError as exc:
            return Outcome(Result.DENIED, str(exc))
        return ACCEPTED
