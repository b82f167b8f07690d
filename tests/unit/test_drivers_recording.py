"""Recording: the bus as the pilot sees it goes to a candump -L log (python-can's
``CanutilsLogWriter``) that ``cantools decode`` reads back.

The nodes are the fake of ``vcan_sim.harness.responder`` in a thread (a fake that honours
the DBC), on a real ``virtual`` bus.
"""

from __future__ import annotations

import re
import subprocess
import sys
import uuid
from pathlib import Path

import dbc
from drivers.bus_config import BusConfig
from drivers.recording import open_recording
from drivers.rover_bus import RoverBus
from pilot.types import Setpoints
from tests.support.bus_pairs import thread_bus_pair
from vcan_sim.harness.responder import ResponderSpec

CANTOOLS = Path(sys.executable).with_name("cantools")


def test_a_recorded_run_decodes_with_cantools(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    with thread_bus_pair(BusConfig("virtual", f"rec-{uuid.uuid4().hex[:8]}")) as pair:
        pair.nodes.start(ResponderSpec())
        rover = RoverBus(pair.pilot)
        recording = open_recording(log)
        rover.add_listener(recording)
        try:
            rover.configure()
            rover.start_nodes()
            rover.activate()
            drive = Setpoints((1.0,) * 6, (0.1, 0.1), drive_enabled=True)
            for _ in range(3):
                k = rover.send_sync()
                rover.collect(k, timeout_s=2.0)
                rover.send_setpoints(drive)
        finally:
            recording.stop()
    lines = log.read_text().splitlines()
    stats = rover.statistics()
    assert len(lines) == stats.rx_frames + stats.tx_frames
    assert all(
        re.fullmatch(r"\(\d+\.\d{6}\) \S+ [0-9A-F]{3}#[0-9A-F]* [RT]", line) for line in lines
    )

    with log.open() as stdin:
        result = subprocess.run(
            [str(CANTOOLS), "decode", str(dbc.rocky7_path())],
            stdin=stdin,
            capture_output=True,
            text=True,
            check=True,
            timeout=60,
        )
    decoded = re.findall(r"^\(\S+\) \S+ ([0-9A-F]{3})#\S* [RT] ::\n(\w+)\(", result.stdout, re.M)
    assert len(decoded) == len(lines)  # every frame decodes to a DBC message
    names = [name for _, name in decoded]
    assert names.count("SYNC") == 3
    assert names.count("WHEEL_CMD_LF") == 3
    assert names.count("WHEEL_STATUS_RR") == 3
    assert names.count("WHEEL_DIAG_LM") == 1  # SYNC 0 is a diagnostics cycle
    assert names.count("NMT") == 2  # START, ENABLE_DRIVES
    assert "velocity_target: 1.0 rad/s" in result.stdout
    assert "mode: VELOCITY" in result.stdout
