"""The plant's rovers (vcan_sim.plant.rovers): each parameter set and its pilot
configuration describe one rover, and the larger OSR-sized rover drives on its wheels."""

from __future__ import annotations

import math

import pytest

from gateway.camera.cli import head_pose
from gateway.config import load_config
from gateway.runtime import rover_geometry
from vcan_sim.plant.rover_model import RoverModel
from vcan_sim.plant.rovers import ROVERS, pilot_config
from vcan_sim.scenarios.reader import load_scenario

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("name", sorted(ROVERS))
def test_the_pilot_configuration_is_the_plants_rover(name: str) -> None:
    params = ROVERS[name]
    config = load_config(pilot_config(name), check_files=False)
    geometry = rover_geometry(config.rover.geometry)
    g = params.geometry
    assert geometry.wheel_radius_m == g.wheel_radius_m
    assert geometry.track_m == g.track_m
    assert geometry.wheel_x_m == g.wheel_x_m
    assert geometry.pivot_x_m == g.bogie_pivot_x_m
    assert geometry.steer_limit_rad == g.steer_limit_rad
    reach_x = max(abs(x) for x in g.wheel_x_m) + g.wheel_radius_m
    reach_y = g.track_m / 2 + g.wheel_width_m / 2
    section = config.rover.geometry
    assert section.half_length_m >= reach_x
    assert section.half_width_m >= reach_y
    camera = params.camera
    pose = head_pose(config)
    assert (pose.x_m, pose.y_m, pose.z_m) == (camera.x_m, camera.y_m, camera.z_m)
    assert pose.pitch_rad == pytest.approx(camera.pitch_rad)


def test_the_osr_sized_rover_drives_at_its_wheels_speed() -> None:
    params = ROVERS["osr"]
    wheel_rad_s = 0.1 / params.geometry.wheel_radius_m
    with RoverModel.create(load_scenario("fig11"), params) as model:
        for _ in range(100):  # settle on its six wheels
            model.step(0.01)
        start = model.truth_pose()
        for _ in range(300):
            for i in range(6):
                model.set_wheel_velocity(i, target_rad_s=wheel_rad_s, max_torque_nm=6.0)
            model.step(0.01)
        end = model.truth_pose()
    distance_m = math.hypot(end.x_m - start.x_m, end.y_m - start.y_m)
    assert distance_m == pytest.approx(0.1 * 3.0, rel=0.03)  # 3 s at 0.1 m/s, no slip
    assert abs(end.yaw_rad - start.yaw_rad) < 0.01
