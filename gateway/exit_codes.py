"""The exit statuses of every ``morca`` subcommand, one enum (``docs/deployment.md``).

``CONFIG`` is sysexits(3)'s ``EX_CONFIG``: the service unit names it in
``RestartPreventExitStatus=``, so a bad configuration is not restarted in a loop.
"""

from __future__ import annotations

import enum


class ExitCode(enum.IntEnum):
    """What a ``morca`` process's exit status means."""

    OK = 0
    """Done: the command did what it was asked (a demo: goal reached, no collision)."""
    FAILED = 1
    """Ran but failed: cannot start (a port in use, no CAN), a demo that missed its goal,
    telemetry that reached nobody."""
    USAGE = 2
    """Bad input on the command line or in a file named there; nothing was started."""
    CONFIG = 78
    """``morca pilot``: the configuration is invalid (EX_CONFIG); nothing was started."""
