"""The driver contract on python-can's ``virtual`` bus (one process, nodes in a thread)."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import pytest

from drivers.bus_config import BusConfig
from tests.support.bus_pairs import BusPair, thread_bus_pair
from tests.support.driver_contract import DriverContract


class TestDriverContractVirtual(DriverContract):
    @pytest.fixture
    def bus_pair(self) -> Iterator[BusPair]:
        # A fresh channel per test: virtual buses of one name share frames process-wide.
        with thread_bus_pair(BusConfig("virtual", f"contract-{uuid.uuid4().hex[:8]}")) as pair:
            yield pair
