"""``PilotVehicle``: the MAVLink endpoint's ``VehicleModel``, implemented on the pilot.

The endpoint decodes and validates the wire; this adapter turns its requests into the
pilot's operator inputs (``Pilot.arm``, ``set_mode``, ``load_mission`` …) and the pilot's
telemetry into the endpoint's snapshot. Parameters are the pilot's live tunables: each
``Tunable`` names how to read and how to change one value while the rover runs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from gateway.mavlink.model import (
    ACCEPTED,
    MissionState,
    Mode,
    Outcome,
    ParamSpec,
    Result,
    Telemetry,
)
from pilot.commands import PlannerCommand
from pilot.elevation import ElevationMapper
from pilot.piloting import Mode as PilotMode
from pilot.piloting import Pilot, Reply
from pilot.piloting import Telemetry as PilotTelemetry
from pilot.types import ImuSample, Pose2D


@dataclass(frozen=True)
class Tunable:
    """A live parameter: its MAVLink spec, a getter and a setter on the running pilot."""

    spec: ParamSpec
    get: Callable[[], float]
    set: Callable[[float], None]


def _outcome(reply: Reply, *, refused: Result = Result.DENIED) -> Outcome:
    return ACCEPTED if reply.accepted else Outcome(refused, reply.reason)


class PilotVehicle:
    """``VehicleModel`` over a ``Pilot`` (called from the service loop's thread only)."""

    def __init__(self, pilot: Pilot, *, mapper: ElevationMapper | None = None) -> None:
        self._pilot = pilot
        self._mapper = mapper
        self._default_speed_m_s = pilot.params.cruise_speed_m_s
        self._last: PilotTelemetry | None = None
        self._imu: ImuSample | None = None
        self._complete = False
        self._arming_refused: str | None = None
        self._tunables = {t.spec.name: t for t in self._make_tunables()}

    # -- fed by the runtime every cycle ------------------------------------------------

    def update(self, telemetry: PilotTelemetry, imu: ImuSample | None) -> None:
        """The pilot's telemetry and the IMU sample of the cycle just run."""
        self._last = telemetry
        if imu is not None:
            self._imu = imu

    def refuse_arming(self, reason: str) -> None:
        """From now on, arm requests are refused with ``reason`` (the service is stopping)."""
        self._arming_refused = reason

    def mission_complete(self) -> None:
        """The pilot reported the mission complete (its MISSION_COMPLETE event)."""
        self._complete = True

    # -- VehicleModel --------------------------------------------------------------------

    def telemetry(self) -> Telemetry:
        pilot, last, imu = self._pilot, self._last, self._imu
        pose = last.pose if last is not None else Pose2D(0.0, 0.0, 0.0)  # before a cycle
        speed = last.motion.speed_m_s if last is not None else 0.0
        return Telemetry(
            mode=Mode(pilot.mode.value),
            armed=pilot.armed,
            pose=pose,
            roll_rad=imu.roll_rad if imu is not None else 0.0,
            pitch_rad=imu.pitch_rad if imu is not None else 0.0,
            rate_x_rad_s=imu.rate_x_rad_s if imu is not None else 0.0,
            rate_y_rad_s=imu.rate_y_rad_s if imu is not None else 0.0,
            rate_z_rad_s=imu.rate_z_rad_s if imu is not None else 0.0,
            velocity_x_m_s=speed * math.cos(pose.heading_rad),
            velocity_y_m_s=speed * math.sin(pose.heading_rad),
            mission_index=self._mission_index(),
            mission_state=self._mission_state(),
            distance_to_goal_m=last.distance_to_goal_m if last is not None else None,
            healthy=pilot.state != "SAFE_STOP",
        )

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
        if pilot.mode is PilotMode.AUTO and pilot.armed:
            return MissionState.ACTIVE
        last = self._last
        started = last is not None and last.mission_index not in (None, 0)
        return MissionState.PAUSED if started else MissionState.NOT_STARTED

    def arm(self, armed: bool) -> Outcome:
        if armed and self._arming_refused is not None:
            return Outcome(Result.TEMPORARILY_REJECTED, self._arming_refused)
        return _outcome(self._pilot.arm() if armed else self._pilot.disarm())

    def set_mode(self, mode: Mode) -> Outcome:
        return _outcome(self._pilot.set_mode(PilotMode(mode.value)))

    def load_mission(self, commands: Sequence[PlannerCommand]) -> Outcome:
        pilot = self._pilot
        if pilot.armed and pilot.mode is PilotMode.AUTO and pilot.mission:
            return Outcome(
                Result.TEMPORARILY_REJECTED,
                "a mission cannot be replaced while running: HOLD first",
            )
        reply = pilot.load_mission(commands) if commands else pilot.clear_mission()
        if reply.accepted:
            self._complete = False
        return _outcome(reply)

    def start_mission(self, first_index: int) -> Outcome:
        pilot = self._pilot
        if not pilot.mission:
            return Outcome(Result.DENIED, "no mission loaded")
        reply = pilot.set_current(first_index)
        if not reply.accepted:
            return _outcome(reply)
        self._complete = False
        return _outcome(pilot.set_mode(PilotMode.AUTO))

    def set_current_index(self, index: int) -> Outcome:
        reply = self._pilot.set_current(index)
        if reply.accepted:
            self._complete = False
        return _outcome(reply)

    def set_speed(self, speed_m_s: float | None) -> Outcome:
        target = self._default_speed_m_s if speed_m_s is None else speed_m_s
        return _outcome(self._pilot.set_speed(target))

    def set_guided_target(self, x_m: float, y_m: float) -> Outcome:
        if self._pilot.mode is not PilotMode.GUIDED:
            return Outcome(Result.DENIED, "guided targets need GUIDED mode")
        return _outcome(self._pilot.set_guided_target(x_m, y_m))

    def parameters(self) -> Sequence[ParamSpec]:
        return [t.spec for t in self._tunables.values()]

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

    # -- the tunables ------------------------------------------------------------------

    def _make_tunables(self) -> list[Tunable]:
        pilot = self._pilot
        params = pilot.params

        def set_speed(value: float) -> None:
            reply = pilot.set_speed(value)
            if not reply.accepted:
                raise ValueError(reply.reason)

        def set_tilt(value: float) -> None:
            if value <= pilot.tilt.clear_rad:
                raise ValueError(f"TILT_MAX must exceed the clear level {pilot.tilt.clear_rad:.3f}")
            pilot.tilt.limit_rad = value

        def set_hot(value: float) -> None:
            if value <= pilot.temperature.resume_c:
                raise ValueError(
                    f"TEMP_HOT must exceed the resume level {pilot.temperature.resume_c} degC"
                )
            pilot.temperature.hot_c = value

        def set_resume(value: float) -> None:
            if value >= pilot.temperature.hot_c:
                raise ValueError(f"TEMP_RESUME must be under TEMP_HOT {pilot.temperature.hot_c}")
            pilot.temperature.resume_c = value

        tunables = [
            Tunable(
                ParamSpec(
                    "CRUISE_SPEED",
                    params.cruise_speed_m_s,
                    0.01,
                    params.max_speed_m_s,
                    "m/s",
                    "nominal driving speed",
                ),
                lambda: pilot.cruise_speed_m_s,
                set_speed,
            ),
            Tunable(
                ParamSpec(
                    "TILT_MAX",
                    pilot.tilt.limit_rad,
                    0.05,
                    0.8,
                    "rad",
                    "tilt (roll or pitch) that triggers the tilt recovery",
                ),
                lambda: pilot.tilt.limit_rad,
                set_tilt,
            ),
            Tunable(
                ParamSpec(
                    "TEMP_HOT",
                    pilot.temperature.hot_c,
                    30.0,
                    150.0,
                    "degC",
                    "winding temperature that pauses the rover to cool",
                ),
                lambda: pilot.temperature.hot_c,
                set_hot,
            ),
            Tunable(
                ParamSpec(
                    "TEMP_RESUME",
                    pilot.temperature.resume_c,
                    20.0,
                    140.0,
                    "degC",
                    "winding temperature at which driving resumes",
                ),
                lambda: pilot.temperature.resume_c,
                set_resume,
            ),
            Tunable(
                ParamSpec(
                    "GOAL_PASSED_R",
                    pilot.passed_goal.radius_m,
                    0.05,
                    5.0,
                    "m",
                    "passed-goal monitor radius",
                ),
                lambda: pilot.passed_goal.radius_m,
                lambda v: setattr(pilot.passed_goal, "radius_m", v),
            ),
        ]
        mapper = self._mapper
        if mapper is not None:

            def set_count(value: float) -> None:
                mapper.params = dataclasses.replace(
                    mapper.params, occupied_count_threshold=round(value)
                )

            def set_height(value: float) -> None:
                mapper.params = dataclasses.replace(mapper.params, elevation_threshold_m=value)

            tunables += [
                Tunable(
                    ParamSpec(
                        "OBST_COUNT",
                        float(mapper.params.occupied_count_threshold),
                        1.0,
                        100.0,
                        "",
                        "high fine cells that make a 3x3 cell occupied",
                    ),
                    lambda: float(mapper.params.occupied_count_threshold),
                    set_count,
                ),
                Tunable(
                    ParamSpec(
                        "OBST_HEIGHT",
                        mapper.params.elevation_threshold_m,
                        0.02,
                        0.5,
                        "m",
                        "height above the ground plane of a high elevation",
                    ),
                    lambda: mapper.params.elevation_threshold_m,
                    set_height,
                ),
            ]
        return tunables
