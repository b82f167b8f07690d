"""The events the drivers emit, declared once (``pilot.types.EventSpec``).

The NMT master (``drivers.nmt_master``) raises them from heartbeats, emergencies and
NMT states; ``RoverBus.drain_events`` hands them to the runtime; the rejection watch
(``drivers.rejection_watch``) raises ``can.junk``. They are reports: what the pilot
reacts to is its own conclusion from ``Samples.node_health`` (``node.*``).
"""

from __future__ import annotations

from pilot.types import EventSpec, Severity

EMCY = EventSpec("can.emcy", Severity.ERROR, "a node sent an emergency (EMCY, non-zero code)")
EMCY_CLEARED = EventSpec(
    "can.emcy_cleared", Severity.NOTICE, "a node cleared its emergency (EMCY NO_ERROR)"
)
NODE_STATE = EventSpec(
    "can.node_state", Severity.INFO, "a node's heartbeat reports a new NMT state"
)
NODE_FAULT_STATE = EventSpec(
    "can.node_fault_state", Severity.ERROR, "a node's heartbeat reports NMT state FAULT"
)
NODE_SILENT = EventSpec("can.node_silent", Severity.WARNING, "a node stopped answering")
NODE_ANSWERING = EventSpec("can.node_answering", Severity.INFO, "a silent node answers again")
NODE_LEFT_STATE = EventSpec(
    "can.node_left_state",
    Severity.ERROR,
    "a node left its commanded NMT state unbidden (rebooted?): faulty until it is back",
)
JUNK = EventSpec(
    "can.junk",
    Severity.WARNING,
    "more frames than the threshold rate were rejected (the reasons are in the message)",
)
JUNK_CLEARED = EventSpec(
    "can.junk_cleared", Severity.NOTICE, "the rejection rate is back under half the threshold"
)

ALL: tuple[EventSpec, ...] = (
    EMCY,
    EMCY_CLEARED,
    NODE_STATE,
    NODE_FAULT_STATE,
    NODE_SILENT,
    NODE_ANSWERING,
    NODE_LEFT_STATE,
    JUNK,
    JUNK_CLEARED,
)
"""Every event the drivers emit."""
