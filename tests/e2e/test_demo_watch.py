"""Watching a demo from outside: it prints the zenoh endpoint its pilot listens on
(``--zenoh-listen``), where ``morca telemetry -e`` hears the run; ``--record-bus FILE``
writes the run's CAN traffic through python-can's own ``can.Logger`` (a candump ``.log``
that ``cantools decode`` and python-can read back)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import can
import pytest

from drivers.codec import Codec, Frame
from gateway.cli import main
from vcan_sim.harness.rig import free_zenoh_endpoint

MORCA = Path(sys.executable).with_name("morca")


def test_the_demo_prints_its_zenoh_endpoint_and_morca_telemetry_watches_there(
    tmp_path: Path,
) -> None:
    endpoint = free_zenoh_endpoint()
    args = ["--scenario", "fig11", "--no-mcap", "--zenoh-listen", endpoint]
    demo = subprocess.Popen(
        [str(MORCA), "demo", *args, "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert demo.stderr is not None
        first = demo.stderr.readline()
        assert (
            first == f"morca demo: zenoh on {endpoint}; watch with: morca telemetry -e {endpoint}\n"
        )
        watched = subprocess.run(
            [str(MORCA), "telemetry", "-e", endpoint, "--count", "12"],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert watched.returncode == 0, watched.stderr
        lines = watched.stdout.splitlines()
        assert len(lines) == 12
        topics = {line.split(" ", 1)[0] for line in lines}
        assert "telemetry/pose" in topics
        pose = next(
            json.loads(line.split(" ", 1)[1]) for line in lines if line.startswith("telemetry/pose")
        )
        assert {"x_m", "y_m", "cycle"} <= set(pose)
        demo.stderr.read()  # the progress lines, to the end
        assert demo.wait(timeout=240) == 0
    finally:
        demo.kill()
        demo.wait()
        for stream in (demo.stdout, demo.stderr):
            if stream is not None:
                stream.close()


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
