"""``morca bus``: watch a CAN bus through the Rocky 7 DBC.

Prints one line per frame (decoded signals, or the rejection and its reason), optionally
records the bus to a candump log (``--record FILE``), and ends with the statistics
(frames per id, rejections by reason, observed load). It only listens: it sends nothing.

    morca bus --can socketcan:can0 --record run.log
    morca bus --can udp_multicast:239.74.163.2 --count 100 --quiet
    morca bus --can socketcan:can0 --drives cia402     # CANopen drives + the DBC's IMU

Stops after ``--count`` frames, after ``--duration`` seconds, or on Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

import can

from drivers.bus_config import BusConfig, BusConfigError, add_can_argument, open_bus
from drivers.bus_stats import BusStats
from drivers.cia402.frames import describe as canopen
from drivers.codec import Codec, Frame, Rejection
from drivers.receive_path import ReceivePath
from drivers.recording import open_recording


def describe(result: Frame | Rejection | None, msg: can.Message) -> str:
    """One line for a received frame."""
    stamp = f"{msg.timestamp:.6f} 0x{msg.arbitration_id:03X}"
    if isinstance(result, Frame):
        node = f" {result.node}" if result.node else ""
        values = " ".join(f"{k}={v:g}" for k, v in result.signals.items())
        return f"{stamp} {result.name}{node} seq={result.sequence} {values}".rstrip()
    if isinstance(result, Rejection):
        name = f" {result.name}" if result.name else ""
        return f"{stamp} REJECTED {result.reason.value}{name}: {result.detail}"
    return f"{stamp} ignored"


def cia402_ids() -> frozenset[int]:
    """The ids of a CiA 402 rover that are not the IMU's DBC frames: NMT, SYNC and the
    predefined connection set of every node but the IMU's (node 9)."""
    ids = {0x000, 0x080}
    for node_id in range(1, 128):
        if node_id != 9:
            bases = (0x080, 0x180, 0x200, 0x280, 0x300, 0x380, 0x400, 0x480, 0x500)
            ids |= {base + node_id for base in (*bases, 0x580, 0x600, 0x700)}
    return frozenset(ids)


def summary(stats: BusStats, codec: Codec, *, now_s: float) -> list[str]:
    """The statistics as text lines."""
    snapshot = stats.snapshot(now_s=now_s)
    lines = [
        f"frames: {snapshot.rx_frames} received, {snapshot.accepted} accepted, "
        f"{snapshot.rejected} rejected; load {100 * snapshot.load:.2f} % (last "
        f"{stats.window_s:g} s)"
    ]
    for reason, count in sorted(snapshot.rejected_by_reason.items()):
        lines.append(f"  rejected {reason}: {count}")
    for frame_id, count in sorted(snapshot.rx_by_id.items()):
        info = codec.info_by_id(frame_id)
        lines.append(f"  0x{frame_id:03X} {info.name if info else '?'}: {count}")
    return lines


def monitor(
    bus: can.BusABC,
    *,
    codec: Codec,
    out: TextIO,
    count: int | None = None,
    duration_s: float | None = None,
    quiet: bool = False,
    record: Path | None = None,
    clock: Callable[[], float] = time.monotonic,
    canopen_ids: frozenset[int] = frozenset(),
) -> BusStats:
    """Watch ``bus`` until ``count`` frames or ``duration_s``; returns the statistics.

    Frames with an id in ``canopen_ids`` are described as CANopen frames
    (``drivers.cia402.frames``), the others through the DBC.
    """
    stats = BusStats()
    path = ReceivePath(codec, stats=stats)
    recording = open_recording(record) if record is not None else None
    deadline = None if duration_s is None else clock() + duration_s
    seen = 0
    try:
        while count is None or seen < count:
            wait = 0.5 if deadline is None else deadline - clock()
            if wait <= 0:
                break
            try:
                msg = bus.recv(timeout=min(wait, 0.5))
            except can.CanError as exc:
                print(f"receive error: {exc}", file=out)
                continue
            if msg is None:
                continue
            seen += 1
            if recording is not None:
                recording.on_message_received(msg)
            if msg.arbitration_id in canopen_ids and not msg.is_extended_id:
                stats.record_rx(msg, now_s=clock())
                stats.record_accepted()
                if not quiet:
                    stamp = f"{msg.timestamp:.6f} 0x{msg.arbitration_id:03X}"
                    print(f"{stamp} {canopen(msg)}", file=out)
                continue
            result = path.process(msg, now_s=clock())
            if not quiet:
                print(describe(result, msg), file=out)
    except KeyboardInterrupt:
        pass
    finally:
        if recording is not None:
            recording.stop()
    for line in summary(stats, codec, now_s=clock()):
        print(line, file=out)
    return stats


def configure(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """Watch a CAN bus: decoded frames, rejections, statistics, optional recording."""
    add_can_argument(parser)
    parser.add_argument("--count", type=int, help="stop after this many frames")
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--record", type=Path, help="also write a candump -L log here")
    parser.add_argument("--quiet", action="store_true", help="statistics only")
    parser.add_argument("--dbc", type=Path, help="DBC file (default: the packaged rocky7.dbc)")
    parser.add_argument(
        "--drives",
        choices=("rocky7", "cia402"),
        default="rocky7",
        help="cia402: the drives' frames are CANopen (NMT, SYNC, EMCY, SDO, heartbeat, "
        "PDO), the IMU's the DBC's (docs/drives.md)",
    )

    def run(args: argparse.Namespace) -> int:
        try:
            config = BusConfig.parse(args.bus)
            bus = open_bus(config)
        except BusConfigError as exc:
            print(f"morca bus: {exc}", file=sys.stderr)
            return 2
        try:
            monitor(
                bus,
                codec=Codec.load(args.dbc),
                out=sys.stdout,
                count=args.count,
                duration_s=args.duration,
                quiet=args.quiet,
                record=args.record,
                canopen_ids=cia402_ids() if args.drives == "cia402" else frozenset(),
            )
        finally:
            bus.shutdown()
        return 0

    return run
