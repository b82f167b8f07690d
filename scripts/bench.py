"""Run every benchmark in ``scripts/benches/`` and print one table
(``python -m scripts.bench`` from the project root; ``scripts/bench`` does that).

Each module there defines ``run() -> list[Figure]``; a figure carries its value, its
unit, the baseline measured in the same run (if any) and the target from the issues.
Figures are measured, never asserted: this script reports, tests decide behaviour.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path
from types import ModuleType

from scripts.benches.figure import Figure

BENCHES = Path(__file__).resolve().parent / "benches"


def load(path: Path) -> ModuleType:
    return importlib.import_module(f"scripts.benches.{path.stem}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, help="write the figures as JSON to this file")
    parser.add_argument("--only", nargs="*", default=[], help="run only these bench modules")
    args = parser.parse_args()
    figures: list[Figure] = []
    for path in sorted(BENCHES.glob("bench_*.py")):
        if args.only and path.stem.removeprefix("bench_") not in args.only:
            continue
        t0 = time.perf_counter()
        print(f"# {path.stem} ...", file=sys.stderr, flush=True)
        figures.extend(load(path).run())
        print(f"# {path.stem} took {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    print(f"{'figure':36} {'value':>12} {'unit':8} {'baseline':>12} {'ratio':>8}  target")
    for f in figures:
        base = "" if f.baseline is None else f"{f.baseline:12.4g}"
        ratio = "" if f.ratio is None else f"{f.ratio:8.2f}"
        print(f"{f.name:36} {f.value:12.4g} {f.unit:8} {base:>12} {ratio:>8}  {f.target}")
    if args.out:
        args.out.write_text(json.dumps({f.name: f.as_json() for f in figures}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
