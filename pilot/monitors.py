"""Non-nominal monitors: discrepancies between actual and allowable states (paper §2, §5).

Each monitor is a small object updated once per cycle with that cycle's data; it returns
the events it raises *on a change of condition* (edge-triggered, with hysteresis where a
value is noisy), declares them in ``EMITS``, and reports its state in ``telemetry()``.
The recovery each event leads to is applied by the reaction FSM (``pilot.reactions``)
and is listed with each monitor below and in ``docs/piloting.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

from pilot import events
from pilot.params import PilotParams
from pilot.types import (
    Event,
    EventSpec,
    EventValue,
    ImuSample,
    NodeHealth,
    Pose2D,
    Samples,
    SteerSample,
    WheelSample,
)


class TiltMonitor:
    """Large tilt: |roll| or |pitch| above ``limit_rad``.

    Raises ``tilt.large`` when the tilt goes over ``limit_rad`` and ``tilt.cleared`` when
    both come back under ``clear_rad`` (hysteresis). An IMU sample that is missing or
    invalid changes nothing (a silent IMU is the node monitor's business).

    Recovery: stop and back down (``back_down_m`` straight backwards, inserted in front of
    the current command); a second large tilt on the same planner command holds the
    mission for the operator.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.LARGE_TILT, events.TILT_CLEARED)

    def __init__(
        self, *, limit_rad: float = math.radians(25.0), clear_rad: float = math.radians(20.0)
    ) -> None:
        if not 0 < clear_rad <= limit_rad < math.pi / 2:
            raise ValueError(
                "tilt monitor: need 0 < clear_rad <= limit_rad < pi/2, "
                f"got {clear_rad}, {limit_rad}"
            )
        self.limit_rad = limit_rad
        self.clear_rad = clear_rad
        self.tilted = False
        self.roll_rad = 0.0
        self.pitch_rad = 0.0

    def update(self, now_s: float, imu: ImuSample | None) -> list[Event]:
        if imu is None or not imu.valid:
            return []
        self.roll_rad, self.pitch_rad = imu.roll_rad, imu.pitch_rad
        tilt = max(abs(imu.roll_rad), abs(imu.pitch_rad))
        if not self.tilted and tilt > self.limit_rad:
            self.tilted = True
            return [
                events.LARGE_TILT.make(
                    now_s,
                    f"large tilt: roll {math.degrees(imu.roll_rad):.1f} deg, "
                    f"pitch {math.degrees(imu.pitch_rad):.1f} deg",
                    roll_rad=imu.roll_rad,
                    pitch_rad=imu.pitch_rad,
                )
            ]
        if self.tilted and tilt < self.clear_rad:
            self.tilted = False
            return [events.TILT_CLEARED.make(now_s, "tilt back under the limit")]
        return []

    def telemetry(self) -> dict[str, EventValue]:
        return {"tilted": self.tilted, "roll_rad": self.roll_rad, "pitch_rad": self.pitch_rad}


