"""A gyro bias step while driving: ``morca pilot``'s runtime against the real
plant (lockstep, python-can ``virtual``), the plant's ``gyro_bias_step`` fault injected on
the IMU's z axis during a mission of straight legs and two left turns.

The step (0.1 rad/s, 5.7 °/s) is beyond the estimator's 3 °/s gate: the gyro then claims a
fast turn the wheels do not make, which the estimator does not believe (the heading stays
the odometry's) and, after 3 s of such readings, takes as a new bias
(``estimator.gyro_bias_reacquired``). Asserted on the plant's truth: the bias estimate is
within 0.01 rad/s of the gyro's true bias 4 s after the step and within 0.003 rad/s at the
end; the mission is flown to its last waypoint; the estimate of the body origin ends within
2 % of the distance driven (the issue's budget at 100 m) and the heading within 3°.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.cycle_clock import Tick
from pilot.outputs import CycleOutput
from tests.support.service_rig import service_rig
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.harness.in_process import InProcessRig

pytestmark = pytest.mark.sim

STEP_AT_S = 20.0
STEP_RAD_S = 0.1
LEGS = ((2.5, 0.0), (2.5, 2.0), (0.5, 2.0))
"""Straight 2.5 m, left 90° and 2 m, left 90° and 2 m (reference point, world frame)."""

SCENARIO = f"""
name = "gyro-bias-step"
description = "flat ground, no rocks; a z gyro bias step while driving"
seed = 7
time_limit_s = 300.0

[start]
x_m = 0.0
y_m = 0.0
heading_deg = 0.0

[terrain]
friction = 0.9

[[mission]]
command = "MOVE_TO"
x_m = 1.0
y_m = 0.0

[stereo]
period_s = 2.0

[[faults]]
kind = "gyro_bias_step"
target = "IMU"
start_s = {STEP_AT_S}
axis = "z"
step_rad_s = {STEP_RAD_S}
"""


@dataclass(frozen=True)
class Sample:
    """One cycle: sim time, the estimator's z bias and pose, the gyro's true bias, truth."""

    sim_time_s: float
    bias_estimate_rad_s: float
    true_bias_rad_s: float
    est_x_m: float
    est_y_m: float
    est_heading_rad: float
    true_x_m: float
    true_y_m: float
    true_yaw_rad: float


@pytest.fixture
def stepped(tmp_path: Path) -> Iterator[tuple[InProcessRig, list[Sample], list[str]]]:
    scenario = tmp_path / "gyro-bias-step.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    with service_rig(str(scenario)) as rig:
        samples: list[Sample] = []
        kinds: list[str] = []
        recorder = rig.service.on_cycle
        assert recorder is not None

        def record(tick: Tick, out: CycleOutput) -> None:
            recorder(tick, out)
            kinds.extend(e.kind for e in out.events)
            estimate = out.telemetry.estimate
            if estimate is None:
                return
            truth = rig.plant.truth()
            samples.append(
                Sample(
                    truth.sim_time_s,
                    estimate.gyro_bias_rad_s,
                    rig.plant.nodes.imu.gyro.bias_rad_s[2],
                    estimate.pose.x_m,
                    estimate.pose.y_m,
                    estimate.pose.heading_rad,
                    truth.pose.x_m,
                    truth.pose.y_m,
                    truth.pose.yaw_rad,
                )
            )

        rig.service.on_cycle = record
        yield rig, samples, kinds


def _wrap(angle_rad: float) -> float:
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


def _at(samples: list[Sample], time_s: float) -> Sample:
    return next(s for s in samples if s.sim_time_s >= time_s)


def test_a_gyro_bias_step_while_driving_is_reacquired_and_the_run_stays_in_budget(
    stepped: tuple[InProcessRig, list[Sample], list[str]],
) -> None:
    rig, samples, kinds = stepped
    gcs = rig.gcs
    gcs.hello()
    assert gcs.upload(waypoints(*LEGS)).type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == mavlink.MAV_RESULT_ACCEPTED
    arm = gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert arm.result == mavlink.MAV_RESULT_ACCEPTED, arm
    last: Any = None
    while last is None or last.seq < len(LEGS) - 1:
        last = gcs.wait("MISSION_ITEM_REACHED", timeout_s=240.0)

    before = _at(samples, STEP_AT_S - 0.1)
    assert math.hypot(before.true_x_m, before.true_y_m) > 0.5  # the step came while driving
    assert "estimator.gyro_bias_reacquired" in kinds
    settled = _at(samples, STEP_AT_S + 4.0)
    assert settled.true_bias_rad_s - before.true_bias_rad_s == pytest.approx(STEP_RAD_S, abs=0.005)
    assert abs(settled.bias_estimate_rad_s - settled.true_bias_rad_s) < 0.01
    end = samples[-1]
    assert abs(end.bias_estimate_rad_s - end.true_bias_rad_s) < 0.003
    # The turns came after the step: they were flown with the reacquired bias.
    after = [s.true_yaw_rad for s in samples if s.sim_time_s > STEP_AT_S + 4.0]
    turned = sum(_wrap(b - a) for a, b in itertools.pairwise(after))
    assert turned > math.radians(150.0)
    travelled = sum(
        math.hypot(b.true_x_m - a.true_x_m, b.true_y_m - a.true_y_m)
        for a, b in itertools.pairwise(samples)
    )
    assert travelled > 6.0
    error_m = math.hypot(end.est_x_m - end.true_x_m, end.est_y_m - end.true_y_m)
    assert error_m <= 0.02 * travelled, (error_m, travelled)
    assert abs(_wrap(end.est_heading_rad - end.true_yaw_rad)) < math.radians(3.0)
