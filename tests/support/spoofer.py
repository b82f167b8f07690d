"""A malicious node on the rover's CAN: after each pilot WHEEL_CMD it sends the same id
with a valid CRC, the next counter and its own velocity (issue 18's spoof)."""

from __future__ import annotations

import threading
import time

import can

from drivers.codec import Codec, Frame

WHEEL_CMDS = tuple(f"WHEEL_CMD_{w}" for w in ("LF", "LM", "LR", "RF", "RM", "RR"))


class WheelSpoofer:
    """Answers every pilot WHEEL_CMD with a forged one while ``active`` is set.

    ``first_wall_s`` is the bus time of the first forged frame; ``sent`` how many went out.
    Frames it hears back (``udp_multicast``) are told apart by their velocity.
    """

    def __init__(self, bus: can.BusABC, *, velocity_rad_s: float = -8.0) -> None:
        self.bus = bus
        self.velocity_rad_s = velocity_rad_s
        self.codec = Codec.load()
        self.active = threading.Event()
        self.sent = 0
        self.first_wall_s: float | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="wheel-spoofer")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is None or not self.active.is_set():
                continue
            frame = self.codec.decode(msg)
            if not isinstance(frame, Frame) or frame.name not in WHEEL_CMDS:
                continue
            if abs(float(frame.signals["velocity_target"]) - self.velocity_rad_s) < 1e-6:
                continue  # our own, heard back
            forged = self.codec.encode(
                frame.name,
                {"mode": frame.signals["mode"], "velocity_target": self.velocity_rad_s},
                sequence=frame.sequence + 1,
            )
            forged.timestamp = time.time()
            try:
                self.bus.send(forged)
            except can.CanError:
                continue
            if self.first_wall_s is None:
                self.first_wall_s = forged.timestamp
            self.sent += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