class OverTemperatureMonitor:
    """Motor over-temperature: a wheel's winding temperature above ``hot_c`` (°C).

    Raises ``motor.overtemp`` when the first wheel goes over ``hot_c`` and
    ``motor.cooled`` once every wheel with a known temperature is at or under
    ``resume_c``. Wheels without a diagnostics frame yet (temperature None) are ignored.

    Recovery: pause — a WAIT_COOL directive inserted in front of the current command holds
    zero speed with the drives enabled (no current, so the windings cool; the rover holds
    on a slope) until ``motor.cooled``; then the command resumes.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.MOTOR_OVERTEMP, events.MOTOR_COOLED)

    def __init__(self, *, hot_c: float = 70.0, resume_c: float = 55.0) -> None:
        if not resume_c < hot_c:
            raise ValueError(f"temperature monitor: need resume_c < hot_c, got {resume_c}, {hot_c}")
        self.hot_c = hot_c
        self.resume_c = resume_c
        self.hot = False
        self.max_temperature_c: float | None = None

    def update(
        self, now_s: float, wheels: Sequence[WheelSample], *, names: Sequence[str]
    ) -> list[Event]:
        known = [
            (n, w.temperature_c)
            for n, w in zip(names, wheels, strict=True)
            if w.temperature_c is not None
        ]
        if not known:
            return []
        name, hottest = max(known, key=lambda pair: pair[1])
        self.max_temperature_c = hottest
        if not self.hot and hottest > self.hot_c:
            self.hot = True
            return [
                events.MOTOR_OVERTEMP.make(
                    now_s,
                    f"wheel {name} motor at {hottest:.0f} C (limit {self.hot_c:.0f} C): pausing",
                    wheel=name,
                    temperature_c=hottest,
                )
            ]
        if self.hot and hottest <= self.resume_c:
            self.hot = False
            return [
                events.MOTOR_COOLED.make(
                    now_s, f"motors cooled to {hottest:.0f} C: resuming", temperature_c=hottest
                )
            ]
        return []

    def telemetry(self) -> dict[str, EventValue]:
        out: dict[str, EventValue] = {"hot": self.hot}
        if self.max_temperature_c is not None:
            out["max_temperature_c"] = self.max_temperature_c
        return out


class PassedGoalMonitor:
    """The paper's *final condition*: the goal has been passed.

    Armed while the current goal (world frame) lies ahead of the rover (|bearing| < 90°);
    raises ``goal.passed`` when an armed goal comes abeam or behind it (|bearing| ≥ 90°)
    within ``radius_m`` — the rover went by the goal without reaching the command's
    arrival tolerance. ``enabled=False`` deactivates it, as in the paper's Fig. 11
    experiment: the fuzzy controller then turns the rover back to the overpassed goal.

    Recovery: the goal command is completed (deleted from the command queue as done) and
    the next command is dispatched.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.PASSED_GOAL,)

    def __init__(self, *, radius_m: float = 0.30, enabled: bool = True) -> None:
        if radius_m <= 0:
            raise ValueError(f"passed-goal monitor: radius_m must be > 0, got {radius_m}")
        self.radius_m = radius_m
        self.enabled = enabled
        self._goal: tuple[float, float] | None = None
        self._armed = False

    def update(
        self, now_s: float, pose: Pose2D, goal_xy: tuple[float, float] | None
    ) -> list[Event]:
        if goal_xy != self._goal:
            self._goal = goal_xy
            self._armed = False
        if goal_xy is None or not self.enabled:
            return []
        dx, dy = goal_xy[0] - pose.x_m, goal_xy[1] - pose.y_m
        bearing = math.atan2(dy, dx) - pose.heading_rad
        ahead = math.cos(bearing) > 0.0
        if ahead:
            self._armed = True
            return []
        if self._armed and math.hypot(dx, dy) <= self.radius_m:
            self._armed = False
            return [
                events.PASSED_GOAL.make(
                    now_s,
                    f"goal ({goal_xy[0]:.2f}, {goal_xy[1]:.2f}) m passed at "
                    f"{math.hypot(dx, dy):.2f} m",
                    goal_x_m=goal_xy[0],
                    goal_y_m=goal_xy[1],
                    distance_m=math.hypot(dx, dy),
                )
            ]
        return []

    def telemetry(self) -> dict[str, EventValue]:
        return {"enabled": self.enabled, "armed": self._armed}


