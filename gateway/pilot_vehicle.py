"""``PilotVehicle``: the MAVLink endpoint's ``VehicleModel``, implemented on the pilot.

The endpoint decodes and validates the wire; this adapter turns its requests into the
pilot's operator inputs (``PilotingLayer.arm``, ``set_mode``, ``load_mission`` …) and the pilot's
telemetry into the endpoint's snapshot. Parameters are the pilot's live tunables
(``pilot.tunables``), each effective from the next cycle.

It also holds what the pilot does not know: the geodetic origin and home, the mission's
DO_CHANGE_SPEED items (applied when the mission reaches the next navigation item), and
the hold after a restart (``hold``: arming is refused with its reason until the operator
confirms the restored pose or re-localizes). Its own events (origin, home, the end of a
hold) are taken with ``drain_events``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from gateway import events as service_events
from gateway.geodesy import GeoOrigin
from gateway.mavlink.mission_codec import MissionCommand, SpeedChange
from gateway.mavlink.model import (
    ACCEPTED,
    MissionState,
    Outcome,
    ParamSpec,
    Result,
    Sensors,
    SensorState,
    Snapshot,
)
from pilot.commands import PlannerCommand
from pilot.layer import PilotingLayer
from pilot.outputs import Mode, Reply, RoverStatus, Telemetry
from pilot.reaction_table import ReactionState
from pilot.tunables import pilot_tunables
from pilot.types import Event, EventSpec, ImuSample, NodeHealth, Pose2D, Samples


def _outcome(reply: Reply, *, refused: Result = Result.DENIED) -> Outcome:
    return ACCEPTED if reply.accepted else Outcome(refused, reply.reason)


@dataclass(frozen=True, slots=True, kw_only=True)
class Health:
    """What the runtime measures each cycle for SYS_STATUS: the drives' bus voltage
    (None: no diagnostics yet), the cycle load (0..1), and whether stereo is expected
    and a map is recent."""

    bus_voltage_v: float | None = None
    load: float | None = None
    stereo_expected: bool = False
    stereo_recent: bool = False


class PilotVehicle:
    """``VehicleModel`` over a ``PilotingLayer`` (called from the service loop's thread only)."""

    def __init__(
        self,
        pilot: PilotingLayer,
        *,
        origin: GeoOrigin | None = None,
        home: Pose2D | None = None,
    ) -> None:
        self._pilot = pilot
        self._default_speed_m_s = pilot.params.cruise_speed_m_s
        self._last: Telemetry | None = None
        self._imu: ImuSample | None = None
        self._samples: Samples | None = None
        self._health = Health()
        self._complete = False
        self._started = False
        self._arming_refused: str | None = None
        self._tunables = {t.name: t for t in pilot_tunables(pilot)}
        self.origin = origin
        self.home = home if home is not None else Pose2D(0.0, 0.0, 0.0)
        self.hold: str | None = None
        """Why arming is refused after a restart (None: no hold)."""
        self.relocalizations = 0
        """How many times the pose was set (the next cycle's telemetry has the new one)."""
        self._speed_at: dict[int, SpeedChange] = {}
        self._wire_count = 0
        self._running_seq: int | None = None
        self._events: list[Event] = []

    # -- fed by the runtime every cycle ------------------------------------------------

    def update(
        self, telemetry: Telemetry, imu: ImuSample | None, samples: Samples | None = None
    ) -> None:
        """The pilot's telemetry and the samples of the cycle just run."""
        self._last = telemetry
        if imu is not None:
            self._imu = imu
        if samples is not None:
            self._samples = samples
        if telemetry.mode is Mode.AUTO and telemetry.command is not None:
            self._started = True  # the pilot has dispatched a mission item
        seq = telemetry.mission_index if telemetry.mode is Mode.AUTO else None
        if seq is not None and seq != self._running_seq:
            change = self._speed_at.get(seq)
            if change is not None and not change.restore_default and change.speed_m_s:
                self._pilot.set_speed(change.speed_m_s)
            elif change is not None and change.restore_default:
                self._pilot.set_speed(self._default_speed_m_s)
        self._running_seq = seq

    def update_health(self, health: Health) -> None:
        self._health = health

    def refuse_arming(self, reason: str) -> None:
        """From now on, arm requests are refused with ``reason`` (the service is stopping)."""
        self._arming_refused = reason

    def mission_complete(self) -> None:
        """The pilot reported the mission complete (its MISSION_COMPLETE event)."""
        self._complete = True

    def hold_for_operator(self, reason: str) -> None:
        """After a restart: refuse arming with ``reason`` until ``confirm_pose`` or
        ``relocalize``."""
        self.hold = reason

    def drain_events(self) -> list[Event]:
        events, self._events = self._events, []
        return events

    def _event(self, spec: EventSpec, message: str, **data: float | str) -> None:
        now_s = self._last.stamp_s if self._last is not None else 0.0
        self._events.append(spec.make(now_s, message, **data))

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
        return Snapshot(
            status=status,
            imu=self._imu,
            mission_state=self._mission_state(),
            battery_voltage_v=self._health.bus_voltage_v,
            load=self._health.load,
            sensors=self._sensors(),
            origin=self.origin,
            home=self.home,
        )

    def _sensors(self) -> Sensors:
        samples, pilot = self._samples, self._pilot
        imu = self._imu
        gyro = SensorState(imu is not None, imu is not None, imu is not None and imu.valid)
        drives = SensorState()
        if samples is not None:
            drive_health = [
                h for node, h in samples.node_health.items() if not node.startswith("IMU")
            ]
            drives = SensorState(
                True,
                pilot.armed,
                bool(drive_health) and all(h is NodeHealth.OK for h in drive_health),
            )
        health = self._health
        stereo = SensorState(health.stereo_expected, health.stereo_expected, health.stereo_recent)
        volts = health.bus_voltage_v
        battery = SensorState(volts is not None, volts is not None, volts is not None)
        arm_ok = (
            self.hold is None
            and self._arming_refused is None
            and pilot.state is not ReactionState.SAFE_STOP
            and not pilot.monitors.nodes.unhealthy
        )
        return Sensors(
            gyro=gyro,
            drives=drives,
            stereo=stereo,
            battery=battery,
            prearm=SensorState(True, True, arm_ok or pilot.armed),
        )

    def _mission_index(self) -> int | None:
        """The item being executed; once the mission is complete, its last item (as
        ArduPilot reports it), not the 'no item' the pilot's queue shows then."""
        if self._complete and self._wire_count:
            return self._wire_count - 1
        last = self._last
        return last.mission_index if last is not None else None

    def _mission_state(self) -> MissionState:
        pilot = self._pilot
        if not self._wire_count:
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
        if armed and self.hold is not None:
            return Outcome(Result.DENIED, self.hold)
        return _outcome(self._pilot.arm() if armed else self._pilot.disarm())

    def set_mode(self, mode: Mode) -> Outcome:
        return _outcome(self._pilot.set_mode(mode))

    def load_mission(self, commands: Sequence[MissionCommand]) -> Outcome:
        pilot = self._pilot
        if pilot.armed and pilot.mode is Mode.AUTO and pilot.mission:
            return Outcome(
                Result.TEMPORARILY_REJECTED,
                "a mission cannot be replaced while running: HOLD first",
            )
        planner: list[PlannerCommand] = []
        speed_at: dict[int, SpeedChange] = {}
        pending: SpeedChange | None = None
        for command in commands:
            if isinstance(command, SpeedChange):
                pending = command
                continue
            planner.append(command)
            if pending is not None and command.seq is not None:
                speed_at[command.seq] = pending
                pending = None
        reply = pilot.load_mission(planner) if planner else pilot.clear_mission()
        if reply.accepted:
            self._complete = self._started = False
            self._speed_at = speed_at
            self._wire_count = len(commands) if planner else 0
            self._running_seq = None
        return _outcome(reply)

    def _index_of(self, seq: int) -> int | None:
        """The pilot's index of the first navigation item at or after item ``seq``."""
        for index, spec in enumerate(self._pilot.mission):
            if spec.seq is not None and spec.seq >= seq:
                return index
        return None

    def start_mission(self, first_index: int) -> Outcome:
        pilot = self._pilot
        if not pilot.mission:
            return Outcome(Result.DENIED, "no mission loaded")
        outcome = self.set_current_index(first_index)
        if not outcome.accepted:
            return outcome
        return _outcome(pilot.set_mode(Mode.AUTO))

    def set_current_index(self, index: int) -> Outcome:
        pilot_index = self._index_of(index)
        if pilot_index is None:
            return Outcome(Result.DENIED, f"no navigation item at or after item {index}")
        reply = self._pilot.set_current(pilot_index)
        if reply.accepted:
            self._complete = False
            self._running_seq = None
        return _outcome(reply)

    def set_speed(self, speed_m_s: float | None) -> Outcome:
        target = self._default_speed_m_s if speed_m_s is None else speed_m_s
        return _outcome(self._pilot.set_speed(target))

    def set_guided_target(self, x_m: float, y_m: float) -> Outcome:
        if self._pilot.mode is not Mode.GUIDED:
            return Outcome(Result.DENIED, "guided targets need GUIDED mode")
        return _outcome(self._pilot.set_guided_target(x_m, y_m))

    def set_origin(self, origin: GeoOrigin) -> Outcome:
        if self._pilot.armed:
            return Outcome(Result.TEMPORARILY_REJECTED, "disarm before moving the origin")
        self.origin = origin
        self._event(
            service_events.ORIGIN_SET,
            f"origin {origin.lat_deg:.7f}, {origin.lon_deg:.7f}, {origin.alt_m:.2f} m; "
            f"world x at {origin.heading_deg:g} deg",
        )
        return ACCEPTED

    def set_home(self, x_m: float, y_m: float) -> Outcome:
        if self._pilot.armed and self._pilot.mode is Mode.AUTO:
            return Outcome(Result.TEMPORARILY_REJECTED, "HOLD or disarm before moving home")
        self.home = Pose2D(x_m, y_m, 0.0)
        self._event(service_events.HOME_SET, f"home at ({x_m:.3f}, {y_m:.3f}) m")
        return ACCEPTED

    def confirm_pose(self) -> Outcome:
        if self.hold is None:
            return ACCEPTED
        self.hold = None
        pose = self._last.pose if self._last is not None else None
        where = f" at ({pose.x_m:.3f}, {pose.y_m:.3f}) m" if pose is not None else ""
        self._event(service_events.POSE_CONFIRMED, f"restored pose{where} confirmed")
        return ACCEPTED

    def relocalize(self, pose: Pose2D) -> Outcome:
        reply = self._pilot.relocalize(pose)
        if not reply.accepted:
            return _outcome(reply, refused=Result.TEMPORARILY_REJECTED)
        self.hold = None
        self.relocalizations += 1
        self._event(
            service_events.RELOCALIZED,
            f"pose set to ({pose.x_m:.3f}, {pose.y_m:.3f}) m, {pose.heading_rad:.4f} rad",
            x_m=pose.x_m,
            y_m=pose.y_m,
            heading_rad=pose.heading_rad,
        )
        return ACCEPTED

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

    def param_values(self) -> dict[str, float]:
        """Every tunable's live value, by name."""
        return {name: t.get() for name, t in self._tunables.items()}
