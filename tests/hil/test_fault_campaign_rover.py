"""Fault campaign, rover faults: a stuck encoder, an overheating motor, a
jammed steering and a large tilt, each on the real ``PilotService`` against the real
plant, asserting the documented outcome (``docs/faults.md``) and printing what it
measured. The rig, the sniffer on the bus and the scenario-with-faults files are those of
``tests/hil/test_fault_campaign_bus.py``; stereo is off (no rocks in these scenarios).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import pytest

from drivers.codec import Frame
from drivers.protocol import EmcyCode, NmtCommand, WheelMode
from gateway.mavlink.mission_codec import encode
from pilot.commands import Climb, PlannerCommand
from pilot.outputs import Mode
from pilot.reaction_table import ReactionState
from tests.support.fault_campaign import (
    Campaign,
    FaultEntry,
    campaign,
    fly,
    moved_m,
    nmt_frames,
    reached,
    scenario_with_faults,
    truth_at,
    wheel_commands,
)
from vcan_sim.harness.ground_station import waypoints

pytestmark = pytest.mark.sim

FAST = "pilot.cruise_speed_m_s=0.2"
"""Twice the paper's speed: the same reactions in half the sim time (stereo is off)."""


# --- stuck encoder ------------------------------------------------------------------------

STUCK_START_S = 2.0


def test_a_stuck_encoder_is_excluded_and_the_mission_goes_on(tmp_path: Path) -> None:
    """WD_LR's encoder frozen from 2 s to the end of a 1.5 m MOVE_TO.

    Outcome: the estimator finds the odometry inconsistency (``estimator.encoder_stuck``,
    a STATUSTEXT), excludes LR from the distance from then on, and the rover reaches the
    goal; the estimate stays within 5 cm of the truth. Printed: detection time and
    distance, final estimate error.
    """
    goal = (1.5, 0.0)
    faults: list[FaultEntry] = [
        {"kind": "stuck_encoder", "target": "WD_LR", "start_s": STUCK_START_S}
    ]
    with campaign(scenario_with_faults("fig11", faults, tmp_path), overrides=[FAST]) as c:
        fly(c, waypoints(goal))
        error_m = reached(c, goal)
        assert error_m < 0.15
        stuck = c.first("estimator.encoder_stuck")
        assert stuck.sim_time_s > STUCK_START_S
        assert next(m for k, m in stuck.events if k == "estimator.encoder_stuck").startswith(
            "encoder LR stuck"
        )
        after = [r for r in c.log if r.cycle >= stuck.cycle]
        assert all("LR" in r.stuck_wheels and "LR" in r.excluded_wheels for r in after)
        assert not any("LR" in r.stuck_wheels for r in c.log if r.cycle < stuck.cycle)
        assert any(t.startswith("estimator.encoder_stuck") for t in c.statustexts())
        final, truth = c.log[-1], c.rig.recording.truth[-1]
        estimate_error_m = math.hypot(
            final.estimate_xy[0] - truth.x_m, final.estimate_xy[1] - truth.y_m
        )
        assert estimate_error_m < 0.05
        detect_s = stuck.sim_time_s - STUCK_START_S
        detect_m = moved_m(c, STUCK_START_S, stuck.sim_time_s)
        print(
            f"\nstuck encoder: detected {detect_s:.2f} s ({detect_m * 1000:.0f} mm) after it "
            f"froze; goal reached within {error_m * 1000:.0f} mm; estimate off by "
            f"{estimate_error_m * 1000:.1f} mm"
        )


# --- motor over-temperature ---------------------------------------------------------------

HEAT_START_S = 1.0
HEAT_END_S = 5.0
SETTLE_S = 1.0
"""Longer than the wheels' ramp from cruise speed to rest (0.75 s measured)."""


def diag_temperatures(c: Campaign, name: str) -> list[tuple[int, float]]:
    """(cycle, winding temperature °C) of every WHEEL_DIAG ``name`` on the wire."""
    return [
        (s.cycle, float(s.frame.signals["temperature"]))
        for s in c.frames(name)
        if isinstance(s.frame, Frame)
    ]


