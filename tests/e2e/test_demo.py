"""``morca demo`` as a user runs it: a real process, the real plant, pilot, zenoh and a
signed MAVLink ground station (DESIGN §1, issue "End to end" item 1).

The paper's Fig. 11 is flown to its goal and the outputs are checked; a time limit too
short for the goal and a fault that forces a safe stop must give exit status 1 with the
reason in the report; bad arguments give 2 before anything starts.
"""

from __future__ import annotations

import csv
import itertools
import math
import os
from pathlib import Path

import cv2
import pytest

from gateway.cli import main
from tests.support.demo_runs import Run, fig11_run, morca_demo, read_report

pytestmark = pytest.mark.sim

REQUIRED_FIELDS = {
    "scenario",
    "seed",
    "speed_m_s",
    "goal_reached",
    "collisions",
    "min_clearance_m",
    "distance_m",
    "sim_s",
    "wall_s",
    "rtf",
    "stops",
    "avoidance_manoeuvres",
    "backups",
    "estimator_error_m",
    "estimator_error_pct",
    "events",
}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def fig11(tmp_path_factory: pytest.TempPathFactory) -> Run:
    return fig11_run(tmp_path_factory, "fig11")


def test_fig11_reaches_the_goal_and_exits_0(
    fig11: Run,
) -> None:
    done, out = fig11
    assert done.returncode == 0, done.stderr + done.stdout
    report = read_report(out)
    assert set(report) >= REQUIRED_FIELDS
    assert report["scenario"] == "fig11"
    assert report["seed"] == 11
    assert report["speed_m_s"] == pytest.approx(0.1)
    assert report["goal_reached"] is True
    assert report["end_reason"] == "mission.complete"
    assert report["goal_error_m"] < 0.10
    assert report["collisions"] == 0
    assert report["stops"] == 0
    assert report["avoidance_manoeuvres"] == report["backups"] == 0
    # A 1.41 m diagonal from a standing start heading 0: the path is longer, not shorter.
    assert 1.4 < report["distance_m"] < 2.0
    assert report["sim_s"] > 10.0
    assert report["rtf"] == pytest.approx(report["sim_s"] / report["wall_s"])
    assert 0.0 <= report["estimator_error_pct"] < 5.0
    kinds = [e["kind"] for e in report["events"]]
    assert "mission.complete" in kinds
    assert report["link"]["mavlink_signed_by_vehicle"] == report["link"]["mavlink_received_by_gcs"]
    assert report["link"]["stereo_frames_missing"] == 0
    assert report["stereo_frames"] >= report["sim_s"] / 2.0 - 1
    assert "mission.complete" in (out / "demo.log").read_text()


