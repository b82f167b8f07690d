"""``[rover]`` and ``[rover.geometry]``: the rover's id and geometry, and the geometry's
checks across its keys."""

from __future__ import annotations

from dataclasses import dataclass, field

from gateway.config.key import config_key


@dataclass(frozen=True)
class GeometrySection:
    """The rover's geometry (``pilot.geometry.RoverGeometry``); defaults: Rocky 7."""

    wheel_radius_m: float = config_key(0.065, "wheel radius", min_value=0.01, max_value=1.0)
    track_m: float = config_key(
        0.36, "lateral distance between left and right wheel centres", min_value=0.05, max_value=5.0
    )
    wheel_x_m: tuple[float, ...] = config_key(
        (0.25, -0.05, -0.25),
        "body-frame x of the front, middle and rear axles (front > middle > rear)",
        min_value=-5.0,
        max_value=5.0,
    )
    pivot_x_m: float = config_key(
        -0.15,
        "body x of the line of centres of rotation (between the middle and rear axles)",
        min_value=-5.0,
        max_value=5.0,
    )
    steer_limit_rad: float = config_key(
        1.5, "front steering limit either side of straight", min_value=0.05, max_value=1.6
    )
    front_x_m: float = config_key(
        0.30,
        "body x of the rover's front edge (stand-offs are measured from it)",
        min_value=-5.0,
        max_value=5.0,
    )
    half_length_m: float = config_key(
        0.32,
        "avoidance footprint: half the body length around the body origin",
        min_value=0.05,
        max_value=5.0,
    )
    half_width_m: float = config_key(
        0.21, "avoidance footprint: half the rover's width", min_value=0.05, max_value=5.0
    )
    stereo_x_m: float = config_key(
        0.25, "stereo head: left camera body x", min_value=-5.0, max_value=5.0
    )
    stereo_y_m: float = config_key(
        0.035, "stereo head: left camera body y", min_value=-5.0, max_value=5.0
    )
    stereo_z_m: float = config_key(
        0.29, "stereo head: left camera height", min_value=0.0, max_value=5.0
    )
    stereo_roll_rad: float = config_key(0.0, "stereo head: roll", min_value=-3.2, max_value=3.2)
    stereo_pitch_rad: float = config_key(
        0.6283185307179586, "stereo head: pitch, positive nose down", min_value=-1.6, max_value=1.6
    )
    stereo_yaw_rad: float = config_key(0.0, "stereo head: yaw", min_value=-3.2, max_value=3.2)


@dataclass(frozen=True)
class RoverSection:
    id: str = config_key("rocky7", "rover id: Zenoh keys live under rover/<id>/")
    geometry: GeometrySection = field(default_factory=GeometrySection)


def check_geometry(g: GeometrySection, problems: list[str]) -> None:
    """Problems of ``[rover.geometry]`` across its keys, each naming the key."""
    front, middle, rear = g.wheel_x_m
    where = "rover.geometry"
    if not front > middle > rear:
        problems.append(
            f"{where}.wheel_x_m: axles must be front > middle > rear, got {list(g.wheel_x_m)}"
        )
        return
    if not rear <= g.pivot_x_m <= middle:
        problems.append(
            f"{where}.pivot_x_m: {g.pivot_x_m} m must lie between the middle and rear axles "
            f"({middle} .. {rear} m)"
        )
    if g.front_x_m < front:
        problems.append(f"{where}.front_x_m: {g.front_x_m} m is behind the front axle ({front} m)")
    if g.half_width_m < g.track_m / 2:
        problems.append(
            f"{where}.half_width_m: {g.half_width_m} m does not cover the wheels "
            f"(track_m / 2 = {g.track_m / 2} m)"
        )
    if g.half_length_m < max(front, -rear):
        problems.append(
            f"{where}.half_length_m: {g.half_length_m} m does not cover the axles "
            f"({front} .. {rear} m)"
        )
