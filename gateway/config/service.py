"""``ServiceConfig``, the whole configuration, with its small sections (``[cycle]``,
``[perception]``, ``[pilot]``, ``[state]``, ``[geo]``) and the configured origin."""

from __future__ import annotations

from dataclasses import dataclass, field

from gateway.config.camera import CameraSection
from gateway.config.drives import DrivesSection
from gateway.config.key import config_key
from gateway.config.links import CanSection, MavlinkSection, ZenohSection
from gateway.config.rover import RoverSection
from gateway.geodesy import GeoOrigin


@dataclass(frozen=True)
class CycleSection:
    clock: str = config_key(
        "wall", "cycle clock: wall (the rover) or lockstep (HIL)", choices=("wall", "lockstep")
    )
    rate_hz: float = config_key(50.0, "SYNC rate", min_value=10.0, max_value=100.0)
    answer_timeout_s: float = config_key(
        0.008,
        "how long to wait for the answers to a SYNC (lockstep: give the plant time)",
        min_value=0.0005,
        max_value=10.0,
    )
    silent_cycles: int = config_key(
        3, "a node that misses this many SYNCs in a row is silent", min_value=1, max_value=50
    )


@dataclass(frozen=True)
class PerceptionSection:
    latency_s: float = config_key(
        0.3,
        "lockstep: a stereo frame is applied this long after it was taken (whole cycles)",
        min_value=0.0,
        max_value=60.0,
    )
    stereo_period_s: float = config_key(
        0.0,
        "lockstep: the plant's stereo period, so the pilot waits for each frame (0: none)",
        min_value=0.0,
        max_value=600.0,
    )
    frame_timeout_s: float = config_key(
        10.0, "lockstep: longest wait for an expected stereo frame", min_value=0.1, max_value=600.0
    )
    max_map_age_s: float = config_key(
        0.0,
        "driving with no new elevation map for this long holds the rover (0: not checked)",
        min_value=0.0,
        max_value=600.0,
    )


@dataclass(frozen=True)
class PilotSection:
    cruise_speed_m_s: float = config_key(
        0.1, "cruise speed at start (the paper: 0.1 m/s)", min_value=0.01, max_value=0.5
    )
    final_condition: bool = config_key(
        True, "the paper's final condition: a goal is done when reached or passed (false: never)"
    )


@dataclass(frozen=True)
class StateSection:
    dir: str = config_key(
        "/var/lib/morca",
        "directory for persistent state (signing timestamp, pose checkpoint, parameters, "
        "origin and home, mission)",
    )
    checkpoint_rate_hz: float = config_key(
        10.0, "rate of the pose checkpoint in state.dir", min_value=0.1, max_value=100.0
    )


@dataclass(frozen=True)
class GeoSection:
    enabled: bool = config_key(
        False,
        "place the world frame on the Earth at the origin below (false: no origin until a "
        "ground station sends SET_GPS_GLOBAL_ORIGIN)",
    )
    origin_lat_deg: float = config_key(
        0.0,
        "latitude of the world frame's origin, WGS-84 degrees",
        min_value=-89.9999,
        max_value=89.9999,
    )
    origin_lon_deg: float = config_key(
        0.0, "longitude of the world frame's origin, degrees", min_value=-180.0, max_value=180.0
    )
    origin_alt_m: float = config_key(
        0.0,
        "height of the origin above the WGS-84 ellipsoid, m",
        min_value=-10_000.0,
        max_value=100_000.0,
    )
    heading_deg: float = config_key(
        0.0,
        "compass bearing of world +x (the rover's heading at start), degrees from true north",
        min_value=-360.0,
        max_value=360.0,
    )


@dataclass(frozen=True)
class ServiceConfig:
    """The whole ``morca pilot`` configuration."""

    rover: RoverSection = field(default_factory=RoverSection)
    can: CanSection = field(default_factory=CanSection)
    cycle: CycleSection = field(default_factory=CycleSection)
    perception: PerceptionSection = field(default_factory=PerceptionSection)
    pilot: PilotSection = field(default_factory=PilotSection)
    zenoh: ZenohSection = field(default_factory=ZenohSection)
    mavlink: MavlinkSection = field(default_factory=MavlinkSection)
    state: StateSection = field(default_factory=StateSection)
    drives: DrivesSection = field(default_factory=DrivesSection)
    camera: CameraSection = field(default_factory=CameraSection)
    geo: GeoSection = field(default_factory=GeoSection)


def configured_origin(config: ServiceConfig) -> GeoOrigin | None:
    """The ``[geo]`` origin, None when none is configured (``geo.enabled`` false)."""
    geo = config.geo
    if not geo.enabled:
        return None
    return GeoOrigin(geo.origin_lat_deg, geo.origin_lon_deg, geo.origin_alt_m, geo.heading_deg)
