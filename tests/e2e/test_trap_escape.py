"""Out of a trap on the real plant: ``morca demo`` in lockstep on a small U of boulders
with the goal behind it (a tuning trap, ``docs/piloting.md`` §5a). The reactive pilot
shuttles in the U until the trap monitor fires; the escape follows the boundary of the
obstacle memory out, and the goal is reached by the plant's truth. (Contacts are not
asserted: this 2 m U is tighter than the tuning set's, and at 0.2 m/s the reactive
shuttling before the escape touches a boulder; ``docs/piloting.md`` §5a has the
figures.)"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.sim

MINI_U = """\
name = "mini_u"
description = "a small U of boulders 1.5 m ahead, the goal behind it"
seed = 17
time_limit_s = 300.0

[start]
x_m = 0.0
y_m = 0.0
heading_deg = 0.0

[terrain]
extent_m = [-3.0, -5.0, 9.0, 5.0]
cell_m = 0.1
friction = 0.9

[trap]
kind = "u"
distance_m = 1.5
width_m = 2.0
depth_m = 1.5
offset_m = 0.0
yaw_deg = 0.0

[[mission]]
command = "MOVE_TO"
x_m = 6.0
y_m = 0.0

[stereo]
period_s = 2.0
"""


def test_a_rover_in_a_u_escapes_and_reaches_the_goal_by_the_truth(tmp_path: Path) -> None:
    scenario = tmp_path / "mini_u.toml"
    scenario.write_text(MINI_U)
    out = tmp_path / "out"
    args = ["--scenario-file", str(scenario), "--speed", "0.2", "--no-mcap", "--out", str(out)]
    done = subprocess.run(
        [sys.executable, "-m", "gateway.cli", "demo", *args],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode in (0, 1), done.stdout + done.stderr  # 1: not clean
    report = json.loads((out / "report.json").read_text())
    kinds = [e["kind"] for e in report["events"]]
    assert "trap.detected" in kinds
    escapes = [
        e
        for e in report["events"]
        if e["kind"] == "command.done" and str(e["data"].get("command", "")).startswith("ESCAPE")
    ]
    assert escapes, "the escape ended"
    assert report["end_reason"] == "mission.complete"
    assert report["goal_reached"] is True  # by the plant's true pose
