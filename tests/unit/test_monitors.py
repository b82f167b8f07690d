"""Each monitor raises its declared events on a change of condition, with hysteresis."""

from __future__ import annotations

import math

import pytest

from pilot import events
from pilot.monitors.nodes import NodeMonitor
from pilot.monitors.obedience import ObedienceMonitor
from pilot.monitors.passed_goal import PassedGoalMonitor
from pilot.monitors.perception import PerceptionMonitor
from pilot.monitors.steering import SteeringJamMonitor
from pilot.monitors.temperature import OverTemperatureMonitor
from pilot.monitors.tilt import TiltMonitor
from pilot.types import (
    Event,
    ImuSample,
    NodeHealth,
    Pose2D,
    Samples,
    Severity,
    SteerSample,
    WheelSample,
)

NAMES = ("LF", "LM", "LR", "RF", "RM", "RR")


def kinds(raised: list[Event]) -> list[str]:
    return [e.kind for e in raised]


def imu(roll_deg: float, pitch_deg: float, *, valid: bool = True) -> ImuSample:
    return ImuSample(0.0, 0.0, 0.0, math.radians(roll_deg), math.radians(pitch_deg), valid=valid)


def test_every_monitor_declares_what_it_emits() -> None:
    declared = [
        (TiltMonitor.EMITS, {"tilt.large", "tilt.cleared"}),
        (OverTemperatureMonitor.EMITS, {"motor.overtemp", "motor.cooled"}),
        (PassedGoalMonitor.EMITS, {"goal.passed"}),
        (NodeMonitor.EMITS, {"node.silent", "node.fault", "node.recovered"}),
        (SteeringJamMonitor.EMITS, {"steering.jammed"}),
        (ObedienceMonitor.EMITS, {"drive.disobeyed"}),
        (PerceptionMonitor.EMITS, {"perception.stale", "perception.restored"}),
    ]
    for emits, expected in declared:
        assert {spec.kind for spec in emits} == expected
    assert events.LARGE_TILT.severity is Severity.CRITICAL
    assert events.LARGE_TILT.trigger == "large_tilt"
    assert events.TILT_CLEARED.trigger is None


def test_tilt_raises_once_and_clears_with_hysteresis() -> None:
    m = TiltMonitor(limit_rad=math.radians(25), clear_rad=math.radians(20))
    assert m.update(0.0, imu(10, -24)) == []
    (e,) = m.update(0.1, imu(0, -26))
    assert e.kind == "tilt.large"
    assert e.data["pitch_rad"] == pytest.approx(math.radians(-26))
    assert m.update(0.2, imu(0, -30)) == []  # still tilted: no repeat
    assert m.update(0.3, imu(0, -22)) == []  # in the hysteresis band
    assert kinds(m.update(0.4, imu(0, -19))) == ["tilt.cleared"]
    assert kinds(m.update(0.5, imu(-27, 0))) == ["tilt.large"]  # roll counts too
    assert m.telemetry()["tilted"] is True


def test_tilt_ignores_missing_or_invalid_imu() -> None:
    m = TiltMonitor()
    assert m.update(0.0, None) == []
    assert m.update(0.1, imu(80, 0, valid=False)) == []
    assert not m.tilted
    with pytest.raises(ValueError, match="clear_rad"):
        TiltMonitor(limit_rad=0.2, clear_rad=0.3)


def wheels(temps: list[float | None]) -> tuple[WheelSample, ...]:
    return tuple(WheelSample(0.0, 0.0, temperature_c=t) for t in temps)


