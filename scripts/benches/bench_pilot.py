"""One full ``PilotingLayer.step`` without stereo: nominal feedback (estimator), non-nominal
feedback (monitors, diagnosis) and forward control (command, fuzzy controller, wheel
coordination), on a rover driving a MOVE_TO mission.

More: ``docs/benchmarks.md`` (scripts.benches.bench_pilot).
"""

from __future__ import annotations

import math
import statistics
import time

from pilot.commands import MoveTo
from pilot.estimation import PositionEstimator
from pilot.geometry import ROCKY7
from pilot.layer import PilotingLayer
from pilot.motion import WheelCoordinator
from pilot.outputs import Mode
from pilot.reaction_table import ReactionState
from pilot.types import ImuSample, NodeHealth, Samples, Setpoints, SteerSample, WheelSample
from scripts.benches.figure import Figure

DT_S = 0.02
CYCLES = 5000
NODES = {
    name: NodeHealth.OK
    for name in (
        "wheel_LF",
        "wheel_LM",
        "wheel_LR",
        "wheel_RF",
        "wheel_RM",
        "wheel_RR",
        "steer_LF",
        "steer_RF",
        "imu",
    )
}


def _samples(cycle: int, wheels_rad: list[float], setpoints: Setpoints) -> Samples:
    rates = setpoints.wheel_velocity_rad_s
    left = sum(rates[:3]) / 3 * ROCKY7.wheel_radius_m
    right = sum(rates[3:]) / 3 * ROCKY7.wheel_radius_m
    yaw_rate = (right - left) / ROCKY7.track_m
    return Samples(
        cycle=cycle,
        wheels=tuple(
            WheelSample(p, r, temperature_c=40.0) for p, r in zip(wheels_rad, rates, strict=True)
        ),
        steers=tuple(SteerSample(a) for a in setpoints.steer_angle_rad),
        imu=ImuSample(0.0, 0.0, yaw_rate, 0.0, 0.0),
        node_health=NODES,
    )


def _pilot() -> PilotingLayer:
    pilot = PilotingLayer(estimator=PositionEstimator(ROCKY7), coordinator=WheelCoordinator(ROCKY7))
    pilot.load_mission([MoveTo(1000.0, 50.0)])
    pilot.set_mode(Mode.AUTO)
    pilot.arm()
    return pilot


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, math.ceil(q * len(ordered)) - 1)]


def run() -> list[Figure]:
    pilot = _pilot()
    wheels_rad = [0.0] * 6
    setpoints = Setpoints.stop()
    cycle_ms: list[float] = []
    cpu_ms: list[float] = []
    for cycle in range(CYCLES):
        samples = _samples(cycle, wheels_rad, setpoints)
        c0 = time.thread_time()
        t0 = time.perf_counter()
        out = pilot.step(cycle * DT_S, DT_S, samples)
        t1 = time.perf_counter()
        c1 = time.thread_time()
        cycle_ms.append((t1 - t0) * 1e3)
        cpu_ms.append((c1 - c0) * 1e3)
        setpoints = out.setpoints
        wheels_rad = [
            p + r * DT_S for p, r in zip(wheels_rad, setpoints.wheel_velocity_rad_s, strict=True)
        ]
    assert pilot.state is ReactionState.DRIVING, pilot.state  # the whole run drove the mission
    warm = slice(CYCLES // 10, None)
    return [
        Figure("pilot_cycle_ms_median", statistics.median(cycle_ms[warm]), "ms", target="<= 0.5"),
        Figure("pilot_cycle_ms_p99", _percentile(cycle_ms[warm], 0.99), "ms", target="<= 2"),
        Figure("pilot_cycle_cpu_ms_p99", _percentile(cpu_ms[warm], 0.99), "ms"),
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
