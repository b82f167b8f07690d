"""Smoke test of the real kernel SocketCAN stack: python-can ``socketcan`` on ``vcan0``.

These run only where a real ``vcan0`` exists (``scripts/vcan-vm`` provides one); they
check the kernel path the drivers rely on, before any driver is involved: frames cross
between two sockets, the sender does not hear itself, kernel filters select by id, and
``send_periodic`` goes through the kernel's broadcast manager.
"""

from __future__ import annotations

from collections.abc import Iterator

import can
import pytest
from can.interfaces.socketcan.socketcan import CyclicSendTask

from tests.support.socketcan_vcan0 import require, socketcan_bus, vcan0_problem

pytestmark = pytest.mark.socketcan

RECV_TIMEOUT_S = 5.0


@pytest.fixture
def two_buses() -> Iterator[tuple[can.BusABC, can.BusABC]]:
    require(vcan0_problem())
    with socketcan_bus() as a, socketcan_bus() as b:
        yield a, b


def _recv(bus: can.BusABC) -> can.Message:
    message = bus.recv(timeout=RECV_TIMEOUT_S)
    assert message is not None, f"nothing received within {RECV_TIMEOUT_S} s"
    return message


def test_a_frame_crosses_vcan0_and_the_sender_does_not_hear_itself(
    two_buses: tuple[can.BusABC, can.BusABC],
) -> None:
    a, b = two_buses
    a.send(
        can.Message(
            arbitration_id=0x123, data=bytes([1, 2, 3, 4, 5, 6, 7, 8]), is_extended_id=False
        )
    )
    got = _recv(b)
    assert (got.arbitration_id, bytes(got.data), got.dlc) == (0x123, bytes(range(1, 9)), 8)
    assert not got.is_extended_id
    assert got.channel == "vcan0"
    # Had `a` heard its own frame (receive_own_messages defaults to False), it would be
    # first in its queue, ahead of the answer.
    b.send(can.Message(arbitration_id=0x321, data=b"\x55", is_extended_id=False))
    assert _recv(a).arbitration_id == 0x321


def test_kernel_filters_select_frames_by_id() -> None:
    require(vcan0_problem())
    only_0x200 = [{"can_id": 0x200, "can_mask": 0x7FF, "extended": False}]
    with socketcan_bus() as sender, socketcan_bus(can_filters=only_0x200) as filtered:
        for frame_id in (0x123, 0x201, 0x200):
            sender.send(can.Message(arbitration_id=frame_id, data=b"\x01", is_extended_id=False))
        # vcan delivers in order: the first frame through the filter must be 0x200.
        assert _recv(filtered).arbitration_id == 0x200


def test_send_periodic_uses_the_kernel_broadcast_manager(
    two_buses: tuple[can.BusABC, can.BusABC],
) -> None:
    a, b = two_buses
    sync = can.Message(arbitration_id=0x080, data=b"\x07", is_extended_id=False)
    task = a.send_periodic(sync, period=0.01)
    try:
        assert isinstance(task, CyclicSendTask)  # the BCM task, not python-can's thread
        received = [_recv(b) for _ in range(3)]
    finally:
        task.stop()
    assert all((m.arbitration_id, bytes(m.data)) == (0x080, b"\x07") for m in received)
    assert received[0].timestamp < received[1].timestamp < received[2].timestamp
