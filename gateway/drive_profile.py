"""The drive profile chosen in configuration (``[drives] profile``): the rover bus the
runtime builds, ``RoverBus`` (rocky7) or ``Cia402RoverBus`` (CiA 402), with the same
interface, so nothing above the drivers changes with the profile (``docs/drives.md``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import can
import canopen

from drivers.cia402.config import (
    DEFAULT_NODE_IDS,
    DrivesConfig,
    DriveSpec,
    DriveUnits,
    default_steer_spec,
    default_wheel_spec,
    mode_named,
)
from drivers.cia402.rover_bus import Cia402RoverBus
from drivers.codec import Codec
from drivers.rover_bus import RoverBus
from drivers.rover_config import RoverBusConfig

if TYPE_CHECKING:  # gateway.config imports this module for its checks
    from gateway.config import DriveKindSection, DrivesSection

AnyRoverBus = RoverBus | Cia402RoverBus


def _spec(section: DriveKindSection, default: DriveSpec, what: str) -> DriveSpec:
    changes: dict[str, object] = {}
    if section.eds:
        changes["eds"] = Path(section.eds)
    if section.mode:
        changes["mode"] = mode_named(section.mode)
    units = default.units
    changes["units"] = DriveUnits(
        encoder_counts_per_rev=section.encoder_counts_per_rev or units.encoder_counts_per_rev,
        gear_ratio=section.gear_ratio or units.gear_ratio,
    )
    for key in (
        "max_velocity_rad_s",
        "acceleration_rad_s2",
        "quick_stop_deceleration_rad_s2",
        "max_angle_rad",
    ):
        if getattr(section, key):
            changes[key] = getattr(section, key)
    changes["temperature_index"] = section.temperature_index
    spec = dataclasses.replace(default, **changes)  # type: ignore[arg-type]
    if spec.mode.is_velocity != (what == "wheel"):
        raise ValueError(f"{spec.mode.name.lower()} is not a mode for the {what} drives")
    return spec


def drives_config(section: DrivesSection) -> DrivesConfig:
    """The ``DrivesConfig`` of a ``[drives]`` section (ValueError: what is wrong)."""
    node_ids = dict(DEFAULT_NODE_IDS)
    for name, node_id in section.node_ids.items():
        if name not in node_ids:
            raise ValueError(f"node_ids.{name}: not a drive (one of {', '.join(node_ids)})")
        if isinstance(node_id, bool) or not isinstance(node_id, int):
            raise ValueError(f"node_ids.{name}: expected an integer, got {node_id!r}")
        node_ids[name] = node_id
    return DrivesConfig(
        wheel=_spec(section.wheel, default_wheel_spec(), "wheel"),
        steer=_spec(section.steer, default_steer_spec(), "steer"),
        node_ids=node_ids,
        pilot_node_id=section.pilot_node_id,
        heartbeat_consumer_ms=section.heartbeat_consumer_ms,
        drive_heartbeat_ms=section.drive_heartbeat_ms,
        sdo_timeout_s=section.sdo_timeout_s,
        configure_timeout_s=section.configure_timeout_s,
    )


def drive_problems(section: DrivesSection) -> list[str]:
    """Problems with ``[drives]`` (each one line naming the key), for ``load_config``."""
    if section.profile != "cia402":
        return []
    try:
        config = drives_config(section)
    except ValueError as exc:
        return [f"drives: {exc}"]
    problems = []
    for kind, spec in (("wheel", config.wheel), ("steer", config.steer)):
        try:
            canopen.import_od(str(spec.eds))
        except Exception as exc:  # the EDS parser raises its own errors besides OSError
            reason = " ".join(str(exc).split()) or type(exc).__name__
            problems.append(f"drives.{kind}.eds: cannot load EDS file {str(spec.eds)!r}: {reason}")
    return problems


def build_rover_bus(
    bus: can.BusABC,
    section: DrivesSection,
    *,
    codec: Codec,
    config: RoverBusConfig,
    bitrate_bit_s: int,
    clock: Callable[[], float] | None = None,
) -> AnyRoverBus:
    """The rover bus of the configured profile on ``bus``."""
    extra = {} if clock is None else {"clock": clock}
    if section.profile == "cia402":
        return Cia402RoverBus(
            bus,
            drives=drives_config(section),
            codec=codec,
            config=config,
            bitrate_bit_s=bitrate_bit_s,
            **extra,
        )
    return RoverBus(bus, codec=codec, config=config, bitrate_bit_s=bitrate_bit_s, **extra)
