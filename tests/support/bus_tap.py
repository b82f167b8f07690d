"""A tap on a CAN bus: every frame decoded by the DBC codec, with its receive time, on a
thread of its own."""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import can

from drivers.codec import Codec, Frame, Rejection


@dataclass(frozen=True, slots=True)
class Heard:
    """A frame the tap decoded, with its receive time (s, the bus's clock)."""

    time_s: float
    frame: Frame


class BusTap:
    """Every frame on the run's CAN, decoded by the DBC codec, on a thread of its own."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.codec = Codec.load()
        self.heard: list[Heard] = []
        self.rejected: list[Rejection] = []
        """Frames the codec refused (a bad CRC, an unknown id, a repeated counter)."""
        self.raw: list[can.Message] = []
        """Every frame, decoded or not (the CANopen frames of CiA 402 drives)."""
        self.changed = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bus-tap")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None:
                continue
            result = self.codec.decode(msg)
            with self.changed:
                self.raw.append(msg)
                if isinstance(result, Frame):
                    self.heard.append(Heard(msg.timestamp, result))
                else:
                    self.rejected.append(result)
                self.changed.notify_all()

    def wait_for(self, condition: Callable[[], bool], *, timeout_s: float) -> bool:
        with self.changed:
            return self.changed.wait_for(condition, timeout=timeout_s)

    def frames(self, *, last: int | None = None) -> list[Frame]:
        """The frames heard so far (the ``last`` ones only), in order."""
        with self.changed:
            heard = self.heard if last is None else self.heard[-last:]
            return [h.frame for h in heard]

    def named(self, prefix: str, *, after_s: float = -math.inf) -> list[Heard]:
        return [
            h for h in list(self.heard) if h.frame.name.startswith(prefix) and h.time_s > after_s
        ]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.bus.shutdown()
