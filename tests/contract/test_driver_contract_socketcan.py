"""The driver contract on the real kernel SocketCAN stack: python-can ``socketcan`` on vcan0.

The pilot's bus and the fake nodes' bus are two raw CAN sockets on ``vcan0`` in this
process (the nodes in a thread): every frame goes through the kernel's CAN core, its
per-socket receive queues and the vcan driver, as it would on a rover's ``can0``.

Runs only where a real ``vcan0`` exists: ``scripts/vcan-vm`` provides one, natively or in
a qemu VM. Inside the VM Python runs 12-15 times slower than on the host, so the waits are
wider than the contract's defaults (``collect`` still returns as soon as all answers are
in; ``answer_timeout_s`` is the wait in cycles where some node is meant to stay silent).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from drivers.bus_config import BusConfig
from tests.support.bus_pairs import BusPair, thread_bus_pair
from tests.support.driver_contract import DriverContract
from tests.support.socketcan_vcan0 import CHANNEL, require, vcan0_problem


@pytest.mark.socketcan
class TestDriverContractSocketcan(DriverContract):
    collect_timeout_s = 5.0
    answer_timeout_s = 0.5

    @pytest.fixture
    def bus_pair(self) -> Iterator[BusPair]:
        require(vcan0_problem())
        with thread_bus_pair(BusConfig.parse(f"socketcan:{CHANNEL}")) as pair:
            yield pair