def test_overtemperature_pauses_until_every_motor_cooled() -> None:
    m = OverTemperatureMonitor(hot_c=70, resume_c=55)
    assert m.update(0.0, wheels([None] * 6), names=NAMES) == []  # no diagnostics yet
    assert m.update(1.0, wheels([40, 69, 40, 40, 40, None]), names=NAMES) == []
    (e,) = m.update(2.0, wheels([40, 71, 40, 40, 40, None]), names=NAMES)
    assert e.kind == "motor.overtemp"
    assert e.data["wheel"] == "LM"
    assert m.hot
    assert m.update(3.0, wheels([40, 60, 40, 40, 40, None]), names=NAMES) == []
    assert kinds(m.update(4.0, wheels([40, 55, 40, 40, 40, None]), names=NAMES)) == ["motor.cooled"]
    assert not m.hot


def test_passed_goal_fires_once_when_an_armed_goal_falls_behind() -> None:
    m = PassedGoalMonitor(radius_m=0.3)
    goal = (1.0, 0.0)
    assert m.update(0.0, Pose2D(0.0, 0.1, 0.0), goal) == []  # ahead: armed
    assert m.update(1.0, Pose2D(0.9, 0.1, 0.0), goal) == []
    (e,) = m.update(2.0, Pose2D(1.1, 0.1, 0.0), goal)
    assert e.kind == "goal.passed"
    assert e.data["distance_m"] == pytest.approx(math.hypot(0.1, 0.1))
    assert m.update(3.0, Pose2D(1.2, 0.1, 0.0), goal) == []  # once


def test_passed_goal_needs_the_goal_ahead_first_and_within_the_radius() -> None:
    m = PassedGoalMonitor(radius_m=0.3)
    goal = (1.0, 0.0)
    # Starting with the goal behind does not count as passing it.
    assert m.update(0.0, Pose2D(1.1, 0.0, 0.0), goal) == []
    # Passing it wide (1 m abeam) is not the final condition either.
    m2 = PassedGoalMonitor(radius_m=0.3)
    m2.update(0.0, Pose2D(0.0, 1.0, 0.0), goal)
    assert m2.update(1.0, Pose2D(1.1, 1.0, 0.0), goal) == []
    # A new goal re-arms.
    assert m.update(1.0, Pose2D(1.1, 0.0, 0.0), (2.0, 0.0)) == []
    assert kinds(m.update(2.0, Pose2D(2.1, 0.0, 0.0), (2.0, 0.0))) == ["goal.passed"]


def test_passed_goal_can_be_deactivated() -> None:
    m = PassedGoalMonitor(enabled=False)
    m.update(0.0, Pose2D(0.0, 0.0, 0.0), (1.0, 0.0))
    assert m.update(1.0, Pose2D(1.1, 0.0, 0.0), (1.0, 0.0)) == []


def samples(health: dict[str, NodeHealth], faults: dict[str, str] | None = None) -> Samples:
    return Samples(
        cycle=0,
        wheels=wheels([None] * 6),
        steers=(SteerSample(0.0), SteerSample(0.0)),
        imu=None,
        node_health=health,
        node_faults=faults or {},
    )


def test_a_late_node_is_said_to_be_late_not_silent() -> None:
    m = NodeMonitor()
    late = Samples(
        cycle=0,
        wheels=wheels([None] * 6),
        steers=(SteerSample(0.0), SteerSample(0.0)),
        imu=None,
        node_health={"WD_LF": NodeHealth.SILENT, "WD_RR": NodeHealth.SILENT},
        node_late=frozenset({"WD_LF"}),
    )
    first, second = m.update(0.0, late)
    assert first.kind == second.kind == "node.silent"
    assert first.message.startswith("node WD_LF late: its answers arrive after the deadline")
    assert first.data["late"] is True
    assert second.message == "node WD_RR silent"


