"""``morca demo`` on bad input: one line on stderr naming what is wrong, exit status 2,
nothing written (issue 15). Each case is the real command on a real file; the scenarios
that parse but cannot be flown (no mission, a goal inside a rock, a start beyond the
tilt limit) are refused before the plant starts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from gateway.cli import main
from vcan_sim.scenarios.reader import available_scenarios

MORCA = Path(sys.executable).with_name("morca")
FLAT = """
name = "bad"
[[mission]]
command = "MOVE_TO"
x_m = 2.0
y_m = 0.0
"""
ROCK_ON_GOAL = """
name = "bad"
[[rocks]]
name = "boulder-1"
shape = "boulder"
x_m = 2.05
y_m = 0.0
size_m = [0.4, 0.3, 0.2]
[[mission]]
command = "MOVE_TO"
x_m = 2.0
y_m = 0.0
"""
START_ON_STEEP_SLOPE = """
name = "bad"
[terrain]
extent_m = [-3.0, -3.0, 5.0, 3.0]
[[terrain.slopes]]
foot_m = [-2.0, 0.0]
heading_deg = 0.0
angle_deg = 32.0
length_m = 4.0
[[mission]]
command = "MOVE_TO"
x_m = 3.0
y_m = 0.0
"""


def run_demo(args: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """``morca demo ARGS``'s stderr, after checking it exited 2 with one line."""
    assert main(["demo", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("morca demo: ")
    assert err.count("\n") == 1, err
    return err.strip()


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "empty.toml: no [[mission]] entry: the rover would have nowhere to go"),
        (b"name = 'caf\xe9'\n", "empty.toml: not UTF-8 text (byte 0xe9 at offset 11)"),
        (b"\x7fELF\x02\x01\x00\x00", "empty.toml: a binary file (NUL bytes), not a scenario's"),
        (
            ROCK_ON_GOAL.encode(),
            "empty.toml: mission[0] goal (2, 0) m is inside rock 'boulder-1'",
        ),
        (
            START_ON_STEEP_SLOPE.encode(),
            "empty.toml: the start is on a 32.0° slope, beyond the rover's tilt limit of 25°",
        ),
    ],
    ids=["empty", "not-utf8", "binary", "goal-in-rock", "start-on-steep-slope"],
)
def test_a_scenario_file_that_cannot_be_flown_is_one_line_and_exit_2(
    content: bytes, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = tmp_path / "empty.toml"
    scenario.write_bytes(content)
    out = tmp_path / "out"
    err = run_demo(["--scenario-file", str(scenario), "--out", str(out)], capsys)
    assert message in err
    assert not out.exists()


def test_an_unknown_scenario_name_is_answered_with_the_shipped_ones(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = run_demo(["--scenario", "doesnotexist", "--out", str(tmp_path / "o")], capsys)
    shipped = ", ".join(available_scenarios())
    assert err == f"morca demo: no shipped scenario called 'doesnotexist' (known: {shipped})"
    assert "fig13" in shipped


def test_a_scenario_given_as_a_path_is_read_as_that_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "path" / "x.toml"
    err = run_demo(["--scenario", str(missing), "--out", str(tmp_path / "o")], capsys)
    assert err == f"morca demo: {missing}: cannot read: No such file or directory"


def test_out_naming_an_existing_file_is_refused_and_the_file_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    taken = tmp_path / "taken"
    taken.write_text("mine\n")
    scenario = tmp_path / "flat.toml"
    scenario.write_text(FLAT)
    err = run_demo(["--scenario-file", str(scenario), "--out", str(taken)], capsys)
    assert err == f"morca demo: --out {taken}: exists and is not a directory"
    assert taken.read_text() == "mine\n"


def test_the_command_prints_no_traceback_and_no_pybullet_banner(tmp_path: Path) -> None:
    """As a user runs it: a process, stderr as it comes (the banner is C stdio's)."""
    scenario = tmp_path / "binary.toml"
    scenario.write_bytes(b"\xff\xfe\x00\x01")
    done = subprocess.run(
        [str(MORCA), "demo", "--scenario-file", str(scenario), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 2
    assert (
        done.stderr
        == f"morca demo: {scenario}: a binary file (NUL bytes), not a scenario's TOML text\n"
    )
    assert done.stdout == ""
