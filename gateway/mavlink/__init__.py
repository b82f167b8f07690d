"""The MAVLink 2 link of ``morca pilot``: the rover as a vehicle to ground stations.

``MavlinkVehicle`` is the endpoint (one UDP socket, driven by ``poll(now_s)``);
``VehicleModel`` is what it needs from the rest of the service. ``docs/mavlink.md``
describes the surface as a ground station sees it.
"""

from gateway.mavlink.model import (
    ACCEPTED,
    MissionState,
    Outcome,
    ParamSpec,
    Result,
    Snapshot,
    VehicleModel,
)
from gateway.mavlink.settings import LinkSettings
from gateway.mavlink.signing import SigningError, SigningPolicy
from gateway.mavlink.transport import AddressError
from gateway.mavlink.vehicle import LinkStats, MavlinkVehicle

__all__ = [
    "ACCEPTED",
    "AddressError",
    "LinkSettings",
    "LinkStats",
    "MavlinkVehicle",
    "MissionState",
    "Outcome",
    "ParamSpec",
    "Result",
    "SigningError",
    "SigningPolicy",
    "Snapshot",
    "VehicleModel",
]