class NodeMonitor:
    """Silent or faulty CAN nodes, as concluded by the drivers (``Samples.node_health``).

    Raises ``node.silent`` or ``node.fault`` when a node enters that condition (the fault
    text from ``Samples.node_faults`` in the message; a silent node whose answers arrive
    after the deadline, ``Samples.node_late``, is said to be *late*) and
    ``node.recovered`` when it is OK again.

    Recovery: safe stop — drives disabled, ``Setpoints.stop()`` every cycle, mission kept;
    nothing resumes until an operator disarms and re-arms, and arming is refused while a
    node is still silent or faulty.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (
        events.NODE_SILENT,
        events.NODE_FAULT,
        events.NODE_RECOVERED,
    )

    def __init__(self) -> None:
        self._health: dict[str, NodeHealth] = {}

    @property
    def unhealthy(self) -> tuple[str, ...]:
        """Names of the nodes currently silent or faulty, sorted."""
        return tuple(sorted(n for n, h in self._health.items() if h is not NodeHealth.OK))

    def update(self, now_s: float, samples: Samples) -> list[Event]:
        out: list[Event] = []
        for name in sorted(samples.node_health):
            health = samples.node_health[name]
            before = self._health.get(name, NodeHealth.OK)
            self._health[name] = health
            if health is before:
                continue
            fault = samples.node_faults.get(name, "")
            if health is NodeHealth.SILENT:
                late = name in samples.node_late
                text = (
                    f"node {name} late: its answers arrive after the deadline (a busy node "
                    "or a starved simulator, not a dead one)"
                    if late
                    else f"node {name} silent"
                )
                out.append(events.NODE_SILENT.make(now_s, text, node=name, late=late))
            elif health is NodeHealth.FAULT:
                text = f"node {name} fault" + (f": {fault}" if fault else "")
                out.append(events.NODE_FAULT.make(now_s, text, node=name, fault=fault))
            else:
                out.append(events.NODE_RECOVERED.make(now_s, f"node {name} OK again", node=name))
        return out

    def telemetry(self) -> dict[str, EventValue]:
        return {"unhealthy": ",".join(self.unhealthy)}


class SteeringJamMonitor:
    """Jammed steering: a steering drive away from its command for too long.

    A steering drive whose measured angle stays more than ``tolerance_rad`` from the
    angle commanded on the previous cycle for longer than ``timeout_s`` (the drive's
    slew time is well under it) raises ``steering.jammed``, once per episode; a missing or
    invalid sample, or drives disabled, resets the timer.

    Recovery: safe stop, as for a faulty node (the rover cannot steer where it must).
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.STEERING_JAM,)

    def __init__(
        self, *, tolerance_rad: float = math.radians(10.0), timeout_s: float = 1.0
    ) -> None:
        if tolerance_rad <= 0 or timeout_s <= 0:
            raise ValueError("steering monitor: tolerance_rad and timeout_s must be > 0")
        self.tolerance_rad = tolerance_rad
        self.timeout_s = timeout_s
        self._since_s: dict[int, float] = {}
        self._jammed: set[int] = set()

    def update(
        self,
        now_s: float,
        *,
        commanded_rad: Sequence[float],
        steers: Sequence[SteerSample],
        drive_enabled: bool,
        names: Sequence[str],
    ) -> list[Event]:
        out: list[Event] = []
        for i, (cmd, sample) in enumerate(zip(commanded_rad, steers, strict=False)):
            off = (
                sample.valid and drive_enabled and abs(sample.angle_rad - cmd) > self.tolerance_rad
            )
            if not off:
                self._since_s.pop(i, None)
                self._jammed.discard(i)
                continue
            since = self._since_s.setdefault(i, now_s)
            if now_s - since > self.timeout_s and i not in self._jammed:
                self._jammed.add(i)
                name = names[i] if i < len(names) else str(i)
                out.append(
                    events.STEERING_JAM.make(
                        now_s,
                        f"steering {name} at {math.degrees(sample.angle_rad):.1f} deg, "
                        f"commanded {math.degrees(cmd):.1f} deg",
                        steer=name,
                        angle_rad=sample.angle_rad,
                        commanded_rad=cmd,
                    )
                )
        return out

    def telemetry(self) -> dict[str, EventValue]:
        return {"jammed": len(self._jammed)}


