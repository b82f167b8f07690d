"""``morca demo`` run as a user runs it: a real process, its exit and its ``report.json``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

Run = tuple[subprocess.CompletedProcess[str], Path]
"""A finished ``morca demo`` and its output folder."""


def morca_demo(*args: str, timeout_s: float = 300.0) -> subprocess.CompletedProcess[str]:
    """``morca demo ARGS`` in a process of its own; ``timeout_s`` bounds only a failure."""
    return subprocess.run(
        [sys.executable, "-m", "gateway.cli", "demo", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def read_report(out: Path) -> dict[str, Any]:
    """The ``report.json`` of the run written to ``out``."""
    report: dict[str, Any] = json.loads((out / "report.json").read_text())
    return report


def fig11_run(tmp_path_factory: pytest.TempPathFactory, folder: str) -> Run:
    """Fig. 11 flown into a new temporary ``folder`` (a module fixture's run)."""
    out = tmp_path_factory.mktemp(folder)
    return morca_demo("--scenario", "fig11", "--out", str(out)), out
