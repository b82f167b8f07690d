"""The README's command block runs as printed: every program it names exists once the
virtual environment is set up (``morca``, ``cantools`` in its ``bin``; the scripts in
the checkout), and every ``morca`` line parses with the command's own parser, so a
renamed or removed option fails here rather than for a newcomer."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import pytest

from gateway.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def commands() -> list[list[str]]:
    """The argument vectors of the README's `The commands below` block."""
    text = (ROOT / "README.md").read_text()
    block = text.split("The commands below", 1)[1].split("```sh\n", 1)[1].split("```", 1)[0]
    lines = [line.split(" #", 1)[0].split("<", 1)[0].strip() for line in block.splitlines()]
    return [shlex.split(line) for line in lines if line and not line.startswith("#")]


def test_the_block_is_found_and_activates_the_environment_first() -> None:
    found = commands()
    assert found[0] == [".", ".venv/bin/activate"]
    assert len(found) >= 10


@pytest.mark.parametrize("argv", commands()[1:], ids=lambda argv: " ".join(argv)[:60])
def test_each_command_exists_and_parses(argv: list[str]) -> None:
    program = argv[0]
    if program.startswith("scripts/"):
        assert (ROOT / program).is_file(), program
        return
    assert (BIN / program).is_file(), f"{program} is not in {BIN}"
    if program == "morca":
        build_parser().parse_args(argv[1:])  # SystemExit(2) on an unknown option