class ObedienceMonitor:
    """Drives that do not obey: a wheel or steering drive moving against its command.

    Wheels: a model of the drive's velocity ramp follows the commands (the setpoint moves
    towards the last command at ``accel_rad_s2``, the drive model's ramp); a measured
    velocity is obeying while it lies between zero, the model's setpoint and the command
    (a drive may ramp faster than the model), widened by ``tolerance_rad_s`` (and on the
    fast side by a quarter of the setpoint too): a wheel held back by a rock or slipping
    is slower, never reversed or much faster. Outside that band — the wrong sign or
    too fast — for longer than ``timeout_s`` raises ``drive.disobeyed``. Steering: the
    measured angle moving away from its command by more than ``tolerance_rad`` in all
    (any motion towards it starts the sum again; a jammed drive that does not move is
    the steering-jam monitor's). Drives disabled,
    or a missing or invalid sample, reset the wheel's or steer's state.

    Detection bound, a wheel reversed from ``w`` rad/s: the time its ramp needs to cross
    ``tolerance_rad_s`` on the other side, ``(w + tolerance_rad_s) / accel_rad_s2``,
    plus ``timeout_s`` and a cycle or two of measurement lag: 0.25 s at the paper's
    0.1 m/s (1.54 rad/s), 0.43 s at 0.3 m/s (``docs/faults.md``).

    Recovery: safe stop with the drives released at once (``Setpoints.release_now``):
    commands the drives do not obey cannot brake them.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (events.DRIVES_DISOBEY,)

    def __init__(
        self,
        *,
        accel_rad_s2: float = 15.0,
        tolerance_rad_s: float = 0.5,
        tolerance_rad: float = math.radians(10.0),
        timeout_s: float = 0.06,
    ) -> None:
        if min(accel_rad_s2, tolerance_rad_s, tolerance_rad) <= 0 or timeout_s < 0:
            raise ValueError(
                "obedience monitor: need accel_rad_s2, tolerance_rad_s, tolerance_rad > 0 "
                "and timeout_s >= 0"
            )
        self.accel_rad_s2 = accel_rad_s2
        self.tolerance_rad_s = tolerance_rad_s
        self.tolerance_rad = tolerance_rad
        self.timeout_s = timeout_s
        self.disobeyed = False
        self._last_s: float | None = None
        self._setpoint_rad_s: dict[int, float] = {}
        self._since_s: dict[int, float] = {}
        self._steer_last_rad: dict[int, float] = {}
        self._steer_away_rad: dict[int, float] = {}

    def update(
        self,
        now_s: float,
        *,
        wheel_cmd_rad_s: Sequence[float],
        wheels: Sequence[WheelSample],
        steer_cmd_rad: Sequence[float],
        steers: Sequence[SteerSample],
        drive_enabled: bool,
        wheel_names: Sequence[str],
        steer_names: Sequence[str],
    ) -> list[Event]:
        dt_s = 0.0 if self._last_s is None else max(0.0, now_s - self._last_s)
        self._last_s = now_s
        if not drive_enabled:
            self._setpoint_rad_s.clear()
            self._since_s.clear()
            self._steer_last_rad.clear()
            self._steer_away_rad.clear()
            self.disobeyed = False
            return []
        out: list[Event] = []
        for i, (cmd, wheel) in enumerate(zip(wheel_cmd_rad_s, wheels, strict=False)):
            text = self._wheel(now_s, i, cmd, wheel, dt_s=dt_s)
            if text:
                out.append(self._event(now_s, f"wheel {wheel_names[i]} {text}", wheel_names[i]))
        for i, (cmd, steer) in enumerate(zip(steer_cmd_rad, steers, strict=False)):
            text = self._steer(i, cmd, steer, steer_names)
            if text:
                out.append(self._event(now_s, text, steer_names[i]))
        if out and self.disobeyed:
            return []  # one event per episode of the rover
        self.disobeyed = self.disobeyed or bool(out)
        return out[:1]

    def _wheel(
        self, now_s: float, i: int, cmd_rad_s: float, wheel: WheelSample, *, dt_s: float
    ) -> str:
        setpoint = self._setpoint_rad_s.get(i, 0.0)
        step = self.accel_rad_s2 * dt_s
        setpoint += min(max(cmd_rad_s - setpoint, -step), step)
        self._setpoint_rad_s[i] = setpoint
        if not wheel.valid:
            self._since_s.pop(i, None)
            return ""
        low = min(0.0, setpoint, cmd_rad_s) - self.tolerance_rad_s
        high = max(0.0, setpoint, cmd_rad_s) + self.tolerance_rad_s + 0.25 * abs(setpoint)
        measured = wheel.velocity_rad_s
        if low <= measured <= high:
            self._since_s.pop(i, None)
            return ""
        since = self._since_s.setdefault(i, now_s)
        if now_s - since < self.timeout_s:
            return ""
        return (
            f"at {measured:.2f} rad/s, commanded {cmd_rad_s:.2f} "
            f"(model {setpoint:.2f}): the drive does not obey"
        )

    def _steer(self, i: int, cmd_rad: float, steer: SteerSample, names: Sequence[str]) -> str:
        last = self._steer_last_rad.get(i)
        if not steer.valid:
            self._steer_last_rad.pop(i, None)
            self._steer_away_rad.pop(i, None)
            return ""
        self._steer_last_rad[i] = steer.angle_rad
        if last is None:
            return ""
        # Motion away from the command adds up; any motion towards it starts again.
        moved_away = abs(steer.angle_rad - cmd_rad) - abs(last - cmd_rad)
        away = max(0.0, self._steer_away_rad.get(i, 0.0) + moved_away)
        self._steer_away_rad[i] = away
        if away <= self.tolerance_rad:
            return ""
        return (
            f"steering {names[i]} at {math.degrees(steer.angle_rad):.1f} deg, moved "
            f"{math.degrees(away):.1f} deg away from its command {math.degrees(cmd_rad):.1f} "
            "deg: the drive does not obey"
        )

    @staticmethod
    def _event(now_s: float, text: str, drive: str) -> Event:
        return events.DRIVES_DISOBEY.make(now_s, text, drive=drive)

    def telemetry(self) -> dict[str, EventValue]:
        return {"disobeyed": self.disobeyed}


class PerceptionMonitor:
    """Driving blind: no new elevation map for longer than ``max_map_age_s`` while driving.

    While driving (armed, in AUTO or GUIDED) with no new map for longer than
    ``max_map_age_s`` — counted from the later of the last map and the start of driving —
    raises ``perception.stale``; the next map raises ``perception.restored``.
    ``max_map_age_s`` 0 disables it.

    Recovery: the mission is held (mode HOLD); the operator resumes with AUTO or GUIDED.
    """

    EMITS: ClassVar[tuple[EventSpec, ...]] = (
        events.PERCEPTION_STALE,
        events.PERCEPTION_RESTORED,
    )

    def __init__(self, *, max_map_age_s: float = 0.0) -> None:
        if not (math.isfinite(max_map_age_s) and max_map_age_s >= 0):
            raise ValueError(f"perception monitor: max_map_age_s must be >= 0, got {max_map_age_s}")
        self.max_map_age_s = max_map_age_s
        self.stale = False
        self._map_seen_s = -math.inf
        self._driving_since_s: float | None = None

    def update(self, now_s: float, *, new_map: bool, driving: bool) -> list[Event]:
        out: list[Event] = []
        if new_map:
            self._map_seen_s = now_s
            if self.stale:
                self.stale = False
                out.append(
                    events.PERCEPTION_RESTORED.make(
                        now_s, "elevation maps arrive again; resume with AUTO or GUIDED"
                    )
                )
        max_age_s = self.max_map_age_s
        if max_age_s <= 0 or not driving:
            self._driving_since_s = None
            return out
        if self._driving_since_s is None:
            self._driving_since_s = now_s
        age_s = now_s - max(self._map_seen_s, self._driving_since_s)
        if age_s > max_age_s and not self.stale:
            self.stale = True
            out.append(
                events.PERCEPTION_STALE.make(
                    now_s,
                    f"no map for {age_s:.1f} s: holding, blind",
                    age_s=age_s,
                    max_map_age_s=max_age_s,
                )
            )
        return out

    def telemetry(self) -> dict[str, EventValue]:
        return {"stale": self.stale, "max_map_age_s": self.max_map_age_s}


class Monitors:
    """The monitors of one pilot, with their thresholds from ``PilotParams``."""

    EMITS: ClassVar[tuple[EventSpec, ...]] = (
        *TiltMonitor.EMITS,
        *OverTemperatureMonitor.EMITS,
        *PassedGoalMonitor.EMITS,
        *NodeMonitor.EMITS,
        *SteeringJamMonitor.EMITS,
        *ObedienceMonitor.EMITS,
        *PerceptionMonitor.EMITS,
    )

    def __init__(self, p: PilotParams) -> None:
        self.tilt = TiltMonitor(limit_rad=p.tilt_limit_rad, clear_rad=p.tilt_clear_rad)
        self.temperature = OverTemperatureMonitor(hot_c=p.hot_c, resume_c=p.resume_c)
        self.passed_goal = PassedGoalMonitor(
            radius_m=p.passed_goal_radius_m, enabled=p.final_condition_enabled
        )
        self.nodes = NodeMonitor()
        self.steering = SteeringJamMonitor(
            tolerance_rad=p.steer_jam_tolerance_rad, timeout_s=p.steer_jam_timeout_s
        )
        self.obedience = ObedienceMonitor(
            accel_rad_s2=p.obey_accel_rad_s2,
            tolerance_rad_s=p.obey_tolerance_rad_s,
            tolerance_rad=p.steer_jam_tolerance_rad,
            timeout_s=p.obey_timeout_s,
        )
        self.perception = PerceptionMonitor(max_map_age_s=p.max_map_age_s)

    def configure(self, p: PilotParams) -> None:
        """New thresholds from ``p`` (validated by ``PilotParams``); states are kept."""
        self.tilt.limit_rad, self.tilt.clear_rad = p.tilt_limit_rad, p.tilt_clear_rad
        self.temperature.hot_c, self.temperature.resume_c = p.hot_c, p.resume_c
        self.passed_goal.radius_m = p.passed_goal_radius_m
        self.passed_goal.enabled = p.final_condition_enabled
        self.steering.tolerance_rad = p.steer_jam_tolerance_rad
        self.steering.timeout_s = p.steer_jam_timeout_s
        self.obedience.accel_rad_s2 = p.obey_accel_rad_s2
        self.obedience.tolerance_rad_s = p.obey_tolerance_rad_s
        self.obedience.tolerance_rad = p.steer_jam_tolerance_rad
        self.obedience.timeout_s = p.obey_timeout_s
        self.perception.max_map_age_s = p.max_map_age_s

    def telemetry(self) -> dict[str, dict[str, EventValue]]:
        return {
            "tilt": self.tilt.telemetry(),
            "temperature": self.temperature.telemetry(),
            "passed_goal": self.passed_goal.telemetry(),
            "nodes": self.nodes.telemetry(),
            "steering": self.steering.telemetry(),
            "obedience": self.obedience.telemetry(),
            "perception": self.perception.telemetry(),
        }
