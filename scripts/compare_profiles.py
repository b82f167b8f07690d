"""Compare two ``morca demo`` runs of one scenario (rocky7 and cia402 drives): the outcome
(goal, end, collisions, stops, manoeuvres) and how far the true trajectories part.

    .venv/bin/python scripts/compare_profiles.py out/fig11-rocky7 out/fig11-cia402

Prints one line per figure and ``SAME OUTCOME`` or ``DIFFERENT OUTCOME``; exit 0 / 1.
The trajectories are compared at the sim times both have (``trajectory.csv`` rows).
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

OUTCOME = ("goal_reached", "end_reason", "collisions", "body_collisions", "stops", "backups")


def _trajectory(directory: Path) -> dict[str, tuple[float, float]]:
    with (directory / "trajectory.csv").open(encoding="utf-8") as f:
        rows = csv.DictReader(f)
        return {r["sim_time_s"]: (float(r["true_x_m"]), float(r["true_y_m"])) for r in rows}


def _manoeuvres(report: dict[str, object]) -> list[str]:
    found = report.get("manoeuvres") or []
    assert isinstance(found, list)
    return [str(m.get("action", m)) if isinstance(m, dict) else str(m) for m in found]


def main(argv: list[str]) -> int:
    first, second = Path(argv[0]), Path(argv[1])
    a = json.loads((first / "report.json").read_text(encoding="utf-8"))
    b = json.loads((second / "report.json").read_text(encoding="utf-8"))
    same = True
    for key in OUTCOME:
        equal = a.get(key) == b.get(key)
        same &= equal
        print(f"{key:24} {a.get(key)!s:>18} {b.get(key)!s:>18} {'' if equal else 'DIFFERENT'}")
    ma, mb = _manoeuvres(a), _manoeuvres(b)
    same &= ma == mb
    print(f"{'manoeuvres':24} {len(ma):>18} {len(mb):>18} {'' if ma == mb else 'DIFFERENT'}")
    for key in ("distance_m", "sim_s", "goal_error_m", "estimator_error_pct", "min_clearance_m"):
        print(f"{key:24} {a.get(key)!s:>18.18} {b.get(key)!s:>18.18}")
    ta, tb = _trajectory(first), _trajectory(second)
    common = sorted(set(ta) & set(tb), key=float)
    gaps = [math.dist(ta[t], tb[t]) for t in common]
    worst = max(range(len(gaps)), key=gaps.__getitem__) if gaps else None
    if worst is not None:
        print(f"{'trajectory gap max':24} {gaps[worst]:18.4f} m at {common[worst]} s")
        print(f"{'trajectory gap mean':24} {sum(gaps) / len(gaps):18.4f} m over {len(gaps)} rows")
    (xa, ya), (xb, yb) = ta[max(ta, key=float)], tb[max(tb, key=float)]
    print(f"{'end points':24} ({xa:.3f}, {ya:.3f}) ({xb:.3f}, {yb:.3f}) m")
    print("SAME OUTCOME" if same else "DIFFERENT OUTCOME")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
