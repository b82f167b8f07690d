"""The ``canopen`` network an emulated CiA 402 drive lives on inside the plant.

Each emulated drive has a ``canopen.Network`` of its own holding its ``LocalNode`` (the
library's SDO server, PDO maps, NMT slave and EMCY producer on the drive's object
dictionary). The plant hands it every frame (``notify``); what the library sends goes into
the drive's outbox (``send_message``, the library's documented hook for a custom
backend), so the plant puts it on the bus in id order through its fault plan; periodic
sends (the heartbeat producer) run on the plant's sim time (``run_periodic``), never on a
timer thread, so lockstep stays deterministic.
"""

from __future__ import annotations

import can
import canopen


class SimTimeTask:
    """A periodic send the library asked for, paced by sim time."""

    def __init__(self, network: OutboxNetwork, msg: can.Message, period_s: float) -> None:
        self._network = network
        self.msg = msg
        self.period_s = period_s
        self.next_s: float | None = None

    def stop(self) -> None:
        self._network.stop_task(self)

    def update(self, data: bytes) -> None:
        self.msg = can.Message(
            arbitration_id=self.msg.arbitration_id, data=bytes(data), is_extended_id=False
        )


class OutboxNetwork(canopen.Network):
    """A ``canopen.Network`` with no bus: sends go to ``outbox``, periodic ones to sim time."""

    def __init__(self) -> None:
        super().__init__()
        self.outbox: list[can.Message] = []
        self._tasks: list[SimTimeTask] = []
        self.now_s = 0.0

    def send_message(self, can_id: int, data: bytes, remote: bool = False) -> None:
        self.outbox.append(
            can.Message(
                arbitration_id=can_id,
                data=bytes(data),
                is_extended_id=False,
                is_remote_frame=remote,
                timestamp=self.now_s,
            )
        )

    def send_periodic(  # type: ignore[override]
        self, can_id: int, data: bytes, period: float, remote: bool = False
    ) -> SimTimeTask:
        task = SimTimeTask(
            self, can.Message(arbitration_id=can_id, data=bytes(data), is_extended_id=False), period
        )
        task.next_s = self.now_s + period
        self._tasks.append(task)
        return task

    def stop_task(self, task: SimTimeTask) -> None:
        if task in self._tasks:
            self._tasks.remove(task)

    def run_periodic(self, now_s: float) -> None:
        """Send every periodic frame due by ``now_s`` (once each; late ones not repeated)."""
        self.now_s = now_s
        for task in list(self._tasks):
            if task.next_s is None or now_s + 1e-9 < task.next_s:
                continue
            while task.next_s <= now_s + 1e-9:
                task.next_s += task.period_s
            self.send_message(task.msg.arbitration_id, bytes(task.msg.data))

    def take_outbox(self) -> list[can.Message]:
        out, self.outbox = self.outbox, []
        return out
