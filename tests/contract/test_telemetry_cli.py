"""``morca telemetry`` as a separate process records what a pilot publishes over zenoh,
malformed payloads included (recorded with the error, never dropped)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from gateway.config import ZenohSection
from gateway.telemetry_cli import parse_payload, render
from gateway.zenoh_link import ZenohLink
from vcan_sim.harness.rig import free_tcp_port


def test_records_every_topic_and_keeps_malformed_payloads(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    record = tmp_path / "telemetry.jsonl"
    with ZenohLink.open(ZenohSection(listen=(endpoint,)), "rocky7") as pilot:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "gateway.cli",
                "telemetry",
                "--connect",
                endpoint,
                "--record",
                str(record),
                "--count",
                "40",
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            deadline = time.monotonic() + 30.0
            while proc.poll() is None and time.monotonic() < deadline:
                pilot.publish_json("telemetry/pose", {"x_m": 1.0, "y_m": 2.0, "heading_rad": 0.1})
                pilot.publish_json("telemetry/elevation", {"occupancy": {"CF": True}})
                pilot.publish_json(
                    "events",
                    {"kind": "obstacle", "severity_name": "WARNING", "message": "obstacle CF"},
                )
                pilot.publish_bytes("telemetry/state", b"\xff not json")
                time.sleep(0.02)  # pacing the publisher, not synchronising: exit is awaited
            assert proc.wait(timeout=10) == 0, proc.stderr.read() if proc.stderr else ""
        finally:
            proc.kill()
            proc.wait()
    lines = [json.loads(line) for line in record.read_text().splitlines()]
    assert len(lines) == 40
    keys = {line["key"] for line in lines}
    assert keys == {
        "rover/rocky7/telemetry/pose",
        "rover/rocky7/telemetry/elevation",
        "rover/rocky7/events",
        "rover/rocky7/telemetry/state",
    }
    bad = [line["message"] for line in lines if line["key"].endswith("state")]
    assert all(m["error"].startswith("not JSON") for m in bad)


def test_render_shows_pose_grid_and_events() -> None:
    view = render(
        {
            "pose": {"x_m": 1.25, "y_m": -0.5, "heading_rad": 0.0},
            "state": {"mode": "AUTO", "armed": True},
            "elevation": {"occupancy": {"CF": True, "MR": False}},
        },
        [{"severity_name": "WARNING", "message": "obstacle CF"}],
    )
    assert "x    1.250 m" in view
    assert "CF:#" in view
    assert "MR:." in view
    assert "FL:?" in view
    assert "[WARNING] obstacle CF" in view
    assert view.index("FL:") < view.index("ML:") < view.index("CL:")


def test_parse_payload_rejects_non_objects() -> None:
    assert parse_payload(b"[1, 2]")["error"] == "not a JSON object"
    assert parse_payload(b'{"a": 1}') == {"a": 1}


def test_reaching_nobody_is_one_line_and_exit_1(tmp_path: Path) -> None:
    """Nothing listens at the endpoint: it says so within its timeout, instead of
    reporting 0 messages as a success."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    done = subprocess.run(
        [sys.executable, "-m", "gateway.cli", "telemetry", "-e", endpoint, "--reach-timeout", "1"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        cwd=tmp_path,
    )
    assert done.returncode == 1
    assert done.stderr == (
        f"morca telemetry: reached no zenoh router or peer at {endpoint} within 1 s "
        "(is the pilot running, and listening there?)\n"
    )