def test_node_monitor_reports_transitions() -> None:
    m = NodeMonitor()
    assert m.update(0.0, samples({"wheel_LF": NodeHealth.OK, "imu": NodeHealth.OK})) == []
    (e,) = m.update(0.1, samples({"wheel_LF": NodeHealth.SILENT, "imu": NodeHealth.OK}))
    assert (e.kind, e.data["node"], e.severity) == ("node.silent", "wheel_LF", Severity.CRITICAL)
    assert m.update(0.2, samples({"wheel_LF": NodeHealth.SILENT})) == []
    (f,) = m.update(
        0.3,
        samples(
            {"wheel_LF": NodeHealth.SILENT, "imu": NodeHealth.FAULT},
            {"imu": "over-temperature"},
        ),
    )
    assert f.kind == "node.fault"
    assert "over-temperature" in f.message
    assert list(m.unhealthy) == ["imu", "wheel_LF"]
    (g,) = m.update(0.4, samples({"wheel_LF": NodeHealth.OK, "imu": NodeHealth.FAULT}))
    assert g.kind == "node.recovered"
    assert m.unhealthy == ("imu",)


def test_steering_jam_after_the_timeout_once() -> None:
    m = SteeringJamMonitor(tolerance_rad=math.radians(10), timeout_s=1.0)
    cmd = (0.3, 0.3)
    jammed = (SteerSample(0.0), SteerSample(0.3))

    def upd(t: float, steers: tuple[SteerSample, SteerSample], enabled: bool = True) -> list[Event]:
        return m.update(
            t, commanded_rad=cmd, steers=steers, drive_enabled=enabled, names=("LF", "RF")
        )

    assert upd(0.0, jammed) == []
    assert upd(0.9, jammed) == []
    (e,) = upd(1.1, jammed)
    assert e.kind == "steering.jammed"
    assert e.data["steer"] == "LF"
    assert upd(2.0, jammed) == []  # once per episode
    assert upd(2.1, jammed, enabled=False) == []  # disabled drives reset the timer
    assert upd(2.2, jammed) == []
    assert kinds(upd(3.3, jammed)) == ["steering.jammed"]


def obey(
    m: ObedienceMonitor,
    t: float,
    wheel_cmd: float,
    wheel_rad_s: float,
    *,
    steer_cmd: float = 0.0,
    steer_rad: float = 0.0,
    enabled: bool = True,
) -> list[Event]:
    return m.update(
        t,
        wheel_cmd_rad_s=(wheel_cmd,) * 6,
        wheels=tuple(WheelSample(0.0, wheel_rad_s) for _ in range(6)),
        steer_cmd_rad=(steer_cmd, steer_cmd),
        steers=(SteerSample(steer_rad), SteerSample(0.0)),
        drive_enabled=enabled,
        wheel_names=NAMES,
        steer_names=("LF", "RF"),
    )


def test_a_wheel_that_follows_its_ramp_or_lags_behind_obeys() -> None:
    m = ObedienceMonitor(accel_rad_s2=15.0, tolerance_rad_s=1.0, timeout_s=0.1)
    t = 0.0
    for k in range(200):  # commanded 3 rad/s; a wheel at the ramp, then a stalled one
        t = k * 0.02
        measured = min(3.0, 15.0 * t) if k < 100 else 0.0
        assert obey(m, t, 3.0, measured) == []
    assert obey(m, t + 0.02, -3.0, 3.0) == []  # a reversal: the ramp takes its time
    assert not m.disobeyed


def test_a_wheel_reversed_or_too_fast_disobeys_after_the_timeout() -> None:
    for measured in (-2.5, 5.0):
        m = ObedienceMonitor(accel_rad_s2=15.0, tolerance_rad_s=1.0, timeout_s=0.1)
        for k in range(50):
            assert obey(m, k * 0.02, 2.0, 2.0) == []
        assert obey(m, 1.00, 2.0, measured) == []
        assert obey(m, 1.08, 2.0, measured) == []  # within the timeout
        (e,) = obey(m, 1.10, 2.0, measured)
        assert e.kind == "drive.disobeyed"
        assert e.data["drive"] == "LF"
        assert e.spec.trigger == "node_lost"
        assert obey(m, 1.12, 2.0, measured) == []  # once per episode
        assert m.disobeyed
        assert obey(m, 1.14, 0.0, 0.0, enabled=False) == []  # released: reset
        assert not m.disobeyed


