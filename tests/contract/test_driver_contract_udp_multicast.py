"""The driver contract on python-can's ``udp_multicast`` across two processes.

Both ends live in a private network namespace this module creates (``unshare --net``,
loopback only, multicast routed to it), so no multicast leaves the machine. The pilot's
bus is opened in this process (this thread enters the namespace for the ``socket`` calls
only); the fake nodes run in a child process inside the same namespace.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import pytest

from drivers.bus_config import UDP_MULTICAST_GROUP
from drivers.rover_bus import RoverBus
from tests.support.bus_pairs import BusPair, netns_udp_bus_pair
from tests.support.driver_contract import DriverContract
from tests.support.waiting import HANG_GUARD_S
from vcan_sim.harness.netns import PrivateNetns
from vcan_sim.harness.responder import ResponderSpec


@pytest.mark.netns
class TestDriverContractUdpMulticast(DriverContract):
    @pytest.fixture
    def bus_pair(self, netns: PrivateNetns) -> Iterator[BusPair]:
        with netns_udp_bus_pair(netns) as pair:
            yield pair


@pytest.mark.netns
def test_junk_datagrams_on_the_group_are_counted_not_raised(netns: PrivateNetns) -> None:
    """A datagram that is no python-can frame (python-can raises on it) must not escape."""
    with netns_udp_bus_pair(netns) as pair:
        rover = RoverBus(pair.pilot)
        rover.configure()
        with netns.entered():
            sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sender.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
            for _ in range(5):
                sender.sendto(b"\xc1 not msgpack", (UDP_MULTICAST_GROUP, 43113))
            deadline = time.monotonic() + HANG_GUARD_S
            while rover.receiver.rx_errors < 5 and time.monotonic() < deadline:
                rover.poll(timeout_s=0.1)
        finally:
            sender.close()
        assert rover.receiver.rx_errors == 5
        assert "could not unpack" in rover.receiver.last_rx_error
        pair.nodes.start(ResponderSpec())
        k = rover.send_sync()
        assert rover.collect(k, timeout_s=2.0).wheels[0].valid  # the bus still works
