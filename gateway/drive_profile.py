"""The drive profile chosen in configuration (``[drives] profile``): the rover bus the
runtime builds, ``RoverBus`` (rocky7) or ``Cia402RoverBus`` (CiA 402), with the same
interface, so nothing above the drivers changes with the profile (``docs/drives.md``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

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
from drivers.rover_interface import RoverBusInterface
from drivers.secoc import SecOcSender

if TYPE_CHECKING:  # gateway.config imports this module for its checks
    from gateway.config import DrivesSection

AnyRoverBus = RoverBusInterface


def _spec(section: DrivesSection, kind: str) -> DriveSpec:
    """The wheel or steering drives' spec from the ``{kind}_*`` keys of ``[drives]``."""

    def key(name: str) -> Any:
        return getattr(section, f"{kind}_{name}")

    default = default_wheel_spec() if kind == "wheel" else default_steer_spec()
    changes: dict[str, object] = {
        "mode": mode_named(key("mode")),
        "units": DriveUnits(
            encoder_counts_per_rev=key("encoder_counts_per_rev"), gear_ratio=key("gear_ratio")
        ),
        "max_velocity_rad_s": key("max_velocity_rad_s"),
        "acceleration_rad_s2": key("acceleration_rad_s2"),
        "quick_stop_deceleration_rad_s2": key("quick_stop_deceleration_rad_s2"),
    }
    if key("eds"):
        changes["eds"] = Path(key("eds"))
    if kind == "wheel":
        changes["temperature_index"] = section.wheel_temperature_index
    else:
        changes["max_angle_rad"] = section.steer_max_angle_rad
    return dataclasses.replace(default, **changes)  # type: ignore[arg-type]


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
        wheel=_spec(section, "wheel"),
        steer=_spec(section, "steer"),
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
            problems.append(f"drives.{kind}_eds: cannot load EDS file {str(spec.eds)!r}: {reason}")
    return problems


def build_rover_bus(
    bus: can.BusABC,
    section: DrivesSection,
    *,
    codec: Codec,
    config: RoverBusConfig,
    bitrate_bit_s: int,
    clock: Callable[[], float] | None = None,
    secoc: SecOcSender | None = None,
) -> AnyRoverBus:
    """The rover bus of the configured profile on ``bus`` (``secoc``: rocky7 only)."""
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
    return RoverBus(
        bus, codec=codec, config=config, bitrate_bit_s=bitrate_bit_s, secoc=secoc, **extra
    )