def test_an_overheating_motor_pauses_the_rover_until_it_has_cooled(tmp_path: Path) -> None:
    """20 W of extra heat into WD_LM's winding from 1 s to 5 s of a 1.5 m MOVE_TO.

    Outcome: over 70 °C the pilot pauses (``motor_overtemp``, COOLING: the wheels ramp
    down, then zero velocity commands with the drives enabled, the rover still), long
    before the drive's own 100 °C trip (no EMCY OVER_TEMPERATURE); at or under 55 °C it resumes
    (``motor_cooled``) and reaches the goal. Printed: peak temperature, pause length.
    """
    goal = (1.5, 0.0)
    faults: list[FaultEntry] = [
        {
            "kind": "overheat",
            "target": "WD_LM",
            "start_s": HEAT_START_S,
            "end_s": HEAT_END_S,
            "extra_heat_w": 20.0,
        }
    ]
    with campaign(scenario_with_faults("fig11", faults, tmp_path), overrides=[FAST]) as c:
        fly(c, waypoints(goal))
        error_m = reached(c, goal, timeout_s=90.0)
        assert error_m < 0.15
        hot = c.first("motor.overtemp")
        cooled = c.first("motor.cooled", after_cycle=hot.cycle)
        assert hot.fsm_state is ReactionState.COOLING
        pause = [r for r in c.log if hot.cycle <= r.cycle < cooled.cycle]
        assert all(r.fsm_state is ReactionState.COOLING for r in pause)
        resumed = next(
            r for r in c.log if r.cycle > cooled.cycle and r.fsm_state is ReactionState.DRIVING
        )
        assert resumed.cycle - cooled.cycle <= 1
        # Paused: the wheels ramp down (the coordinator's acceleration limit), then zero
        # velocity with the drives on (VELOCITY mode) until cooled; the rover still.
        settle = hot.cycle + round(SETTLE_S / 0.02)
        ramp = [f for f in wheel_commands(c, range(hot.cycle, settle)) if f.name == "WHEEL_CMD_LM"]
        speeds = [abs(float(f.signals["velocity_target"])) for f in ramp]
        assert all(b <= a for a, b in itertools.pairwise(speeds))
        held = wheel_commands(c, range(settle, cooled.cycle))
        assert held
        assert all(f.signals["mode"] == WheelMode.VELOCITY for f in held)
        assert all(f.signals["velocity_target"] == 0.0 for f in held)
        still_m = moved_m(c, hot.sim_time_s + SETTLE_S + 0.2, cooled.sim_time_s)
        assert still_m < 0.002
        temperatures = diag_temperatures(c, "WHEEL_DIAG_LM")
        peak_c = max(t for _, t in temperatures)
        assert 70.0 < peak_c < 85.0
        at_resume = [t for k, t in temperatures if k <= cooled.cycle][-1]
        assert at_resume <= 55.0
        assert not [
            s
            for s in c.frames("EMCY_WD_LM")
            if isinstance(s.frame, Frame)
            and s.frame.signals["error_code"] == EmcyCode.OVER_TEMPERATURE
        ]
        assert any(t.startswith("motor.overtemp") for t in c.statustexts())
        print(
            f"\nover-temperature: paused at {hot.sim_time_s:.2f} s, peak {peak_c:.1f} C, "
            f"resumed after {cooled.sim_time_s - hot.sim_time_s:.1f} s at {at_resume:.1f} C; "
            f"goal reached within {error_m * 1000:.0f} mm"
        )


# --- jammed steering ----------------------------------------------------------------------


def test_a_jammed_steering_is_detected_and_stops_the_rover_safely(tmp_path: Path) -> None:
    """SD_LF jammed straight from the start of fig11's MOVE_TO (1, 1), which needs a hard
    left turn.

    Outcome: commanded and measured angles differ by more than 10° and after 1 s
    ``steering_jam`` (STATUSTEXT) puts the pilot in SAFE_STOP: from that cycle zero
    velocity commands, then NMT DISABLE_DRIVES, IDLE commands, the rover stopped.
    Printed: detection delay, stopping distance.
    """
    faults: list[FaultEntry] = [{"kind": "jammed_steering", "target": "SD_LF", "start_s": 0.0}]
    with campaign(scenario_with_faults("fig11", faults, tmp_path), overrides=[FAST]) as c:
        fly(c, waypoints((1.0, 1.0)))
        jam = c.wait_for_event("steering.jammed")
        assert "recovery.safe_stop" in jam.kinds
        c.rig.gcs.run_for(3.0)
        assert c.rig.service.pilot.state is ReactionState.SAFE_STOP
        # Detected from commanded vs measured: the first cycle they were 10° apart.
        commanded = {
            s.cycle: float(s.frame.signals["angle_target"])
            for s in c.frames("STEER_CMD_LF")
            if isinstance(s.frame, Frame)
        }
        measured = {
            s.frame.sequence: float(s.frame.signals["angle"])
            for s in c.frames("STEER_STATUS_LF")
            if isinstance(s.frame, Frame)
        }
        apart = [
            k
            for k in sorted(commanded)
            if (k + 1) % 256 in measured
            and abs(commanded[k] - measured[(k + 1) % 256]) > math.radians(10.0)
        ]
        assert apart
        assert all(abs(a) < 0.02 for a in measured.values())  # it never moved
        detect_s = (jam.cycle - apart[0]) * 0.02
        assert 1.0 <= detect_s <= 1.2
        end = c.log[-1].cycle
        after = wheel_commands(c, range(jam.cycle, end + 1))
        assert after
        assert all(f.signals["velocity_target"] == 0.0 for f in after)
        disabled = [s for s in nmt_frames(c, NmtCommand.DISABLE_DRIVES) if s.cycle >= jam.cycle]
        assert disabled
        idle = wheel_commands(c, range(disabled[0].cycle + 1, end + 1))
        assert idle
        assert all(f.signals["mode"] == WheelMode.IDLE for f in idle)
        stop_m = moved_m(c, jam.sim_time_s, c.rig.plant.sim_time_s)
        assert stop_m < 0.05
        assert any(t.startswith("steering.jammed") for t in c.statustexts())
        print(
            f"\njammed steering: detected {detect_s:.2f} s after commanded and measured "
            f"parted; drives off {disabled[0].cycle - jam.cycle} cycles later; rover "
            f"moved {stop_m * 1000:.0f} mm after detection"
        )


