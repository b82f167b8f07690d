"""The closed loop over a real kernel ``vcan0`` the socketcan HIL tests fly: the fig11
plant on a thread and ``PilotService`` on ``vcan0``, both on socketcan sockets, lockstep,
no stereo, no zenoh, no signing; and the kernel's own frame counter."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Literal

from tests.support.socketcan_vcan0 import CHANNEL
from vcan_sim.harness.in_process import InProcessRig, InProcessSettings
from vcan_sim.scenarios.reader import load_scenario

GOAL_XY_M = (1.0, 1.0)
DRIVE_S = 8.0
"""Sim seconds of driving after arming: at the paper's 0.1 m/s, a good part of the 1.41 m."""
GUEST_TIMEOUT_S = 600.0
"""Wall-clock limit of a test: generous, for software emulation on a loaded machine."""
KERNEL_COUNTER = Path(f"/sys/class/net/{CHANNEL}/statistics/tx_packets")


def kernel_tx_packets() -> int:
    """Frames the kernel's ``vcan0`` has carried (its own counter; every socket's sends)."""
    return int(KERNEL_COUNTER.read_text())


@contextmanager
def closed_loop(
    *, drives: Literal["rocky7", "cia402"] = "rocky7", overrides: Sequence[str] = ()
) -> Iterator[InProcessRig]:
    """The rig of the module docstring on the drive protocol ``drives``, the service with
    ``overrides`` (``--set`` lines) after the rig's own."""
    settings = InProcessSettings(
        scenario=load_scenario("fig11"),
        can=f"socketcan:{CHANNEL}",
        zenoh=False,
        stereo=False,
        signing=False,
        drives=drives,
        pilot_overrides=tuple(overrides),
    )
    with InProcessRig(settings) as rig:
        yield rig
