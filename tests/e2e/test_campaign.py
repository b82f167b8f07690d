"""``morca campaign`` end to end: real ``morca demo`` runs on the local pool, resumed after
an interruption, and the same grid on a local Ray head (started and stopped here, in a
private network namespace, so that all its traffic is on loopback)."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

from tests.support.waiting import wait_until
from vcan_sim.demo.campaign import CampaignOptions, Cell, summarise
from vcan_sim.demo.campaign_command import parse_draw, parse_seeds, parse_speeds
from vcan_sim.harness.netns import PrivateNetns, netns_unavailable

pytestmark = pytest.mark.sim

GRID = ("--scenarios", "fig11", "--speeds", "0.1", "--time-limit-s", "6")
"""fig11 cut at 6 s of sim time: a few seconds a run, a verdict (time_limit) all the same."""
RUN_S = 240.0
RAY_PORT = 46479


def campaign_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "gateway.cli", "campaign", *args]


def campaign(*args: str, prefix: Sequence[str] = ()) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*prefix, *campaign_command(*args)],
        capture_output=True,
        text=True,
        timeout=RUN_S,
        check=False,
    )


def done_cells(out: Path) -> list[Path]:
    return sorted(out.glob("cells/*/cell.json"))


def table(out: Path) -> list[dict[str, str]]:
    with (out / "table.csv").open() as stream:
        return list(csv.DictReader(stream))


def test_an_interrupted_campaign_resumes_without_running_finished_cells(tmp_path: Path) -> None:
    out = tmp_path / "campaign"
    args = (*GRID, "--seeds", "11-13", "--jobs", "1", "--out", str(out))
    first = subprocess.Popen(
        campaign_command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        wait_until(lambda: len(done_cells(out)) >= 1, timeout_s=RUN_S, what="a finished cell")
        # SIGTERM takes Ctrl-C's path (KeyboardInterrupt). SIGINT itself would be ignored
        # when this test's parent ignores it (a background job of a non-interactive shell,
        # a pytest-xdist worker): a child inherits that, and Python keeps it ignored.
        first.send_signal(signal.SIGTERM)
        stdout, stderr = first.communicate(timeout=RUN_S)
    finally:
        if first.poll() is None:
            first.kill()
            first.communicate()
    assert first.returncode == 130, stdout + stderr
    finished = {p: p.stat().st_mtime_ns for p in done_cells(out)}
    assert 1 <= len(finished) < 3
    assert len(table(out)) == len(finished)

    second = campaign(*args)
    assert second.returncode == 0, second.stdout + second.stderr
    assert f"{3 - len(finished)} run, {len(finished)} done before" in second.stdout
    assert all(p.stat().st_mtime_ns == mtime for p, mtime in finished.items())
    rows = table(out)
    assert [r["seed"] for r in rows] == ["11", "12", "13"]
    assert {r["failure_cause"] for r in rows} == {"time_limit"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary[0]["runs"] == 3
    assert summary[0]["causes"]["time_limit"] == 3
    assert (out / "clean_rate.png").read_bytes().startswith(b"\x89PNG")

    third = campaign(*args)
    assert "0 run, 3 done before" in third.stdout


@contextlib.contextmanager
def ray_head(netns: PrivateNetns) -> Iterator[None]:
    """A Ray head of one CPU on the namespace's loopback, ended (its process group) after.

    Its directory is short: Ray's Unix sockets live in it (at most 107 bytes a path)."""
    ray = Path(sys.executable).with_name("ray")
    temp_dir = Path(tempfile.mkdtemp(prefix="ray-", dir="/tmp"))
    head = subprocess.Popen(
        [
            "nsenter",
            f"--net={netns.path}",
            str(ray),
            "start",
            "--head",
            "--block",
            "--node-ip-address=127.0.0.1",
            f"--port={RAY_PORT}",
            "--num-cpus=1",
            "--include-dashboard=false",
            "--disable-usage-stats",
            f"--temp-dir={temp_dir}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        assert head.stdout is not None
        for line in head.stdout:
            if "Ray runtime started" in line:
                break
        else:
            pytest.fail(f"the Ray head did not start (exit {head.wait()})")
        yield
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(timeout=90)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(head.pid, signal.SIGKILL)
            head.wait()
        with contextlib.suppress(ProcessLookupError):  # what the head left behind
            os.killpg(head.pid, signal.SIGKILL)
        shutil.rmtree(temp_dir, ignore_errors=True)


def test_a_local_ray_head_gives_the_same_table_as_the_local_pool(tmp_path: Path) -> None:
    pytest.importorskip("ray", reason="the ray extra is not installed")
    reason = netns_unavailable()
    if reason is not None:
        pytest.skip(f"the Ray head runs in a private network namespace, which {reason}")
    args = (*GRID, "--seeds", "11")
    local = campaign(*args, "--out", str(tmp_path / "local"))
    assert local.returncode == 0, local.stdout + local.stderr
    with PrivateNetns() as netns, ray_head(netns):
        remote = campaign(
            *args,
            "--out",
            str(tmp_path / "ray"),
            "--ray",
            f"127.0.0.1:{RAY_PORT}",
            prefix=("nsenter", f"--net={netns.path}"),
        )
    assert remote.returncode == 0, remote.stdout + remote.stderr
    assert "1 run, 0 done before" in remote.stdout
    assert (tmp_path / "ray" / "table.csv").read_text() == (
        tmp_path / "local" / "table.csv"
    ).read_text()
    assert (tmp_path / "ray" / "cells" / "fig11-seed11-0.1" / "report.json").is_file()


# --- the grid and its arguments ----------------------------------------------------------------


def test_seed_and_speed_lists() -> None:
    assert parse_seeds("1-3,7,2") == (1, 2, 3, 7)
    assert parse_speeds("0.1,0.3") == (0.1, 0.3)
    for bad in ("3-1", "a", "1-"):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(bad)
    with pytest.raises(ValueError, match="outside"):
        parse_speeds("0.1,0.9")


def test_bad_arguments_exit_2_with_one_line(tmp_path: Path) -> None:
    done = campaign("--scenarios", "fig11", "--seeds", "5-1", "--out", str(tmp_path))
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0
    assert "--seeds" in done.stderr


def test_the_summary_counts_causes_and_gives_wilson_intervals() -> None:
    options = CampaignOptions(
        scenarios=("marsyard",), seeds=(1, 2, 3, 4), speeds_m_s=(0.1,), out_dir=Path("x")
    )
    rows = [
        {"scenario": "marsyard", "speed_m_s": 0.1, "seed": s, "clean": s != 2,
         "goal_reached": s != 2, "estimate_arrived": True,
         "failure_cause": "contact" if s == 2 else None, "estimator_error_pct": 1.0 + s}
        for s in (1, 2, 3)
    ]  # fmt: skip
    [group] = summarise(rows, planned=options.cells())
    assert (group["planned"], group["runs"], group["clean"]) == (4, 3, 2)
    assert group["causes"]["contact"] == 1
    assert group["failed_seeds"]["contact"] == [2]
    assert group["estimator_within_2pct"] == 1
    assert 0.2 < group["wilson_low"] < group["clean_rate"] < group["wilson_high"] <= 1.0
    assert Cell("marsyard", 1001, 0.2).cell_id == "marsyard-seed1001-0.2"


def test_the_evaluation_draw_is_fixed_by_its_seed_and_above_the_tuning_seeds() -> None:
    seeds = parse_draw("7:100")
    assert seeds == parse_draw("7:100")
    assert len(set(seeds)) == 100
    assert min(seeds) > 1000
    assert seeds != parse_draw("8:100")
    with pytest.raises(ValueError, match="--draw"):
        parse_draw("7")