def test_fig11_path_turns_hard_then_runs_straight(
    fig11: Run,
) -> None:
    """Fig. 11: the controller first steers hard toward the goal (bearing 45 deg), then
    holds that heading: aligned within the first third of the path, and straight after."""
    _, out = fig11
    with (out / "trajectory.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) > 100
    yaw_deg = [math.degrees(float(r["true_yaw_rad"])) for r in rows]
    xy = [(float(r["true_x_m"]), float(r["true_y_m"])) for r in rows]
    path = [0.0]
    for (x0, y0), (x1, y1) in itertools.pairwise(xy):
        path.append(path[-1] + math.hypot(x1 - x0, y1 - y0))
    aligned = next(i for i, h in enumerate(yaw_deg) if h > 35.0)
    assert path[aligned] < path[-1] / 3
    assert all(35.0 < h < 55.0 for h in yaw_deg[aligned:])


def test_fig11_trajectory_png_is_a_picture(
    fig11: Run,
) -> None:
    _, out = fig11
    data = (out / "trajectory.png").read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    image = cv2.imread(str(out / "trajectory.png"))
    assert image is not None
    height, width = image.shape[:2]
    assert width >= 400
    assert height >= 300
    assert image.std() > 10  # not a blank canvas


def test_a_goal_out_of_reach_in_time_exits_1(tmp_path: Path) -> None:
    done = morca_demo("--scenario", "fig11", "--time-limit-s", "4", "--out", str(tmp_path))
    assert done.returncode == 1, done.stderr + done.stdout
    report = read_report(tmp_path)
    assert report["goal_reached"] is False
    assert report["end_reason"] == "time_limit"
    assert 4.0 <= report["sim_s"] < 5.0
    assert (tmp_path / "trajectory.png").read_bytes().startswith(PNG_SIGNATURE)


def test_a_dead_wheel_drive_ends_in_a_safe_stop_and_exits_1(tmp_path: Path) -> None:
    """A scenario file with a fault: the left front drive goes silent after 3 s, the pilot
    stops safely and will not go on without an operator, so the run ends there."""
    scenario = tmp_path / "dead-drive.toml"
    text = (Path(__file__).resolve().parents[2] / "vcan_sim/scenarios/fig11.toml").read_text()
    scenario.write_text(
        text + '\n[[faults]]\nkind = "dead_node"\ntarget = "WD_LF"\nstart_s = 3.0\n'
    )
    done = morca_demo("--scenario-file", str(scenario), "--out", str(tmp_path / "out"))
    assert done.returncode == 1, done.stderr + done.stdout
    report = read_report(tmp_path / "out")
    assert report["end_reason"] == "recovery.safe_stop"
    assert report["goal_reached"] is False
    assert 3.0 < report["sim_s"] < 6.0
    assert any(e["kind"] == "node.silent" for e in report["events"])


@pytest.mark.parametrize(
    "args",
    [
        ["--speed", "0"],
        ["--speed", "0.9"],
        ["--rate-hz", "5"],
        ["--time-limit-s", "-1"],
        ["--scenario", "no-such-scenario"],
        ["--scenario-file", "/nonexistent/scenario.toml"],
    ],
)
def test_bad_arguments_exit_2_with_a_reason(
    args: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["demo", *args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("morca demo: ")
    assert not (tmp_path / "report.json").exists()


def test_scenario_and_scenario_file_exclude_each_other(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--scenario", "fig11", "--scenario-file", "x.toml"])
    assert exit_info.value.code == 2
    assert "not allowed with" in capsys.readouterr().err


@pytest.mark.netns
def test_processes_fly_fig11_as_in_one_process(fig11: Run, tmp_path: Path) -> None:
    """``--processes``: ``morca sim`` and ``morca pilot`` over ``udp_multicast`` in a private
    network namespace, the report made from the plant's truth heard on zenoh: the same
    outcome as in one process (the sim time at which the ground station arms differs:
    here the pilot cycles while the ground station's messages travel)."""
    done = morca_demo("--scenario", "fig11", "--processes", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr + done.stdout
    report = read_report(tmp_path)
    alone = read_report(fig11[1])
    assert report["end_reason"] == "mission.complete"
    assert report["goal_error_m"] < 0.10
    assert report["collisions"] == report["stops"] == 0
    assert report["distance_m"] == pytest.approx(alone["distance_m"], abs=0.05)
    assert report["estimator_error_pct"] < 5.0
    assert report["stereo_frames"] >= report["sim_s"] / 2.0 - 1
    assert report["link"]["stereo_frames_missing"] == 0
    assert report["link"]["mavlink_signed_by_vehicle"] == report["link"]["mavlink_received_by_gcs"]
    assert (tmp_path / "trajectory.png").read_bytes().startswith(PNG_SIGNATURE)
    assert "mission.complete" in (tmp_path / "pilot.log").read_text()
    assert "morca sim: stopped" in (tmp_path / "sim.log").read_text()


def test_processes_without_root_is_a_clear_error_and_exit_2(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """Not root: no network namespace, so ``--processes`` refuses before anything starts.
    The effective user id is faked (this suite runs as root, and the venv is not readable
    by another user); what is tested is the check and its message."""
    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    out = tmp_path / "out"
    assert main(["demo", "--scenario", "fig11", "--processes", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("morca demo: --processes needs root"), err
    assert "without --processes" in err
    assert not out.exists()
