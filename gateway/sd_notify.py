"""systemd's notify protocol (sd_notify(3)) over ``NOTIFY_SOCKET``, without libsystemd.

The service tells systemd READY=1 once the bus and links are up, WATCHDOG=1 every cycle
batch (``WatchdogSec=`` in the unit; systemd restarts a pilot that stops answering), and
STOPPING=1 when it begins to shut down. Outside systemd (no ``NOTIFY_SOCKET``) every call
is a no-op, so the same code runs in a terminal and in tests.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Mapping


class Notifier:
    """Sends datagrams to the socket systemd named; a no-op when there is none."""

    def __init__(self, environ: Mapping[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        path = env.get("NOTIFY_SOCKET", "")
        self._address = "\0" + path[1:] if path.startswith("@") else path
        self._watchdog_s = self._parse_watchdog(env)
        self._socket: socket.socket | None = None
        self.errors = 0

    @staticmethod
    def _parse_watchdog(env: Mapping[str, str]) -> float | None:
        usec = env.get("WATCHDOG_USEC", "")
        pid = env.get("WATCHDOG_PID", "")
        if not usec.isdigit() or int(usec) == 0 or (pid and pid != str(os.getpid())):
            return None
        return int(usec) / 1e6

    @property
    def enabled(self) -> bool:
        """True when running under systemd with a notify socket."""
        return bool(self._address)

    @property
    def watchdog_interval_s(self) -> float | None:
        """How often WATCHDOG=1 is due (half systemd's timeout), or None if unwatched."""
        return None if self._watchdog_s is None else self._watchdog_s / 2.0

    def notify(self, **fields: str | int) -> bool:
        """Send ``KEY=value`` lines; True if sent. Never raises: a failed send is counted."""
        if not self._address:
            return False
        payload = "\n".join(f"{key.upper()}={value}" for key, value in fields.items())
        try:
            if self._socket is None:
                self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            self._socket.sendto(payload.encode(), self._address)
        except OSError:
            self.errors += 1
            return False
        return True

    def ready(self, status: str = "running") -> bool:
        return self.notify(ready=1, status=status)

    def watchdog(self) -> bool:
        return self.notify(watchdog=1)

    def stopping(self, status: str = "stopping: wheels stopped") -> bool:
        return self.notify(stopping=1, status=status)

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None
