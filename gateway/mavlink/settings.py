"""``LinkSettings``: the configuration of the MAVLink endpoint (defaults in ``docs/mavlink.md``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.signing import SigningPolicy


@dataclass(frozen=True)
class LinkSettings:
    """Configuration of the endpoint (the runtime fills it from the service config).

    ``key_file`` and ``state_file`` are needed unless ``signing`` is OFF. Stream rates
    are per message name (``streams.STREAM_IDS``); missing names keep their defaults.
    ``max_distance_m`` bounds every position in missions and guided targets. Each ``poll``
    reads at most ``max_datagrams_per_poll`` datagrams and for at most ``receive_budget_s``;
    the rest waits in the socket (``docs/mavlink.md``, "Floods").
    """

    address: str = "udpin:127.0.0.1:14550"
    system_id: int = 1
    component_id: int = mavlink.MAV_COMP_ID_AUTOPILOT1
    signing: SigningPolicy = SigningPolicy.REQUIRED
    key_file: Path | None = None
    state_file: Path | None = None
    link_id: int = 0
    stream_rates_hz: Mapping[str, float] = field(default_factory=dict)
    min_interval_s: float = 0.02
    peer_timeout_s: float = 10.0
    mission_max_items: int = 500
    mission_timeout_s: float = 1.5
    mission_max_retries: int = 5
    max_distance_m: float = 1000.0
    state_save_interval_s: float = 10.0
    max_datagrams_per_poll: int = 256
    receive_budget_s: float = 0.002
    statustext_per_poll: int = 8
    statustext_queue: int = 64
