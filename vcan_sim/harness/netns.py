"""A private network namespace for python-can ``udp_multicast`` (DESIGN §9).

More: ``docs/harness.md`` (vcan_sim.harness.netns).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import subprocess
from collections.abc import Iterator

CLONE_NEWNET = 0x40000000
SETUP_TIMEOUT_S = 30.0


class NetnsError(RuntimeError):
    """The namespace could not be made or entered."""


def netns_unavailable() -> str | None:
    """None when a private network namespace can be made here, else the reason."""
    if os.geteuid() != 0:
        return "needs root to create a private network namespace (unshare --net)"
    for tool in ("unshare", "nsenter", "ip"):
        if shutil.which(tool) is None:
            return f"needs {tool} (util-linux / iproute2)"
    try:
        probe = subprocess.run(
            ["unshare", "--net", "--", "ip", "link", "set", "lo", "up"],
            capture_output=True,
            text=True,
            check=False,
            timeout=SETUP_TIMEOUT_S,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"cannot create a network namespace here: {exc}"
    if probe.returncode != 0:
        return f"cannot create a network namespace here: {probe.stderr.strip()}"
    return None


class PrivateNetns:
    """A network namespace with only ``lo`` (see the module docstring); a context
    manager, ``close()`` is idempotent."""

    def __init__(self) -> None:
        script = (
            "ip link set lo up && ip link set lo multicast on && "
            "ip route add 224.0.0.0/4 dev lo && echo ready && read -r _ ; exit 0"
        )
        self._holder = subprocess.Popen(
            ["unshare", "--net", "--", "sh", "-c", script],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert self._holder.stdout is not None
        line = self._holder.stdout.readline().strip()
        if line != "ready":
            self.close()
            raise NetnsError(f"could not set up the network namespace: {line!r}")
        self.path = f"/proc/{self._holder.pid}/ns/net"

    def __enter__(self) -> PrivateNetns:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextlib.contextmanager
    def entered(self) -> Iterator[None]:
        """Run the block with this thread inside the namespace (see the module docstring)."""
        libc = ctypes.CDLL(None, use_errno=True)
        with open("/proc/thread-self/ns/net") as own, open(self.path) as target:
            if libc.setns(target.fileno(), CLONE_NEWNET) != 0:
                raise NetnsError(
                    f"setns into the namespace failed: {os.strerror(ctypes.get_errno())}"
                )
            try:
                yield
            finally:
                if libc.setns(own.fileno(), CLONE_NEWNET) != 0:
                    raise NetnsError(f"setns back failed: {os.strerror(ctypes.get_errno())}")

    def command(self, argv: list[str]) -> list[str]:
        """``argv`` run inside the namespace."""
        return ["nsenter", f"--net={self.path}", "--", *argv]

    def close(self) -> None:
        if self._holder.poll() is None:
            assert self._holder.stdin is not None
            self._holder.stdin.close()
            self._holder.wait(timeout=SETUP_TIMEOUT_S)
        for stream in (self._holder.stdout, self._holder.stderr):
            if stream is not None:
                stream.close()


__all__ = ["NetnsError", "PrivateNetns", "netns_unavailable"]
