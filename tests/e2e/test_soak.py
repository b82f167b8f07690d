"""The soak's short form (``scripts/soak``, issue 18): missions in a loop in wall mode for
30 s (at least two missions), run as an operator runs it. Checked here what does not depend on the
machine's speed (wall mode on a starved machine completes fewer missions, rightly
stopping, and the dead-reckoned frame drifts over consecutive missions): the soak runs
its missions to the end and reports each, file descriptors and threads stay flat. RSS
growth, overruns, telemetry lost and the goal errors are measured and printed (the long
figures: ``docs/faults.md``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.sim, pytest.mark.netns]

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.timeout(900)
def test_half_a_minute_of_missions_leaves_nothing_behind(tmp_path: Path) -> None:
    out = tmp_path / "soak.json"
    done = subprocess.run(
        [sys.executable, "-m", "scripts.soak", "--minutes", "0.5", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=850,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    figures = json.loads(out.read_text())
    print(figures)
    assert figures["missions"] >= 2
    assert len(figures["reached_errors_m"]) == figures["missions_reached"], figures
    fds_first, fds_last, _ = figures["fds_first_last_max"]
    threads_first, threads_last, _ = figures["threads_first_last_max"]
    assert fds_last <= fds_first + 2, figures
    assert threads_last <= threads_first + 2, figures
