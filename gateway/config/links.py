"""``[can]``, ``[zenoh]`` and ``[mavlink]``: the service's three links."""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from gateway.config.key import config_key


@dataclass(frozen=True)
class CanSection:
    interface: str = config_key(
        "socketcan",
        "python-can interface",
        choices=("socketcan", "virtual", "udp_multicast"),
    )
    channel: str = config_key("can0", "python-can channel (can0, vcan0, a multicast group, a name)")
    bitrate: int = config_key(
        1_000_000, "CAN bit rate in bit/s", min_value=10_000, max_value=1_000_000
    )
    dbc: str = config_key("", "path of the DBC file; empty means the packaged dbc/rocky7.dbc")
    options: Mapping[str, Any] = config_key(
        types.MappingProxyType({}), "extra keyword options passed to python-can's Bus"
    )
    authentication: str = config_key(
        "off",
        "command frames: off (E2E CRC + counter) or secoc (CAN FD, MAC + freshness; "
        "docs/security.md)",
        choices=("off", "secoc"),
    )
    key_file: str = config_key(
        "/etc/morca/can.key", "secoc: the command key file (mode 0600 or stricter)"
    )


@dataclass(frozen=True)
class ZenohSection:
    mode: str = config_key("peer", "zenoh session mode", choices=("peer", "client"))
    listen: tuple[str, ...] = config_key(
        ("tcp/127.0.0.1:7447",), "endpoints to listen on (peer mode)"
    )
    connect: tuple[str, ...] = config_key((), "endpoints to connect to (a router in client mode)")
    telemetry_rate_hz: float = config_key(
        10.0, "rate of the telemetry/* publications", min_value=0.1, max_value=100.0
    )
    config_file: str = config_key(
        "",
        "zenoh JSON5 file adding authentication and access control (docs/security.md); "
        "zenoh.mode, listen and connect override it; empty: none",
    )


@dataclass(frozen=True)
class MavlinkSection:
    address: str = config_key("udpin:127.0.0.1:14550", "pymavlink connection string of the vehicle")
    system_id: int = config_key(1, "MAVLink system id of the rover", min_value=1, max_value=255)
    component_id: int = config_key(1, "MAVLink component id", min_value=1, max_value=255)
    signing: str = config_key(
        "required", "signing policy", choices=("off", "unsigned-telemetry", "required")
    )
    key_file: str = config_key("/etc/morca/mavlink.key", "signing key file (mode 0600 or stricter)")
    stream_rates_hz: Mapping[str, Any] = config_key(
        types.MappingProxyType({}),
        "rates of the streamed messages by name, e.g. { ATTITUDE = 10.0 }; others default",
    )
