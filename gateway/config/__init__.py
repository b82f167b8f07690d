"""The configuration of ``morca pilot``: one TOML file plus command-line overrides.

Every key is declared once, in the section dataclasses (``rover``, ``links``, ``drives``,
``camera``, ``service``), with its type, default, allowed range and a one-line
description; ``docs/configuration.md`` and ``scripts/morca.example.toml`` list the same
keys. ``reader`` reads the whole file through the shared schema layer
(``gateway.toml_schema``, the scenarios' too) and reports every problem as one line naming
the key (unknown keys, wrong types, values out of range, missing files: ``checks``,
``zenoh_checks``), so a rover team sees the mistake before the rover moves.

Overrides use the same dotted names as the errors: ``--set can.channel=vcan0``; the value
is read as a TOML value when it parses as one (``cycle.rate_hz=20``), else as a string.
Import from this package; its modules are how it is arranged.
"""

from gateway.config.camera import CameraSection
from gateway.config.drives import DrivesSection
from gateway.config.environment import KEY_CREDENTIAL, environment_defaults
from gateway.config.links import CanSection, MavlinkSection, ZenohSection
from gateway.config.reader import ConfigError, describe, load_config
from gateway.config.rover import GeometrySection, RoverSection
from gateway.config.service import (
    CycleSection,
    GeoSection,
    PerceptionSection,
    PilotSection,
    ServiceConfig,
    StateSection,
    configured_origin,
)
from gateway.config.zenoh_checks import check_zenoh_file, is_zenoh_endpoint

__all__ = [
    "KEY_CREDENTIAL",
    "CameraSection",
    "CanSection",
    "ConfigError",
    "CycleSection",
    "DrivesSection",
    "GeoSection",
    "GeometrySection",
    "MavlinkSection",
    "PerceptionSection",
    "PilotSection",
    "RoverSection",
    "ServiceConfig",
    "StateSection",
    "ZenohSection",
    "check_zenoh_file",
    "configured_origin",
    "describe",
    "environment_defaults",
    "is_zenoh_endpoint",
    "load_config",
]