def test_drives_enabled_while_a_wheel_coasts_ramp_it_down_from_there() -> None:
    """Re-armed after a release with the wheels still turning at 3 rad/s and a command of
    0.3: the drive ramps the wheel down at its ramp (obeying); one that keeps it at 3 rad/s
    disobeys once the ramp from 3 rad/s would have brought it down."""
    for follows in (True, False):
        m = ObedienceMonitor(accel_rad_s2=15.0, tolerance_rad_s=0.5, timeout_s=0.06)
        assert obey(m, 0.0, 0.0, 3.0, enabled=False) == []  # released, coasting
        found: list[Event] = []
        for k in range(1, 40):
            t = 0.02 * k
            measured = max(0.3, 3.0 - 15.0 * (t - 0.02)) if follows else 3.0
            found += obey(m, t, 0.3, measured)
        if follows:
            assert found == []
            assert not m.disobeyed
        else:
            (e,) = found
            # the model reaches 3.0 / 1.25 - 0.5 / 1.25 = 2.0 rad/s after (3.0 - 2.0) / 15 s
            assert e.time_s <= 0.02 + (3.0 - 2.0) / 15.0 + 0.06 + 2 * 0.02


def test_steering_moving_away_from_its_command_disobeys_a_jammed_one_does_not() -> None:
    m = ObedienceMonitor(tolerance_rad=math.radians(10))
    for k in range(100):  # jammed at 0 while the command sweeps away: not moving
        cmd = math.radians(0.5 * k)
        assert obey(m, k * 0.02, 0.0, 0.0, steer_cmd=cmd, steer_rad=0.0) == []
    cmd = math.radians(30)
    for k, deg in enumerate((-3, 2, -4, -7)):  # away 3, towards, away 6 then 9: not over
        assert obey(m, 2 + k * 0.02, 0.0, 0.0, steer_cmd=cmd, steer_rad=math.radians(deg)) == []
    (e,) = obey(m, 2.1, 0.0, 0.0, steer_cmd=cmd, steer_rad=math.radians(-11))
    assert e.data["drive"] == "LF"
    assert "away from its command" in e.message


def test_perception_is_stale_after_the_limit_while_driving_and_restored_by_a_map() -> None:
    m = PerceptionMonitor(max_map_age_s=2.0)
    assert m.update(0.0, new_map=True, driving=False) == []
    assert m.update(5.0, new_map=False, driving=False) == []  # not driving: no age
    assert m.update(6.0, new_map=False, driving=True) == []  # counted from the start of driving
    assert m.update(8.0, new_map=False, driving=True) == []  # 2.0 s: not over the limit
    (stale,) = m.update(8.02, new_map=False, driving=True)
    assert stale.spec is events.PERCEPTION_STALE
    assert stale.spec.trigger == "perception_stale"
    assert stale.data["age_s"] == pytest.approx(2.02)
    assert "holding" in stale.message
    assert m.update(9.0, new_map=False, driving=True) == []  # raised once
    assert kinds(m.update(9.5, new_map=True, driving=False)) == ["perception.restored"]
    assert m.telemetry() == {"stale": False, "max_map_age_s": 2.0}


def test_perception_age_counts_from_the_last_map_and_zero_disables_it() -> None:
    m = PerceptionMonitor(max_map_age_s=1.0)
    m.update(0.0, new_map=False, driving=True)
    m.update(0.9, new_map=True, driving=True)
    assert m.update(1.5, new_map=False, driving=True) == []  # 0.6 s since the map
    assert kinds(m.update(2.0, new_map=False, driving=True)) == ["perception.stale"]
    off = PerceptionMonitor(max_map_age_s=0.0)
    assert all(off.update(float(t), new_map=False, driving=True) == [] for t in range(100))
    with pytest.raises(ValueError, match="max_map_age_s"):
        PerceptionMonitor(max_map_age_s=-1.0)
