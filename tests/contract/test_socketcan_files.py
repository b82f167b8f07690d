"""Every socketcan test lives in a file that the focused VM run collects.

``make vm`` runs ``scripts/vcan-vm .venv/bin/pytest -m socketcan tests/*/test_*socketcan*.py``
(docs/vcan-vm.md): inside the VM imports are 25-40 times slower, and collecting the whole
suite there costs minutes. A test with the marker in any other file would be deselected
by ``make unit`` and never collected by ``make vm``: it would run nowhere. This test runs
on the host (it has no marker) and catches that.
"""

from __future__ import annotations

import ast
from fnmatch import fnmatch
from pathlib import Path

TESTS = Path(__file__).resolve().parents[1]
FILE_PATTERN = "test_*socketcan*.py"


def uses_the_marker(path: Path) -> bool:
    """True if the module's code (not its docstrings) names ``<x>.mark.socketcan``."""
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if (
            isinstance(node, ast.Attribute)
            and node.attr == "socketcan"
            and isinstance(node.value, ast.Attribute)
            and node.value.attr == "mark"
        ):
            return True
    return False


def test_every_socketcan_marked_test_is_in_a_file_the_vm_run_collects() -> None:
    marked = sorted(p for p in TESTS.rglob("*.py") if uses_the_marker(p))
    assert marked, "no test carries the socketcan marker: the VM run would collect nothing"
    misplaced = [str(p.relative_to(TESTS)) for p in marked if not fnmatch(p.name, FILE_PATTERN)]
    assert misplaced == [], f"rename to {FILE_PATTERN} so that make vm runs them"
