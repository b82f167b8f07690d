"""DESIGN §2: dependencies point one way, pilot ← drivers ← gateway ← vcan_sim, and
``pilot/`` imports no I/O library."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ["pilot", "drivers", "gateway", "vcan_sim"]
IO_LIBRARIES = {
    "can",
    "cantools",
    "canopen",
    "pymavlink",
    "zenoh",
    "pybullet",
    "socket",
    "threading",
    "asyncio",
    "subprocess",
    "time",
}


def imported_roots(path: Path) -> set[str]:
    """Top-level names of every module that ``path`` imports (absolute imports only)."""
    roots: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


def sources(layer: str) -> list[Path]:
    return sorted((ROOT / layer).rglob("*.py"))


def test_every_layer_has_sources() -> None:
    for layer in LAYERS:
        assert sources(layer), f"{layer}/ holds no Python file"


@pytest.mark.parametrize("layer", LAYERS)
def test_no_upward_imports(layer: str) -> None:
    above = set(LAYERS[LAYERS.index(layer) + 1 :])
    offenders = {
        str(path.relative_to(ROOT)): sorted(imported_roots(path) & above)
        for path in sources(layer)
        if imported_roots(path) & above
    }
    assert not offenders, f"{layer}/ imports upward: {offenders}"


def test_pilot_imports_no_io_library() -> None:
    offenders = {
        str(path.relative_to(ROOT)): sorted(imported_roots(path) & IO_LIBRARIES)
        for path in sources("pilot")
        if imported_roots(path) & IO_LIBRARIES
    }
    assert not offenders, f"pilot/ imports I/O libraries: {offenders}"


def test_the_rule_detects_an_upward_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("import gateway.cli\nfrom vcan_sim import plant\nimport can\n")
    assert imported_roots(bad) == {"gateway", "vcan_sim", "can"}
