"""``[rover.geometry]``: the rover's geometry in the service configuration, validated
naming the key, with Rocky 7's values as defaults, and taken by every consumer the
runtime builds (estimator, wheel coordinator, controllers, avoidance footprint, the
elevation grid's near edge)."""

from __future__ import annotations

from pathlib import Path

import pytest

from gateway.config import ConfigError, load_config
from gateway.runtime import build_pilot, rover_geometry
from pilot.avoidance import AvoidanceParams
from pilot.commands import ForwardTuning
from pilot.elevation import ElevationParams
from pilot.geometry import ROCKY7

OSR_TOML = Path(__file__).resolve().parents[2] / "vcan_sim" / "plant" / "rovers" / "osr.toml"


def test_the_defaults_are_rocky_7_and_build_the_pilot_of_before() -> None:
    config = load_config(None, check_files=False)
    assert rover_geometry(config.rover.geometry) == ROCKY7
    pilot, mapper = build_pilot(config)
    assert pilot.tuning == ForwardTuning()
    assert pilot.params.avoidance == AvoidanceParams()
    assert mapper.params == ElevationParams()


def test_a_configured_rover_reaches_every_consumer() -> None:
    config = load_config(OSR_TOML, check_files=False)
    geometry = rover_geometry(config.rover.geometry)
    assert geometry.track_m == 0.511
    assert geometry.wheel_x_m == (0.267, 0.0, -0.267)
    pilot, mapper = build_pilot(config)
    assert pilot.tuning.geometry == geometry  # the controllers' reference point
    assert pilot.tuning.front_x_m == 0.35
    assert pilot.avoidance.pivot_x_m == -0.1335
    assert pilot.params.avoidance.body_half_length_m == 0.35
    assert pilot.params.avoidance.body_half_width_m == 0.29
    assert mapper.params.grid_near_x_m == 0.35


@pytest.mark.parametrize(
    ("override", "problem"),
    [
        (
            "rover.geometry.wheel_x_m=[0.1, 0.2, 0.3]",
            "rover.geometry.wheel_x_m: axles must be front > middle > rear, got [0.1, 0.2, 0.3]",
        ),
        (
            "rover.geometry.wheel_x_m=[0.1, 0.2]",
            "rover.geometry.wheel_x_m: expected 3 numbers, got 2",
        ),
        (
            "rover.geometry.wheel_x_m=[0.3, 0.0, 9.0]",
            "rover.geometry.wheel_x_m[2]: must be in -5.0..5.0, got 9.0",
        ),
        (
            "rover.geometry.pivot_x_m=0.2",
            "rover.geometry.pivot_x_m: 0.2 m must lie between the middle and rear axles",
        ),
        (
            "rover.geometry.front_x_m=0.2",
            "rover.geometry.front_x_m: 0.2 m is behind the front axle (0.25 m)",
        ),
        (
            "rover.geometry.half_width_m=0.1",
            "rover.geometry.half_width_m: 0.1 m does not cover the wheels",
        ),
        (
            "rover.geometry.half_length_m=0.1",
            "rover.geometry.half_length_m: 0.1 m does not cover the axles",
        ),
        ("rover.geometry.track_m=0", "rover.geometry.track_m: must be >= 0.05, got 0"),
        (
            "rover.geometry.trak_m=0.4",
            "rover.geometry.trak_m: unknown key (did you mean 'track_m'?)",
        ),
        (
            'rover.geometry.stereo_pitch_rad="down"',
            "rover.geometry.stereo_pitch_rad: expected a number",
        ),
    ],
)
def test_a_bad_geometry_is_one_line_naming_the_key(override: str, problem: str) -> None:
    with pytest.raises(ConfigError) as caught:
        load_config(None, overrides=[override], check_files=False)
    assert len(caught.value.problems) == 1
    assert caught.value.problems[0].startswith(problem), caught.value.problems
