"""Bus statistics: frames per id, rejections by reason, and bus load (observed, nominal).

Bus load counts the bits a classic CAN data frame takes on the wire with worst-case bit
stuffing (Davis et al., "Controller Area Network (CAN) schedulability analysis", 2007):
``47 + 8n + floor((34 + 8n - 1) / 4)`` bits for an 11-bit id and ``n`` data bytes,
including the 3-bit interframe space (135 bits for 8 bytes, 65 for 1).

The nominal load follows the DBC attributes: frames sent on SYNC (``GenMsgSendType``
OnSync) and the SYNC itself scale with the cycle rate (one per ``GenMsgCycleTime`` /
SYNC period, so WHEEL_DIAG with 200 ms against SYNC's 20 ms answers every 10th SYNC);
other cyclic frames (heartbeats, 200 ms) keep their own rate; event frames count zero.

>>> frame_bits_worst_case(8), frame_bits_worst_case(1)
(135, 65)
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Iterable
from dataclasses import dataclass

import can

from drivers.codec import MessageInfo, Rejection, RejectReason

SYNC_MESSAGE = "SYNC"
ON_SYNC = "OnSync"
CYCLIC = "Cyclic"


def frame_bits_worst_case(data_bytes: int, *, extended_id: bool = False) -> int:
    """Wire bits of a classic data frame with worst-case stuffing, incl. interframe space."""
    stuffable = (54 if extended_id else 34) + 8 * data_bytes
    return stuffable + 13 + (stuffable - 1) // 4


def fd_frame_bits_worst_case(data_bytes: int, *, data_rate_ratio: float = 1.0) -> float:
    """Wire bits of a CAN FD data frame (11-bit id) with worst-case dynamic stuffing, in
    nominal bit times: the data phase (ESI to CRC) counts ``1 / data_rate_ratio`` each
    (1: no bit-rate switch). The dynamic stuff bits (one in four) are shared between the
    phases in proportion; the fixed stuff bits of the stuff count and CRC are one in four;
    the CRC is 17 bits up to 16 bytes, 21 above (ISO 11898-1:2015).

    >>> fd_frame_bits_worst_case(20), fd_frame_bits_worst_case(20, data_rate_ratio=2.0)
    (272.0, 153.1)
    """
    stuffable_arbitration = 1 + 11 + 1 + 1 + 1 + 1 + 1  # SOF, id, RRS, IDE, FDF, res, BRS
    stuffable_data = 1 + 4 + 8 * data_bytes  # ESI, DLC, data
    stuff = (stuffable_arbitration + stuffable_data - 1) // 4
    crc_bits = 17 if data_bytes <= 16 else 21
    fixed_stuff = (4 + crc_bits + 3) // 4
    data_phase = stuffable_data + stuff * stuffable_data / (stuffable_arbitration + stuffable_data)
    data_phase += 4 + crc_bits + fixed_stuff
    arbitration = (
        stuffable_arbitration
        + stuff
        - stuff * stuffable_data / (stuffable_arbitration + stuffable_data)
    )
    tail = 1 + 1 + 1 + 7 + 3  # CRC delimiter, ACK, ACK delimiter, EOF, IFS
    return round(arbitration + data_phase / data_rate_ratio + tail, 1)


def nominal_frame_rates(
    messages: Iterable[MessageInfo], *, cycle_rate_hz: float
) -> dict[str, float]:
    """Frames per second of each message at SYNC rate ``cycle_rate_hz`` (DBC attributes)."""
    messages = list(messages)
    sync = next((m for m in messages if m.name == SYNC_MESSAGE), None)
    if sync is None or sync.cycle_time_ms <= 0:
        raise ValueError("the DBC needs a SYNC message with a GenMsgCycleTime")
    rates: dict[str, float] = {}
    for message in messages:
        if message.cycle_time_ms <= 0:
            rates[message.name] = 0.0
        elif message is sync or message.send_type == ON_SYNC:
            rates[message.name] = cycle_rate_hz * sync.cycle_time_ms / message.cycle_time_ms
        elif message.send_type == CYCLIC:
            rates[message.name] = 1000.0 / message.cycle_time_ms
        else:
            rates[message.name] = 0.0
    return rates


def nominal_load(
    messages: Iterable[MessageInfo],
    *,
    cycle_rate_hz: float,
    bitrate_bit_s: int = 1_000_000,
) -> float:
    """Nominal bus load (fraction of ``bitrate_bit_s``) at SYNC rate ``cycle_rate_hz``."""
    messages = list(messages)
    rates = nominal_frame_rates(messages, cycle_rate_hz=cycle_rate_hz)
    bits_s = sum(rates[m.name] * frame_bits_worst_case(m.length) for m in messages)
    return bits_s / bitrate_bit_s


@dataclass(frozen=True, slots=True)
class StatsSnapshot:
    """A copy of the counters, for telemetry and reports (ids as ints)."""

    rx_frames: int
    tx_frames: int
    accepted: int
    ignored: int
    rejected: int
    rx_by_id: dict[int, int]
    tx_by_id: dict[int, int]
    rejected_by_reason: dict[str, int]
    load: float


class BusStats:
    """Counters of one bus, fed by the receive path and by every send.

    ``ignored`` counts good frames not meant for this side (on ``udp_multicast`` a bus
    hears its own frames; the pilot ignores commands and SYNCs it receives).
    The observed load uses the frames seen (rx and tx) in the last ``window_s``.
    """

    def __init__(self, *, bitrate_bit_s: int = 1_000_000, window_s: float = 1.0) -> None:
        if window_s <= 0:
            raise ValueError("window_s must be > 0")
        self.bitrate_bit_s = bitrate_bit_s
        self.window_s = window_s
        self.rx_by_id: Counter[int] = Counter()
        self.tx_by_id: Counter[int] = Counter()
        self.rejected_by_reason: Counter[RejectReason] = Counter()
        self.rejected_by_id: Counter[int] = Counter()
        self.accepted = 0
        self.ignored = 0
        self._window: deque[list[float]] = deque()
        """``[time_s, bits]`` per distinct frame time (a lockstep cycle's frames share one)."""
        self._window_bits = 0

    def _observe(self, msg: can.Message, now_s: float) -> None:
        bits = (
            round(fd_frame_bits_worst_case(len(msg.data)))
            if msg.is_fd
            else frame_bits_worst_case(len(msg.data), extended_id=msg.is_extended_id)
        )
        self._window_bits += bits
        window = self._window
        if window and window[-1][0] == now_s:
            window[-1][1] += bits  # nothing new can have expired since that frame
            return
        window.append([now_s, bits])
        self._expire(now_s)

    def _expire(self, now_s: float) -> None:
        horizon = now_s - self.window_s
        window = self._window
        while window and window[0][0] < horizon:
            self._window_bits -= int(window.popleft()[1])

    def record_rx(self, msg: can.Message, *, now_s: float) -> None:
        """A frame was received (before it is decoded)."""
        self.rx_by_id[msg.arbitration_id] += 1
        self._observe(msg, now_s)

    def record_tx(self, msg: can.Message, *, now_s: float) -> None:
        """A frame was sent."""
        self.tx_by_id[msg.arbitration_id] += 1
        self._observe(msg, now_s)

    def record_rejection(self, rejection: Rejection) -> None:
        self.rejected_by_reason[rejection.reason] += 1
        self.rejected_by_id[rejection.frame_id] += 1

    def record_accepted(self) -> None:
        self.accepted += 1

    def record_ignored(self) -> None:
        self.ignored += 1

    @property
    def rejected(self) -> int:
        return sum(self.rejected_by_reason.values())

    def load(self, *, now_s: float) -> float:
        """Observed bus load (fraction of the bit rate) over the window ending at ``now_s``."""
        self._expire(now_s)
        return self._window_bits / (self.window_s * self.bitrate_bit_s)

    def snapshot(self, *, now_s: float) -> StatsSnapshot:
        return StatsSnapshot(
            rx_frames=sum(self.rx_by_id.values()),
            tx_frames=sum(self.tx_by_id.values()),
            accepted=self.accepted,
            ignored=self.ignored,
            rejected=self.rejected,
            rx_by_id=dict(self.rx_by_id),
            tx_by_id=dict(self.tx_by_id),
            rejected_by_reason={r.value: n for r, n in self.rejected_by_reason.items()},
            load=self.load(now_s=now_s),
        )