# --- large tilt ---------------------------------------------------------------------------

TILT_LIMIT_RAD = math.radians(25.0)


def test_a_large_tilt_backs_down_then_holds_without_rolling_over() -> None:
    """CLIMB on ``slope_steep`` (30°: ``slope``'s 20° never reaches the 25° limit).

    Outcome: past 25° the tilt monitor stops the climb and backs down 0.5 m
    (``large_tilt``, RECOVERING); under 20° (``tilt_cleared``) the CLIMB resumes; the
    second large tilt on the same command holds the mission (``recovery_hold``, mode
    HOLD, the CLIMB kept for the operator). No roll-over: pitch stays within a few degrees
    of the ramp's 30°, roll small. Printed: tilt at detection, back-down, peak pitch.
    """
    with campaign("slope_steep", overrides=[FAST]) as c:
        climb: PlannerCommand = Climb(0.0, 5.0)
        fly(c, [encode(climb)])
        hold = c.wait_for_event("recovery.mission_held", timeout_s=90.0)
        c.rig.gcs.run_for(1.0)
        first = c.first("tilt.large")
        assert first.fsm_state is ReactionState.RECOVERING
        cleared = c.first("tilt.cleared", after_cycle=first.cycle)
        back_done = next(
            r for r in c.log if r.cycle > first.cycle and r.fsm_state is ReactionState.DRIVING
        )
        assert back_done.cycle > cleared.cycle
        (x0, _), (x1, _) = truth_at(c, first.sim_time_s), truth_at(c, back_done.sim_time_s)
        backed_m = x0 - x1
        assert 0.4 < backed_m < 0.6
        second = [r for r in c.log if "tilt.large" in r.kinds]
        assert [r.cycle for r in second] == [first.cycle, hold.cycle]
        pilot = c.rig.service.pilot
        assert (pilot.state, pilot.mode) == (ReactionState.IDLE, Mode.HOLD)
        assert [type(q).__name__ for q in pilot.mission_queue] == ["ClimbCommand"]
        assert any(t.startswith("tilt.large") for t in c.statustexts())
        # Detection: the truth's pitch crossed the limit at most a few cycles before.
        crossed = next(r for r in c.log if abs(r.truth_pitch_rad) > TILT_LIMIT_RAD)
        assert 0 <= first.cycle - crossed.cycle <= 3
        peak_pitch = max(abs(r.truth_pitch_rad) for r in c.log)
        peak_roll = max(abs(r.truth_roll_rad) for r in c.log)
        assert peak_pitch < math.radians(35.0)
        assert peak_roll < math.radians(5.0)
        held = c.log[-1]
        assert abs(held.truth_pitch_rad) < math.radians(35.0)
        assert moved_m(c, hold.sim_time_s + 0.5, held.sim_time_s) < 0.01
        print(
            f"\nlarge tilt: detected {first.cycle - crossed.cycle} cycles after the truth "
            f"passed 25 deg; backed down {backed_m * 1000:.0f} mm; held on the second tilt; "
            f"peak pitch {math.degrees(peak_pitch):.1f} deg, roll {math.degrees(peak_roll):.1f}"
        )
