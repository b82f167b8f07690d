"""The driver contract on python-can's ``udp_multicast`` across two processes.

Both ends live in a private network namespace this module creates (``unshare --net``,
loopback only, multicast routed to it), so no multicast leaves the machine. The pilot's
bus is opened in this process (this thread enters the namespace for the ``socket`` calls
only); the fake nodes run in a child process inside the same namespace.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.contract.bus_pairs import BusPair, PrivateNetns, can_create_netns, netns_udp_bus_pair
from tests.contract.driver_contract import DriverContract

REASON = can_create_netns()


@pytest.fixture(scope="module")
def netns() -> Iterator[PrivateNetns]:
    if REASON is not None:
        pytest.skip(REASON)
    namespace = PrivateNetns()
    try:
        yield namespace
    finally:
        namespace.close()


@pytest.mark.netns
class TestDriverContractUdpMulticast(DriverContract):
    @pytest.fixture
    def bus_pair(self, netns: PrivateNetns) -> Iterator[BusPair]:
        with netns_udp_bus_pair(netns) as pair:
            yield pair
