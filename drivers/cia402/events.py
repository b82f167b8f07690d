"""The events of the CiA 402 drive side, declared once (``pilot.types.EventSpec``).

They are reports for telemetry and the operators: what the pilot reacts to comes through
``Samples.node_health`` and ``Samples.node_faults`` (silent and faulty nodes), as with the
rocky7 profile.
"""

from __future__ import annotations

from pilot.types import EventSpec, Severity

EMCY = EventSpec("drives.emcy", Severity.ERROR, "a drive sent an emergency (CiA 402 code)")
EMCY_CLEARED = EventSpec("drives.emcy_cleared", Severity.NOTICE, "a drive's emergency cleared")
STATE = EventSpec("drives.state", Severity.INFO, "a drive's CiA 402 state changed")
FAULT = EventSpec(
    "drives.fault",
    Severity.ERROR,
    "a drive is in FAULT, left the state the pilot commanded, or ignored its controlword",
)
FAULT_RESET = EventSpec(
    "drives.fault_reset", Severity.NOTICE, "the pilot sent a fault reset (operator re-arm)"
)
NMT_STATE = EventSpec("drives.nmt_state", Severity.INFO, "a drive's NMT state changed")
REBOOTED = EventSpec(
    "drives.rebooted",
    Severity.ERROR,
    "a configured drive sent a boot-up: it is configured again and stays off until re-armed",
)
SILENT = EventSpec("drives.node_silent", Severity.WARNING, "a drive stopped answering SYNC")
ANSWERING = EventSpec("drives.node_answering", Severity.INFO, "a silent drive answers again")
CONFIGURED = EventSpec("drives.configured", Severity.INFO, "a drive's SDO configuration finished")
CONFIGURATION_FAILED = EventSpec(
    "drives.configuration_failed",
    Severity.ERROR,
    "a drive's SDO configuration failed (abort or timeout, the object named)",
)

ALL: tuple[EventSpec, ...] = (
    EMCY,
    EMCY_CLEARED,
    STATE,
    FAULT,
    FAULT_RESET,
    NMT_STATE,
    REBOOTED,
    SILENT,
    ANSWERING,
    CONFIGURED,
    CONFIGURATION_FAILED,
)
"""Every event the CiA 402 drive side emits (the IMU's are ``drivers.events``')."""
