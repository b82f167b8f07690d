"""DESIGN §2: dependencies point one way, pilot ← drivers ← gateway ← vcan_sim, inside
``vcan_sim/`` scenarios ← plant ← harness ← demo, and ``pilot/`` imports no I/O library."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYERS = ["pilot", "drivers", "gateway", "vcan_sim"]
ROOMS = ["scenarios", "plant", "harness", "demo"]
"""The rooms of ``vcan_sim/`` in import order: each imports only the rooms before it."""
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


def imported_modules(path: Path) -> set[str]:
    """Dotted names of every module that ``path`` imports (absolute imports only)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def rooms_imported(path: Path) -> set[str]:
    """The ``vcan_sim`` rooms that ``path`` imports from."""
    return {
        name.split(".")[1]
        for name in imported_modules(path)
        if name.startswith("vcan_sim.") and name.split(".")[1] in ROOMS
    }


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


def test_vcan_sim_is_in_rooms() -> None:
    loose = sorted(
        path.name for path in (ROOT / "vcan_sim").glob("*.py") if path.name != "__init__.py"
    )
    assert not loose, f"vcan_sim/ modules outside a room: {loose}"
    assert sorted(
        p.name for p in (ROOT / "vcan_sim").iterdir() if p.is_dir() and p.name != "__pycache__"
    ) == sorted(ROOMS)


@pytest.mark.parametrize("room", ROOMS)
def test_rooms_import_only_rooms_before_them(room: str) -> None:
    later = set(ROOMS[ROOMS.index(room) + 1 :])
    offenders = {
        str(path.relative_to(ROOT)): sorted(rooms_imported(path) & later)
        for path in sorted((ROOT / "vcan_sim" / room).rglob("*.py"))
        if rooms_imported(path) & later
    }
    assert not offenders, f"vcan_sim/{room}/ imports a later room: {offenders}"


def test_nothing_in_the_product_imports_the_demo() -> None:
    """The demo is a leaf: ``morca sim``, the harness and the rest never need it (a
    benchmark or a test of the demo may)."""
    demo = ROOT / "vcan_sim" / "demo"
    importers = [
        str(path.relative_to(ROOT))
        for layer in LAYERS
        for path in sources(layer)
        if "demo" in rooms_imported(path) and demo not in path.parents
    ]
    assert not importers, f"the product imports vcan_sim.demo: {importers}"


TEST_FOLDERS = ("unit", "contract", "hil", "e2e")


def test_no_test_module_imports_another_and_no_script_imports_a_test() -> None:
    """Shared test helpers live in ``tests/support``; the benches import no test."""
    offenders = {
        str(path.relative_to(ROOT)): sorted(
            name
            for name in imported_modules(path)
            if (folder == "tests" and name.split(".")[:2] in [["tests", f] for f in TEST_FOLDERS])
            or (folder == "scripts" and name.split(".")[0] == "tests")
        )
        for folder in ("tests", "scripts")
        for path in sorted((ROOT / folder).rglob("*.py"))
    }
    offenders = {path: names for path, names in offenders.items() if names}
    assert not offenders, f"imports of test modules: {offenders}"


def test_nothing_changes_sys_path() -> None:
    """Scripts run as modules from the project root (``python -m scripts.bench``)."""
    offenders = [
        str(path.relative_to(ROOT))
        for folder in (*LAYERS, "scripts", "tests")
        for path in sorted((ROOT / folder).rglob("*.py"))
        if any(
            isinstance(node, ast.Attribute)
            and node.attr == "path"
            and isinstance(node.value, ast.Name)
            and node.value.id == "sys"
            for node in ast.walk(ast.parse(path.read_text(), filename=str(path)))
        )
    ]
    assert not offenders, f"sys.path used in {offenders}"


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


def test_the_room_rule_detects_a_later_room(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from vcan_sim.harness.recording import Recording\nfrom vcan_sim import demo\n")
    assert rooms_imported(bad) == {"harness", "demo"}
