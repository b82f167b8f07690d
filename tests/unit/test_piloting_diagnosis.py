"""Which non-nominal events the pilot diagnoses, and which it only reports.

``estimator.gyro_bias_reacquired`` is reported, not diagnosed (``docs/piloting.md`` §5):
the estimator has already recovered by itself — it restarted the bias from the current
sample after 0.5 s of disagreement with the odometry — so the pilot keeps driving rather
than stop for a condition that is over. This test drives the closed kinematic loop of
``tests/unit/test_piloting.py`` with a gyro whose bias steps by 6 °/s while the rover
is at rest (where the estimator measures it), and checks the event reaches the cycle's
output, the reaction FSM does nothing, the heading stays good and the mission then runs
as usual.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from pilot import events as pilot_events
from pilot.commands import Cardinal, Follow
from pilot.outputs import CycleOutput, Mode
from pilot.reaction_table import IDLE
from pilot.types import Event, Samples, Severity
from tests.support.pilot_loop import DT_S, KinematicRover, mission_complete, started

BIAS_STEP_RAD_S = math.radians(6.0)
STEP_AT_S = 4.0


class BiasedGyroRover(KinematicRover):
    """The kinematic rover with a gyro whose z bias steps at ``STEP_AT_S``."""

    def samples(self, cycle: int, **kwargs: object) -> Samples:
        samples = super().samples(cycle, **kwargs)  # type: ignore[arg-type]  # passed through
        if samples.imu is None or cycle * DT_S < STEP_AT_S:
            return samples
        rate_z = samples.imu.rate_z_rad_s + BIAS_STEP_RAD_S
        return dataclasses.replace(
            samples, imu=dataclasses.replace(samples.imu, rate_z_rad_s=rate_z)
        )


def reacquired(out: CycleOutput) -> list[Event]:
    return [e for e in out.events if e.kind == "estimator.gyro_bias_reacquired"]


def test_a_reacquired_gyro_bias_is_reported_and_the_mission_runs_as_usual() -> None:
    assert pilot_events.GYRO_BIAS_REACQUIRED.trigger is None  # reported, not diagnosed
    loop = started([Follow.toward(Cardinal.N, 1.0)], cruise_speed_m_s=0.1)
    assert loop.pilot.set_mode(Mode.HOLD).accepted  # armed, at rest: the bias is measured
    loop.rover = rover = BiasedGyroRover()
    out = loop.run_until(lambda o: bool(reacquired(o)), max_s=STEP_AT_S + 1.0)
    assert loop.now_s > STEP_AT_S
    (event,) = reacquired(out)
    assert event.severity is Severity.WARNING
    stepped = float(event.data["bias_rad_s"]) - float(event.data["previous_rad_s"])
    assert stepped == pytest.approx(BIAS_STEP_RAD_S, rel=0.05)
    assert loop.pilot.state == IDLE  # nothing diagnosed: no reaction, no state change
    assert not [e for e in out.events if e.kind == "fsm.state_changed"]
    # What the step cost while it was being reacquired: under a degree of heading.
    assert abs(out.telemetry.pose.heading_rad - rover.heading_rad) < math.radians(1.0)

    assert loop.pilot.set_mode(Mode.AUTO).accepted
    end = loop.run_until(mission_complete, max_s=30)
    assert [e.data["how"] for e in loop.events("command.done")] == ["done"]
    assert not loop.events("recovery.safe_stop")
    assert not loop.events("recovery.mission_held")
    assert abs(end.telemetry.pose.heading_rad - rover.heading_rad) < math.radians(1.0)
