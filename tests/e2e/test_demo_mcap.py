"""``morca demo`` records its run as ``run.mcap`` and serves it live with ``--foxglove``.

A real ``morca demo`` process flies fig11; its ``run.mcap`` is read with the official
reader (CRCs checked, every message decoded): the file's metadata, every channel of the
view, messages in time order, and as many as the pilot published — telemetry every 5th
cycle from the first to the last with none missing, each event of the service's journal,
each stereo frame the plant rendered. Served live to a client that never reads, the run
flies exactly as without it (the same ``trajectory.csv``, byte for byte: lockstep).
"""

from __future__ import annotations

import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from gateway.viz.channels import PROBLEMS_TOPIC, VIEW_TOPICS
from tests.support import viz_samples as samples
from tests.support.demo_runs import Run, fig11_run, read_report
from tests.support.foxglove_client import FoxgloveClient, served_url

pytestmark = pytest.mark.sim

_JOURNAL = re.compile(r" (?:INFO|WARNING|ERROR|CRITICAL) gateway\.[\w.]+: ([\w.]+): ")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Run:
    return fig11_run(tmp_path_factory, "fig11-mcap")


def test_the_demo_records_its_run_with_what_the_pilot_published(recorded: Run) -> None:
    done, out = recorded
    assert done.returncode == 0, done.stderr + done.stdout
    report = read_report(out)
    messages = samples.read_all(out / "run.mcap")
    counts = Counter(c.topic for c, _m, _d in messages)
    assert set(counts) >= set(VIEW_TOPICS) - {PROBLEMS_TOPIC}
    assert {"/can/SYNC", "/can/WHEEL_STATUS_LF", "/can/STEER_CMD_RF", "/can/IMU_RATE"} <= set(
        counts
    )
    assert counts["/can/rejected"] == 0
    assert counts[PROBLEMS_TOPIC] == 0

    cycles = [d["cycle"] for c, _m, d in messages if c.topic == "/telemetry/pose"]
    assert cycles == list(range(0, report["link"]["cycles"], 5))
    for topic in ("/telemetry/wheels", "/telemetry/imu", "/telemetry/state", "/pose/estimate"):
        assert counts[topic] == len(cycles), topic
    assert counts["/camera/left/image"] == report["stereo_frames"]
    journal = Counter(_JOURNAL.findall((out / "demo.log").read_text()))
    logged = Counter(d.name for c, _m, d in messages if c.topic == "/events")
    assert logged == journal
    assert counts["/can/SYNC"] >= report["link"]["cycles"]

    last: dict[str, int] = {}
    for c, m, _d in messages:
        assert m.log_time >= last.get(c.topic, 0)
        last[c.topic] = m.log_time
    end_ns = max(last.values())
    assert end_ns == pytest.approx(report["sim_s"] * 1e9, rel=0.05)  # sim time, not wall

    with (out / "run.mcap").open("rb") as stream:
        from mcap.reader import make_reader  # noqa: PLC0415

        meta = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}["morca"]
    assert meta["scenario"] == "fig11"
    assert meta["seed"] == "11"
    assert meta["speed_m_s"] == "0.1"
    assert meta["time_base"] == "sim"
    assert meta["morca_version"]


def test_a_stalled_live_client_changes_nothing_in_the_run(recorded: Run, tmp_path: Path) -> None:
    _, alone = recorded
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gateway.cli",
            "demo",
            "--scenario",
            "fig11",
            "--no-mcap",
            "--foxglove",
            "0",
            "--out",
            str(tmp_path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    stalled: FoxgloveClient | None = None
    reader: FoxgloveClient | None = None
    try:
        assert proc.stderr is not None
        url = served_url(proc.stderr, "morca demo")
        stalled = FoxgloveClient(url, max_queue=1)
        reader = FoxgloveClient(url)
        for client in (stalled, reader):
            topics = client.handshake()
            client.subscribe(list(topics.values()))
        poses = 0
        try:
            while True:
                message = reader.receive(timeout_s=60.0)
                poses += message.topic == "/telemetry/pose"
        except Exception:  # the demo ended: the server closed the connection
            pass
        assert proc.wait(timeout=120) == 0
    finally:
        for connection in (stalled, reader):
            if connection is not None:
                connection.close()
        proc.kill()
        proc.wait()
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()
    assert poses > 0
    assert not (tmp_path / "run.mcap").exists()
    assert (tmp_path / "trajectory.csv").read_bytes() == (alone / "trajectory.csv").read_bytes()
    ours, theirs = read_report(tmp_path), read_report(alone)
    for key in ("goal_reached", "distance_m", "sim_s", "estimator_error_m", "events"):
        assert ours[key] == theirs[key], key
