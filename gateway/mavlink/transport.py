"""The UDP side of the endpoint: the address convention, one non-blocking socket, peers.

Addresses use pymavlink's connection-string spelling:

- ``udpin:HOST:PORT`` (alias ``udp:``): listen on HOST:PORT; ground stations send first
  (MAVProxy and QGroundControl send a HEARTBEAT every second) and the vehicle answers
  and streams to every peer heard within ``peer_timeout_s``. Deployment:
  ``udpin:0.0.0.0:14550`` (MAVProxy then connects with ``--master=udpout:ROVER:14550``);
  tests: ``udpin:127.0.0.1:0`` (port 0 picks a free port, see ``local_address``).
- ``udpout:HOST:PORT``: stream to a fixed ground station at HOST:PORT (the vehicle
  speaks first, as ArduPilot SITL does towards MAVProxy on 14550); replies from other
  peers are answered too.
"""

from __future__ import annotations

import errno
import socket
from dataclasses import dataclass

Address = tuple[str, int]
MAX_DATAGRAM = 65_535


class AddressError(ValueError):
    """A connection string the endpoint cannot use."""


@dataclass(frozen=True, slots=True)
class UdpAddress:
    """A parsed connection string: ``listen`` True for udpin, False for udpout."""

    listen: bool
    host: str
    port: int

    @staticmethod
    def parse(text: str) -> UdpAddress:
        scheme, sep, rest = text.partition(":")
        host, sep2, port_text = rest.rpartition(":")
        if not sep or not sep2 or scheme not in ("udpin", "udp", "udpout") or not host:
            raise AddressError(
                f"MAVLink address {text!r}: expected udpin:HOST:PORT or udpout:HOST:PORT"
            )
        try:
            port = int(port_text)
        except ValueError:
            port = -1
        if not 0 <= port <= 65_535 or (scheme == "udpout" and port == 0):
            raise AddressError(f"MAVLink address {text!r}: bad port {port_text!r}")
        return UdpAddress(listen=scheme != "udpout", host=host, port=port)

    def __str__(self) -> str:
        return f"{'udpin' if self.listen else 'udpout'}:{self.host}:{self.port}"


@dataclass(frozen=True, slots=True)
class Peer:
    """Who sent a message: its MAVLink ids and the UDP address to answer."""

    system: int
    component: int
    address: Address


class UdpLink:
    """One non-blocking UDP socket and the set of peers telemetry goes to."""

    def __init__(
        self, address: UdpAddress, *, peer_timeout_s: float = 10.0, max_peers: int = 8
    ) -> None:
        self._fixed: Address | None = None
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setblocking(False)
            if address.listen:
                self._sock.bind((address.host, address.port))
            else:
                self._fixed = (socket.gethostbyname(address.host), address.port)
                loopback = self._fixed[0].startswith("127.")
                self._sock.bind(("127.0.0.1" if loopback else "0.0.0.0", 0))
        except OSError as exc:
            self._sock.close()
            raise AddressError(f"MAVLink address {address}: {exc.strerror}") from exc
        self._peer_timeout_s = peer_timeout_s
        self._max_peers = max_peers
        self._peers: dict[Address, float] = {}
        self.send_errors = 0

    @property
    def local_address(self) -> Address:
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    def fileno(self) -> int:
        return self._sock.fileno()

    def receive(self) -> tuple[bytes, Address] | None:
        """One waiting datagram and its sender, or None when there is none."""
        try:
            data, sender = self._sock.recvfrom(MAX_DATAGRAM)
        except BlockingIOError:
            return None
        except OSError as exc:
            if exc.errno in (errno.ECONNREFUSED, errno.EINTR):
                return None
            raise
        return data, (str(sender[0]), int(sender[1]))

    def remember(self, address: Address, now_s: float) -> None:
        """Stream to ``address`` from now on (until it is silent for the peer timeout)."""
        if address not in self._peers and len(self._peers) >= self._max_peers:
            del self._peers[min(self._peers, key=self._peers.__getitem__)]
        self._peers[address] = now_s

    def expire(self, now_s: float) -> None:
        for address, heard in list(self._peers.items()):
            if now_s - heard > self._peer_timeout_s:
                del self._peers[address]

    def destinations(self) -> list[Address]:
        fixed = [self._fixed] if self._fixed else []
        return fixed + [a for a in self._peers if a != self._fixed]

    def send(self, data: bytes, address: Address) -> None:
        try:
            self._sock.sendto(data, address)
        except OSError:
            self.send_errors += 1

    def close(self) -> None:
        self._sock.close()
