"""Watching a demo from outside: ``--record-bus FILE`` writes the run's CAN traffic
through python-can's own ``can.Logger`` (a candump ``.log`` that ``cantools decode`` and
python-can read back)."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from drivers.codec import Codec, Frame
from gateway.cli import main


def test_record_bus_writes_a_candump_log_of_the_run(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    args = ["--scenario", "fig11", "--time-limit-s", "2", "--no-mcap", "--record-bus", str(log)]
    assert main(["demo", *args, "--out", str(tmp_path / "out")]) == 1  # time limit: exit 1
    codec = Codec.load()
    frames = [codec.decode(m) for m in can.LogReader(str(log))]
    names = [f.name for f in frames if isinstance(f, Frame)]
    assert len(names) == len(frames)  # every frame recorded whole: none rejected
    # 2 s of sim time at 50 Hz: SYNCs, every node's answers, the pilot's commands.
    assert names.count("SYNC") >= 100
    assert {"WHEEL_STATUS_LF", "WHEEL_CMD_LF", "STEER_CMD_RF", "IMU_RATE"} <= set(names)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("run.pcap", "unknown suffix '.pcap'; one of .log, .asc, .blf, .csv, .trc"),
        ("missing/run.log", "no directory"),
    ],
)
def test_record_bus_to_a_file_it_cannot_write_is_one_line_and_exit_2(
    name: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / name
    args = ["--scenario", "fig11", "--record-bus", str(path), "--out", str(tmp_path / "o")]
    assert main(["demo", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"morca demo: --record-bus {path}: ")
    assert message in err
    assert err.count("\n") == 1
    assert not path.exists()
