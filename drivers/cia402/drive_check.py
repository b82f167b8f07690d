"""``morca drive``: check one CiA 402 drive on the bench, with the pilot's own code path,
before the pilot drives it (``docs/drives.md``).

It reads what the pilot checks (device type 0x1000, identity 0x1018, supported modes
0x6502, the factor group 0x608F / 0x6091), runs the pilot's whole SDO set-up of the drive
(``Cia402Drive.configure_device``: PDO mapping, mode, profile, quick stop, heartbeats),
starts it (NMT START) and produces SYNCs with the pilot's heartbeat for ``--cycles``
cycles, printing the state, position and velocity it answers. With ``--velocity`` (a
wheel) or ``--angle`` (a steering drive) it also switches the power on through the 402
steps and commands that target; at the end it powers the drive off (READY TO SWITCH ON)
and sends NMT STOP. Every SDO abort or timeout is one line naming the object.

    morca drive --can socketcan:can0 --node 1 --kind wheel
    morca drive --can socketcan:can0 --node 7 --kind steer --eds my_steer.eds --angle 0.2
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path

import can
import canopen

from drivers.bus_config import BusConfig, BusConfigError, add_can_argument, open_bus
from drivers.cia402 import objects as co
from drivers.cia402.config import DrivesConfig, default_steer_spec, default_wheel_spec
from drivers.cia402.drive import Cia402Drive, Cia402Steer, Cia402Wheel
from drivers.cia402.frames import describe
from drivers.cia402.sdo_access import DriveConfigError
from drivers.lifecycle import LifecycleState
from drivers.sync import CIA301_SYNC

CYCLE_S = 0.02


def check(
    bus: can.BusABC,
    *,
    node_id: int,
    kind: str,
    eds: Path | None,
    cycles: int,
    target: float | None,
    out: Callable[[str], None],
) -> int:
    """The check of the module docstring; 0 when the drive passed, 1 when not."""
    spec = default_wheel_spec() if kind == "wheel" else default_steer_spec()
    if eds is not None:
        spec = dataclasses.replace(spec, eds=eds)
    config = DrivesConfig.default()
    network = canopen.Network(bus)
    cls: type[Cia402Drive] = Cia402Wheel if kind == "wheel" else Cia402Steer
    drive = cls(
        f"node {node_id}",
        node_id=node_id,
        spec=spec,
        config=config,
        object_dictionary=canopen.import_od(str(spec.eds), node_id),
        network=network,
    )
    drive.emit = lambda _spec, _node, message: out(f"  event: {message}")
    network.connect()  # the library's notifier thread hands the SDO answers over
    try:
        try:
            device_type = drive.sdo.read(co.DEVICE_TYPE)
            out(f"device type 0x{device_type:08X} (profile {device_type & 0xFFFF})")
            identity = [drive.sdo.read(co.IDENTITY, i) for i in (1, 2, 3)]
            out(
                f"identity: vendor 0x{identity[0]:08X} product 0x{identity[1]:08X} "
                f"revision 0x{identity[2]:08X}"
            )
            started = time.monotonic()
            drive.configure_device()
            out(
                f"configured in {(time.monotonic() - started) * 1000:.0f} ms: mode "
                f"{spec.mode.name.lower()}, TPDOs {[hex(i) for i in drive.tpdo_ids]}, RPDO "
                f"0x{drive.rpdo_id:03X}"
            )
        except DriveConfigError as exc:
            out(f"FAILED: {exc}")
            return 1
        listener = _Answers(drive, out)
        assert network.notifier is not None
        network.notifier.add_listener(listener)
        drive.configure()
        drive.remote.nmt.send_command(0x01)
        if target is not None:
            drive.activate()
        for k in range(cycles):
            network.send_message(0x700 + config.pilot_node_id, bytes([0x05]))
            network.sync.transmit(CIA301_SYNC.wire(k))
            time.sleep(CYCLE_S / 2)
            drive.begin_cycle(k)
            listener.apply()
            if target is None:
                msg = drive.idle_command()
            elif isinstance(drive, Cia402Wheel):
                msg = drive.velocity_command(target)
            else:
                assert isinstance(drive, Cia402Steer)
                msg = drive.angle_command(target)
            network.send_message(msg.arbitration_id, bytes(msg.data))
            if k % 10 == 0 or k == cycles - 1:
                out(
                    f"cycle {k:4d}: {drive.state402.value:22} position {drive.position_rad:+.4f} "
                    f"rad, velocity {drive.velocity_rad_s:+.4f} rad/s"
                    + (f", fault: {drive.fault_text}" if drive.fault else "")
                )
            time.sleep(CYCLE_S / 2)
        if drive.state is LifecycleState.ACTIVE:
            drive.deactivate()
        msg = drive.idle_command()
        network.send_message(msg.arbitration_id, bytes(msg.data))
        drive.remote.nmt.send_command(0x02)
        return 1 if drive.fault else 0
    finally:
        network.disconnect()


class _Answers(can.Listener):
    """The drive's TPDOs, EMCY and heartbeat from the notifier thread, applied in ours."""

    def __init__(self, drive: Cia402Drive, out: Callable[[str], None]) -> None:
        self._drive = drive
        self._out = out
        self._pending: list[can.Message] = []

    def on_message_received(self, msg: can.Message) -> None:
        self._pending.append(msg)

    def apply(self) -> None:
        pending, self._pending = self._pending, []
        drive = self._drive
        for msg in pending:
            if msg.arbitration_id in drive.tpdo_ids:
                drive.on_tpdo(msg.arbitration_id, msg.data, msg.timestamp, cycle=0)
            elif msg.arbitration_id in (0x80 + drive.node_id, 0x700 + drive.node_id):
                self._out(f"  {describe(msg)}")


def configure(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """Check one CiA 402 drive on the bench with the pilot's set-up (docs/drives.md)."""
    add_can_argument(parser)
    parser.add_argument("--node", type=int, required=True, help="the drive's node id")
    parser.add_argument("--kind", choices=("wheel", "steer"), required=True)
    parser.add_argument("--eds", type=Path, help="the drive's EDS (default: Morca's)")
    parser.add_argument("--cycles", type=int, default=100, help="SYNC cycles (default 100)")
    target = parser.add_mutually_exclusive_group()
    target.add_argument("--velocity", type=float, help="wheel: power on, command this rad/s")
    target.add_argument("--angle", type=float, help="steering: power on, command this rad")

    def run(args: argparse.Namespace) -> int:
        try:
            bus = open_bus(BusConfig.parse(args.bus))
        except BusConfigError as exc:
            print(f"morca drive: {exc}", file=sys.stderr)
            return 2
        try:
            return check(
                bus,
                node_id=args.node,
                kind=args.kind,
                eds=args.eds,
                cycles=args.cycles,
                target=args.velocity if args.kind == "wheel" else args.angle,
                out=print,
            )
        finally:
            bus.shutdown()

    return run
