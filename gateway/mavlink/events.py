"""The events the MAVLink endpoint emits, declared once (``pilot.types.EventSpec``).

Each is sent to the operators as a STATUSTEXT by the endpoint itself
(``texted_by_endpoint``), and handed to the runtime by ``MavlinkVehicle.drain_events``.
"""

from __future__ import annotations

from pilot.types import EventSpec, Severity


def _spec(kind: str, severity: Severity, description: str) -> EventSpec:
    return EventSpec(f"mavlink.{kind}", severity, description, texted_by_endpoint=True)


AUTH_REFUSED = _spec(
    "auth_refused", Severity.WARNING, "a command that could move the rover was not signed"
)
COMMAND_REFUSED = _spec(
    "command_refused", Severity.WARNING, "a command was refused (invalid, or by the model)"
)
MISSION_LOADED = _spec("mission_loaded", Severity.INFO, "an uploaded mission was accepted")
MISSION_REJECTED = _spec(
    "mission_rejected", Severity.WARNING, "an upload failed; the mission is unchanged"
)
MISSION_UPLOAD_BUSY = _spec(
    "mission_upload_busy", Severity.WARNING, "a second ground station tried to upload"
)
MISSION_UPLOAD_CANCELLED = _spec(
    "mission_upload_cancelled", Severity.NOTICE, "the ground station cancelled an upload"
)
MISSION_UPLOAD_TIMEOUT = _spec(
    "mission_upload_timeout", Severity.WARNING, "an upload gave up after its retries"
)
PARAM_SET = _spec("param_set", Severity.INFO, "a parameter changed")
PARAM_REJECTED = _spec("param_rejected", Severity.WARNING, "a parameter change was refused")
SIGNING_STATE_ERROR = _spec(
    "signing_state_error", Severity.ERROR, "the signing state file cannot be written"
)
HANDLER_ERROR = _spec(
    "handler_error", Severity.ERROR, "a message could not be handled (a bug: see the log)"
)

ALL: tuple[EventSpec, ...] = (
    AUTH_REFUSED,
    COMMAND_REFUSED,
    MISSION_LOADED,
    MISSION_REJECTED,
    MISSION_UPLOAD_BUSY,
    MISSION_UPLOAD_CANCELLED,
    MISSION_UPLOAD_TIMEOUT,
    PARAM_SET,
    PARAM_REJECTED,
    SIGNING_STATE_ERROR,
    HANDLER_ERROR,
)
"""Every event the endpoint emits."""
