"""Fault handling found wanting by the HIL fault campaign (``docs/faults.md``).

A safe stop after a silent node, and when it may end without the operator: three missed
SYNC answers in a row stop the rover (``node_silent``, SAFE_STOP). When the stop was
caused only by silent nodes and every node answers again within
``PilotParams.silent_resume_s`` (0.1 s) of it, the whole silence stayed under the drives'
200 ms command timeout: frames were lost, not the node, and the pilot resumes by itself
(``safe_stop_over``). Anything longer, or any fault during the stop, waits for disarm +
arm (``tests/unit/test_piloting.py`` has that case). The HIL campaign measures both
(``tests/hil/test_fault_campaign_bus.py``).

A large tilt during a CLIMB backs down off the slope; the level ground there is not the
crest, so the climb goes on afterwards (``tests/hil/test_fault_campaign_rover.py``).
Same kinematic loop as ``tests/unit/test_piloting.py``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from pilot.commands import Climb, ClimbCommand, MoveTo, MoveToCommand, SlopeBackDown
from pilot.outputs import Mode
from pilot.params import PilotParams
from pilot.reaction_table import DRIVING, IDLE, RECOVERING, SAFE_STOP
from pilot.types import NodeHealth, Setpoints, Severity
from tests.support.pilot_loop import DT_S, Rock, mission_complete, started


def test_a_brief_silence_stops_then_resumes_by_itself() -> None:
    """Lost frames, not a lost node: silent from 2.0 s to 2.06 s, the node answers again
    within ``silent_resume_s`` of the stop: zero setpoints meanwhile, then
    ``safe_stop_over`` and the mission goes on without the operator."""
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2)
    loop.health = lambda t: {"wheel_RM": NodeHealth.SILENT if 2.0 <= t < 2.06 else NodeHealth.OK}
    out = loop.run_until(lambda o: loop.pilot.state == SAFE_STOP, max_s=5)
    assert out.setpoints == Setpoints.stop()
    stopped_s = loop.now_s
    loop.run_until(lambda o: loop.pilot.state == DRIVING, max_s=1)
    assert loop.now_s - stopped_s <= 0.1 + 2 * DT_S
    assert len(loop.events("recovery.safe_stop_over")) == 1
    assert loop.events("recovery.safe_stop_over")[0].severity is Severity.NOTICE
    loop.run_until(mission_complete, max_s=60)


@pytest.mark.parametrize(
    "health",
    [
        lambda t: {"wheel_RM": NodeHealth.SILENT if 2.0 <= t < 2.3 else NodeHealth.OK},
        lambda t: {
            "wheel_RM": NodeHealth.SILENT if 2.0 <= t < 2.06 else NodeHealth.OK,
            "wheel_LF": NodeHealth.FAULT if 2.04 <= t < 2.06 else NodeHealth.OK,
        },
        lambda t: {"wheel_RM": NodeHealth.FAULT if 2.0 <= t < 2.06 else NodeHealth.OK},
    ],
    ids=["silence-too-long", "a-fault-during-the-stop", "a-fault-not-a-silence"],
)
def test_a_safe_stop_that_was_not_a_brief_silence_waits_for_the_operator(
    health: Callable[[float], dict[str, NodeHealth]],
) -> None:
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2)
    loop.health = health
    loop.run_until(lambda o: loop.pilot.state == SAFE_STOP, max_s=5)
    loop.run_for(1.0)
    assert loop.pilot.state == SAFE_STOP
    assert loop.events("node.recovered")
    assert not loop.events("recovery.safe_stop_over")
    assert all(o.setpoints == Setpoints.stop() for o in loop.outputs[-50:])


def test_with_no_resume_time_a_brief_silence_waits_for_the_operator() -> None:
    loop = started([MoveTo(3.0, 0.0)], cruise_speed_m_s=0.2, silent_resume_s=0.0)
    loop.health = lambda t: {"wheel_RM": NodeHealth.SILENT if 2.0 <= t < 2.06 else NodeHealth.OK}
    loop.run_until(lambda o: loop.pilot.state == SAFE_STOP, max_s=5)
    loop.run_for(1.0)
    assert loop.pilot.state == SAFE_STOP
    assert not loop.events("recovery.safe_stop_over")


def test_a_climb_goes_on_after_backing_down_from_a_large_tilt() -> None:
    """On the slope (10° nose up) from 1.5 s, 30° from 2 s, level again at 3 s while
    backing down: once the back-down is done the CLIMB drives on (not done: it never
    crested; without the fix it took the level ground for the crest)."""
    # started() is typed for MoveTo and Follow; any planner command runs the same.
    loop = started([Climb(0.0, 3.0)], cruise_speed_m_s=0.2)  # type: ignore[list-item]
    loop.pitch = lambda t: math.radians(-10.0 if t < 2.0 else -30.0) if 1.5 <= t < 3.0 else 0.0
    loop.run_until(lambda o: loop.pilot.state == RECOVERING, max_s=5)
    assert [type(c) for c in loop.pilot.mission_queue] == [SlopeBackDown, ClimbCommand]
    loop.run_until(lambda o: loop.pilot.state == DRIVING, max_s=15)
    assert [type(c) for c in loop.pilot.mission_queue] == [ClimbCommand]
    loop.run_for(1.0)
    assert loop.pilot.state == DRIVING
    assert not loop.events("mission.complete")
    loop.run_until(mission_complete, max_s=60)  # done after its distance


def test_a_negative_resume_time_is_refused() -> None:
    with pytest.raises(ValueError, match="silent_resume_s"):
        PilotParams(silent_resume_s=-0.1)


def test_driving_blind_holds_the_mission_through_the_reaction_fsm() -> None:
    """No map for longer than max_map_age_s: perception.stale is diagnosed (the LIFO, the
    FSM's hold_blind), the mission is held; a new map restores, the operator resumes."""
    loop = started([MoveTo(5.0, 0.0)], cruise_speed_m_s=0.2, max_map_age_s=1.0)
    loop.run_until(lambda o: loop.pilot.state == DRIVING, max_s=1)
    out = loop.run_until(lambda o: any(e.kind == "perception.stale" for e in o.events), max_s=2)
    assert loop.pilot.mode is Mode.HOLD
    assert loop.pilot.state is IDLE
    (change,) = [e for e in out.events if e.kind == "fsm.state_changed"]
    assert change.data["trigger"] == "perception_stale"
    assert out.telemetry.motion.speed_m_s == 0.0  # the wheels ramp down, drives on
    loop.run_for(1.0)
    assert loop.pilot.mode is Mode.HOLD  # held until the operator resumes
    assert loop.outputs[-1].setpoints.drive_enabled
    assert all(v == 0.0 for v in loop.outputs[-1].setpoints.wheel_velocity_rad_s)
    assert [type(c) for c in loop.pilot.mission_queue] == [MoveToCommand]  # the mission is kept
    loop.rocks = [Rock(3.0, 2.0, 0.1)]  # anything that makes the loop send maps again
    loop.run_until(lambda o: any(e.kind == "perception.restored" for e in o.events), max_s=1)
    assert loop.pilot.set_mode(Mode.AUTO).accepted
    loop.run_until(lambda o: loop.pilot.state == DRIVING, max_s=1)
