"""The physical plant alone (vcan_sim/plant/rover_model.py): physics speed, render cost, climbing.

More: ``docs/benchmarks.md`` (scripts.benches.bench_plant).
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time

from scripts.benches.figure import Figure
from vcan_sim.plant.params import DEFAULT_PARAMS, RoverParams, TerrainRenderParams
from vcan_sim.plant.rover_model import RoverModel
from vcan_sim.scenarios.model import Scenario
from vcan_sim.scenarios.reader import load_scenario, parse_scenario

PERIOD_S = 0.02
SIM_S = 20.0
WARMUP_S = 2.0
RUNS = 3
SPEED_M_S = 0.1
TORQUE_NM = DEFAULT_PARAMS.wheel_drive.max_wheel_torque_nm


def _drive(model: RoverModel, *, speed_m_s: float, left_bias: float = 1.0) -> None:
    r = DEFAULT_PARAMS.geometry.wheel_radius_m
    for i in range(6):
        scale = left_bias if i < 3 else 1.0
        model.set_wheel_velocity(i, target_rad_s=scale * speed_m_s / r, max_torque_nm=TORQUE_NM)


def physics_rtf(scenario: Scenario) -> float:
    """Median real-time factor of stepping ``scenario`` at the cycle period."""
    results = []
    for _ in range(RUNS):
        with RoverModel.create(scenario) as model:
            _drive(model, speed_m_s=SPEED_M_S, left_bias=0.95)  # a gentle right arc
            for _ in range(round(WARMUP_S / PERIOD_S)):
                model.step(PERIOD_S)
            start = time.perf_counter()
            for _ in range(round(SIM_S / PERIOD_S)):
                model.step(PERIOD_S)
            results.append(SIM_S / (time.perf_counter() - start))
    return statistics.median(results)


def render_ms(scenario: Scenario, params: RoverParams, *, pairs: int = 15) -> float:
    """Median wall time of one stereo pair after 3 s of driving into ``scenario``."""
    with RoverModel.create(scenario, params) as model:
        _drive(model, speed_m_s=SPEED_M_S)
        for _ in range(round(3.0 / PERIOD_S)):
            model.step(PERIOD_S)
        model.render_stereo(cycle=0, stamp_s=0.0)  # creates the tiles in view
        times = []
        for k in range(pairs):
            start = time.perf_counter()
            model.render_stereo(cycle=k, stamp_s=0.0)
            times.append(time.perf_counter() - start)
    return 1000.0 * statistics.median(times)


def climbs(step_m: float) -> bool:
    """Whether the rover gets all six wheels onto a box step of ``step_m``, upright."""
    text = (
        'name = "step"\n[terrain]\nextent_m = [-3, -3, 4, 3]\n'
        "[[rocks]]\nshape = 'box'\nx_m = 1.6\ny_m = 0\n"
        f"size_m = [1.6, 1.6, {step_m:.4f}]\n"
    )
    with RoverModel.create(parse_scenario(text)) as model:
        _drive(model, speed_m_s=0.05)
        for _ in range(round(40.0 / PERIOD_S)):
            model.step(PERIOD_S)
            pose = model.truth_pose()
            if abs(pose.pitch_rad) > math.radians(60) or abs(pose.roll_rad) > math.radians(45):
                return False
        wheels_z = [z for _, _, z in model.wheel_world_positions()]
    on_top = step_m + DEFAULT_PARAMS.geometry.wheel_radius_m
    return all(abs(z - on_top) < 0.01 for z in wheels_z)


def max_step_m() -> float:
    low, high = 0.0, 0.30
    while high - low > 0.005:
        middle = (low + high) / 2
        if climbs(middle):
            low = middle
        else:
            high = middle
    return low


def run() -> list[Figure]:
    marsyard = load_scenario("marsyard")
    rough = physics_rtf(marsyard)
    flat = physics_rtf(load_scenario("fig11"))
    culled = render_ms(marsyard, DEFAULT_PARAMS)
    draw_all = dataclasses.replace(
        DEFAULT_PARAMS, terrain_render=TerrainRenderParams(visible_radius_m=100.0)
    )
    everything = render_ms(marsyard, draw_all, pairs=3)
    steps_per_s = rough / DEFAULT_PARAMS.physics.step_s
    return [
        Figure(
            "plant_physics_rtf",
            rough,
            "x real",
            target="> 20x (room for the ECUs: plant_rtf_no_camera >= 20x)",
            baseline=flat,
            baseline_name="the same on flat fig11",
        ),
        Figure("plant_physics_steps_per_s", steps_per_s, "steps/s", target="100 Hz physics"),
        Figure(
            "plant_stereo_render_ms",
            culled,
            "ms/pair",
            target="<= 100 ms (plant_rtf_stereo >= 10x with a pair per 2 s)",
            baseline=everything,
            baseline_name="whole map drawn",
        ),
        Figure("plant_max_step_m", max_step_m(), "m", target=">= 0.065 (half a wheel diameter)"),
    ]
