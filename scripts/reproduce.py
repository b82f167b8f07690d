"""Reproduce the paper's experiments with ``morca demo`` and tabulate them against the targets.

More: ``docs/benchmarks.md`` (scripts.reproduce).
"""

from __future__ import annotations

import argparse
import csv
import datetime
import functools
import json
import math
import os
import platform
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pilot.geometry import ROCKY7
from vcan_sim.demo.campaign import CELL_FILE, CampaignOptions, run_campaign
from vcan_sim.scenarios.reader import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "experiments.md"
BEGIN, END = "<!-- reproduce:begin -->", "<!-- reproduce:end -->"
EXPERIMENTS = ("fig11", "fig13", "marsyard")
DEFAULT_SPEEDS = (0.1, 0.2, 0.3)
MARSYARD_REQUIRED = 9
ALIGNED_DEG = 10.0
RUN_TIMEOUT_S = 3600.0

Report = dict[str, Any]


@dataclass(frozen=True)
class Check:
    """One target: what it says, whether it was met, and the measured value."""

    target: str
    met: bool
    measured: str


@dataclass
class Run:
    """One ``morca demo`` run and its report."""

    name: str
    args: list[str]
    out: Path
    exit_status: int = -1
    report: Report = field(default_factory=dict)
    wall_total_s: float = 0.0

    @property
    def command(self) -> str:
        return shlex.join(["morca", "demo", *self.args])


def campaign(
    group: str,
    scenario: str,
    seeds: Sequence[int],
    speeds: Sequence[float],
    out_root: Path,
    *,
    jobs: int,
    reuse: bool,
    paper_timing: bool = False,
    time_limit_s: float | None = None,
    demo_args: tuple[str, ...] = (),
) -> list[Run]:
    """The runs of one group as a ``morca campaign`` in ``OUT/group`` (finished cells are
    not run again); with ``reuse``, only the cells a previous run left there."""
    options = CampaignOptions(
        scenarios=(scenario,),
        seeds=tuple(seeds),
        speeds_m_s=tuple(speeds),
        out_dir=out_root / group,
        jobs=jobs,
        paper_timing=paper_timing,
        time_limit_s=time_limit_s,
        demo_args=demo_args,
    )
    if not reuse:
        run_campaign(options, log=lambda line: print(line, file=sys.stderr, flush=True))
    runs = []
    for cell in options.cells():
        out = options.out_dir / "cells" / cell.cell_id
        run = Run(cell.cell_id, cell.demo_args(options), out)
        report_path = out / "report.json"
        if (out / CELL_FILE).is_file() and report_path.is_file():
            run.report = json.loads(report_path.read_text())
            run.exit_status = 0 if run.report.get("clean") else 1
        elif reuse:
            raise SystemExit(f"--reuse: {report_path} does not exist (run without --reuse)")
        runs.append(run)
    return runs


# --- checks ---------------------------------------------------------------------------------


def _fmt(value: Any, spec: str = ".3g", unit: str = "") -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:{spec}}{unit}"
    return f"{value}{unit}"


def _checkpoint(report: Report, distance_m: float) -> dict[str, float] | None:
    for point in report.get("estimator_checkpoints", []):
        if point["distance_m"] >= distance_m - 1e-6:
            return dict(point)
    return None


def turn_then_straight(out: Path, goal_xy: tuple[float, float]) -> tuple[bool, str]:
    """Fig. 11's shape from ``trajectory.csv``: aligned (within ALIGNED_DEG of the bearing
    from the start to the goal) within the first third of the path, and staying so."""
    with (out / "trajectory.csv").open() as f:
        rows = list(csv.DictReader(f))
    if len(rows) < 2:
        return False, "no trajectory"
    x = [float(r["true_x_m"]) for r in rows]
    y = [float(r["true_y_m"]) for r in rows]
    yaw = [float(r["true_yaw_rad"]) for r in rows]
    bearing = math.atan2(goal_xy[1] - y[0], goal_xy[0] - x[0])
    off = [abs(math.degrees(math.remainder(h - bearing, math.tau))) for h in yaw]
    path = [0.0]
    for i in range(1, len(rows)):
        path.append(path[-1] + math.hypot(x[i] - x[i - 1], y[i] - y[i - 1]))
    aligned = next((i for i, d in enumerate(off) if d <= ALIGNED_DEG), None)
    if aligned is None:
        return False, "never aligned"
    share = path[aligned] / path[-1]
    worst = max(off[aligned:])
    return share < 1 / 3 and worst <= ALIGNED_DEG, (
        f"aligned after {100 * share:.0f} % of the path, then within {worst:.1f} deg"
    )


FIG11_OPEN_S = 90.0
"""Sim time of fig11 without the final condition: a few returns to the goal."""
PASS_RADIUS_M = 0.3


def returns_to_goal(run: Run, goal_xy: tuple[float, float]) -> list[str]:
    """Each closest approach of the reference point to the goal (a local minimum of the
    distance within ``PASS_RADIUS_M``), from ``trajectory.csv``: the rover steering back
    to a goal it has passed."""
    path = run.out / "trajectory.csv"
    if not path.is_file():
        return ["no trajectory"]
    rows = list(csv.DictReader(path.open()))
    distance = []
    for row in rows:
        yaw = float(row["true_yaw_rad"])
        ref_x = float(row["true_x_m"]) + ROCKY7.pivot_x_m * math.cos(yaw)
        ref_y = float(row["true_y_m"]) + ROCKY7.pivot_x_m * math.sin(yaw)
        distance.append(math.hypot(ref_x - goal_xy[0], ref_y - goal_xy[1]))
    passes = [
        (float(rows[i]["sim_time_s"]), distance[i])
        for i in range(1, len(rows) - 1)
        if distance[i] <= PASS_RADIUS_M and distance[i - 1] > distance[i] <= distance[i + 1]
    ]
    lines = ["| pass | sim s | closest to (1, 1) m |", "|---|---|---|"]
    lines += [f"| {k} | {t:.1f} | {d:.3f} |" for k, (t, d) in enumerate(passes, start=1)]
    head = f"The reference point passes the goal {len(passes)} times in {FIG11_OPEN_S:g} s:"
    return [head, "", *lines]


def fig11_checks(run: Run) -> list[Check]:
    r = run.report
    shape_ok, shape = turn_then_straight(run.out, (1.0, 1.0))
    return [
        Check("goal reached", bool(r.get("goal_reached")), str(r.get("end_reason"))),
        Check(
            "goal within 10 cm",
            (r.get("goal_error_m") or math.inf) <= 0.10,
            _fmt(r.get("goal_error_m"), ".3f", " m"),
        ),
        Check("no collision", r.get("collisions") == 0, _collisions_text(r)),
        Check("no stop", r.get("stops") == 0, str(r.get("stops"))),
        Check("turns hard, then straight", shape_ok, shape),
    ]


def fig13_checks(run: Run) -> list[Check]:
    r = run.report
    at20, at100 = _checkpoint(r, 20.0), _checkpoint(r, 100.0)
    return [
        Check("goal (100, 0) reached", bool(r.get("goal_reached")), str(r.get("end_reason"))),
        Check(
            ">= 2 avoidance manoeuvres",
            (r.get("avoidance_manoeuvres") or 0) >= 2,
            str(r.get("avoidance_manoeuvres")),
        ),
        Check(">= 1 backup", (r.get("backups") or 0) >= 1, str(r.get("backups"))),
        Check("no collision", r.get("collisions") == 0, _collisions_text(r)),
        Check("no stop", r.get("stops") == 0, str(r.get("stops"))),
        Check(
            "estimator error <= 1 % after 20 m",
            at20 is not None and at20["error_pct"] <= 1.0,
            "n/a" if at20 is None else f"{at20['error_pct']:.2f} % ({at20['error_m']:.2f} m)",
        ),
        Check(
            "estimator error <= 2 % after 100 m",
            at100 is not None and at100["error_pct"] <= 2.0,
            "n/a" if at100 is None else f"{at100['error_pct']:.2f} % ({at100['error_m']:.2f} m)",
        ),
    ]


PAPER_FIG13 = (
    ("first obstacle found after", "1.5 m"),
    ("passed on the", "right"),
    ("near-parallel leg at y", "-0.75 m"),
    ("second obstacle found at x", "4.2 m (very close)"),
    ("first reaction to it", "backup"),
    ("backup from x to x", "4.2 to 3.8 m"),
    ("then passed on the", "left"),
    ("avoidance manoeuvres", "3"),
)
"""Fig. 13 as the paper describes it (§6)."""


def fig13_measured(run: Run) -> list[str]:
    """The numbers of ``PAPER_FIG13`` measured on one run's report and trajectory."""
    r = run.report
    moves = r.get("manoeuvres") or []
    path = run.out / "trajectory.csv"
    rows = list(csv.DictReader(path.open())) if path.is_file() else []
    t = [float(row["sim_time_s"]) for row in rows]
    x = [float(row["true_x_m"]) for row in rows]
    y = [float(row["true_y_m"]) for row in rows]
    backing = [row["activity"].startswith("BACKUP") for row in rows]

    def at(time_s: float) -> int:
        return max(0, min(range(len(t)), key=lambda i: abs(t[i] - time_s))) if t else 0

    if len(moves) < 2 or not rows:
        return ["n/a"] * len(PAPER_FIG13)
    first, second = moves[0], moves[1]
    i1, i2 = at(first["time_s"]), at(second["time_s"])
    right = min(y[i1:i2] or [0.0]) < 0
    leg_y = y[i2]
    back = [i for i in range(i2, len(rows)) if backing[i]]
    backup = (
        f"{x[back[0]]:.2f} to {min(x[i] for i in back):.2f} m"
        if second["action"] == "backup" and back
        else "none"
    )
    rock = load_scenario("fig13").rock("rock-2")
    past = next((i for i in range(i2, len(rows)) if x[i] >= rock.x_m), None)
    left = "left" if past is not None and y[past] > rock.y_m else "right"
    return [
        f"{first['x_m']:.2f} m",
        "right" if right else "left",
        f"{leg_y:.2f} m",
        f"{second['x_m']:.2f} m",
        str(second["action"]),
        backup,
        left,
        str(r.get("avoidance_manoeuvres")),
    ]


def paper_table(run: Run, paper: Run) -> list[str]:
    """Fig. 13's numbers: the paper's, this run's, and the run in the paper's timing."""
    lines = [
        "### fig13: the paper's numbers beside the measured ones",
        "",
        "| | paper (Fig. 13, §6) | measured, 0.3 s latency, a pair every 2 s | measured, "
        "paper timing (8 s, 8 s) |",
        "|---|---|---|---|",
    ]
    rows = zip(PAPER_FIG13, fig13_measured(run), fig13_measured(paper), strict=True)
    lines += [f"| {what} | {said} | {ours} | {theirs} |" for (what, said), ours, theirs in rows]
    return [*lines, ""]


def _collisions_text(report: Report) -> str:
    """``2 (rock-2 25 cm, body; …)``: each collision's rock, height and what touched it."""
    found = report.get("collision_list", [])
    if not found:
        return str(report.get("collisions"))
    detail = "; ".join(
        f"{c['rock']} {100 * c['height_m']:.0f} cm at {c['start_s']:.0f} s, {c.get('parts', '?')}"
        for c in found
    )
    return f"{len(found)} ({detail})"


def _body_collisions(run: Run) -> int:
    """Collisions in which more than the wheels touched the rock."""
    return sum(c.get("parts") == "body" for c in run.report.get("collision_list", []))


def succeeded(run: Run) -> bool:
    return bool(run.report.get("goal_reached")) and run.report.get("collisions") == 0


# --- tables ---------------------------------------------------------------------------------


def run_line(run: Run) -> str:
    """The command and what it took, as one line."""
    r = run.report
    return (
        f"`{run.command}` — exit status {run.exit_status}; "
        f"{_fmt(r.get('distance_m'), '.1f', ' m')} in {_fmt(r.get('sim_s'), '.0f', ' s')} of "
        f"sim time, {_fmt(r.get('wall_s'), '.1f', ' s')} wall "
        f"({_fmt(r.get('rtf'), '.1f', 'x')} real time)."
    )


def checks_table(title: str, run: Run, checks: list[Check]) -> list[str]:
    lines = [f"### {title}", "", run_line(run), "", "| target | measured | met |", "|---|---|---|"]
    lines += [f"| {c.target} | {c.measured} | {'yes' if c.met else '**no**'} |" for c in checks]
    return [*lines, ""]


MARSYARD_COLUMNS: tuple[tuple[str, Callable[[Run], str]], ...] = (
    ("seed", lambda run: str(run.report.get("seed", "?"))),
    (
        "goal",
        lambda run: "yes" if run.report.get("goal_reached") else str(run.report.get("end_reason")),
    ),
    ("collisions", lambda run: str(run.report.get("collisions"))),
    ("of which body", lambda run: str(_body_collisions(run))),
    ("stops", lambda run: str(run.report.get("stops"))),
    (
        "manoeuvres (backups)",
        lambda run: f"{run.report.get('avoidance_manoeuvres')} ({run.report.get('backups')})",
    ),
    ("min clearance m", lambda run: _fmt(run.report.get("min_clearance_m"), ".2f")),
    ("distance m", lambda run: _fmt(run.report.get("distance_m"), ".1f")),
    ("sim s", lambda run: _fmt(run.report.get("sim_s"), ".0f")),
    ("wall s", lambda run: _fmt(run.report.get("wall_s"), ".1f")),
    ("est. error %", lambda run: _fmt(run.report.get("estimator_error_pct"), ".2f")),
)


def marsyard_table(speed: float, runs: list[Run], seeds: list[int]) -> list[str]:
    ok = sum(succeeded(r) for r in runs)
    title = f"### marsyard at {speed:g} m/s: {ok} of {len(runs)} reached the goal, no collision"
    if speed == 0.1 and len(runs) == 10:
        met = "met" if ok >= MARSYARD_REQUIRED else "**not met**"
        title += f" (target ≥ {MARSYARD_REQUIRED} of 10: {met})"
    command = shlex.join(["morca", "demo", "--scenario", "marsyard", "--seed", "N"])
    lines = [
        title,
        "",
        f"`{command} --speed {speed:g}` for N in {seeds[0]}…{seeds[-1]}",
        "",
        "| " + " | ".join(name for name, _ in MARSYARD_COLUMNS) + " |",
        "|" + "---|" * len(MARSYARD_COLUMNS),
    ]
    lines += ["| " + " | ".join(cell(r) for _, cell in MARSYARD_COLUMNS) + " |" for r in runs]
    return [*lines, ""]


def parse_seeds(text: str) -> list[int]:
    """``1-10`` or ``1,4,7``."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        seeds += list(range(int(lo), int(hi) + 1)) if sep else [int(lo)]
    return seeds


def _utc(stamp_s: float) -> str:
    return datetime.datetime.fromtimestamp(stamp_s, datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")


def write_docs(block: str) -> None:
    text = DOCS.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{DOCS}: no {BEGIN} ... {END} block to replace")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    DOCS.write_text(f"{head}{BEGIN}\n{block}\n{END}{tail}")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", nargs="+", choices=EXPERIMENTS, default=list(EXPERIMENTS))
    parser.add_argument("--seeds", default="1-10", help="marsyard seeds: 1-10 or 1,4,7")
    parser.add_argument(
        "--speeds", default=",".join(f"{s:g}" for s in DEFAULT_SPEEDS), help="marsyard speeds, m/s"
    )
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "reproduce")
    parser.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="runs side by side (results are the same; wall times are not: 1 for those)",
    )
    parser.add_argument(
        "--write-docs", action="store_true", help=f"update {DOCS.relative_to(ROOT)}"
    )
    parser.add_argument(
        "--reuse",
        action="store_true",
        help="tabulate the reports a previous run left in OUT instead of running again",
    )
    args = parser.parse_args(argv)
    out_root: Path = args.out.resolve()
    out_root.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    lines: list[str] = []
    results: dict[str, Any] = {}
    all_met = True
    seeds = parse_seeds(args.seeds)
    speeds = [float(s) for s in args.speeds.split(",")]
    # Lockstep runs are deterministic, so running them side by side changes only their
    # wall times (each then shares the machine): --jobs 1 for wall-time figures.
    group = functools.partial(campaign, out_root=out_root, jobs=args.jobs, reuse=args.reuse)
    done: dict[str, Run] = {}
    if "fig11" in args.only:
        [done["fig11"]] = group("fig11", "fig11", [11], [0.1])
        [done["fig11-open"]] = group(
            "fig11-open",
            "fig11",
            [11],
            [0.1],
            time_limit_s=FIG11_OPEN_S,
            demo_args=("--no-final-condition",),
        )
    if "fig13" in args.only:
        [done["fig13"]] = group("fig13", "fig13", [13], [0.1])
        [done["fig13-paper"]] = group("fig13-paper", "fig13", [13], [0.1], paper_timing=True)
    if "marsyard" in args.only:
        done.update((run.name, run) for run in group("marsyard", "marsyard", seeds, speeds))
    if "fig11" in args.only:
        run = done["fig11"]
        checks = fig11_checks(run)
        all_met &= all(c.met for c in checks)
        lines += checks_table(
            "fig11 (Fig. 11: the fuzzy controller alone, to (1, 1) m)", run, checks
        )
        results["fig11"] = {"command": run.command, "checks": [c.__dict__ for c in checks]}
        open_run = done["fig11-open"]
        lines += [
            "### fig11 with the final condition off (as the paper's Fig. 11 also ran)",
            "",
            run_line(open_run),
            "",
            *returns_to_goal(open_run, (1.0, 1.0)),
            "",
        ]
    if "fig13" in args.only:
        run = done["fig13"]
        checks = fig13_checks(run)
        all_met &= all(c.met for c in checks)
        lines += checks_table("fig13 at 0.1 m/s (Fig. 13: 100 m past two rocks)", run, checks)
        results["fig13"] = {"command": run.command, "checks": [c.__dict__ for c in checks]}
        paper = done["fig13-paper"]
        lines += checks_table(
            "fig13 at 0.1 m/s in the paper's timing (a pair every 8 s, 8 s latency)",
            paper,
            fig13_checks(paper),
        )
        lines += paper_table(run, paper)
        results["fig13-paper"] = {
            "command": paper.command,
            "checks": [c.__dict__ for c in fig13_checks(paper)],
        }
    if "marsyard" in args.only:
        for speed in speeds:
            runs = [done[f"marsyard-seed{seed}-{speed:g}"] for seed in seeds]
            ok = sum(succeeded(r) for r in runs)
            if speed == 0.1 and len(runs) == 10:
                all_met &= ok >= MARSYARD_REQUIRED
            lines += marsyard_table(speed, runs, seeds)
            results[f"marsyard@{speed:g}"] = {
                "succeeded": ok,
                "runs": [
                    {"command": r.command, **{k: v for k, v in r.report.items() if k != "events"}}
                    for r in runs
                ],
            }
    command = f"`scripts/reproduce {shlex.join(argv or sys.argv[1:])}`"
    machine = f"a {os.cpu_count()}-core {platform.machine()} machine"
    if args.reuse:
        stamps = sorted(p.stat().st_mtime for p in out_root.glob("*/cells/*/report.json"))
        span = " to ".join(_utc(t) for t in (stamps[0], stamps[-1])) if stamps else "?"
        head = f"Measured {span} on {machine}; tabulated from those reports by {command}.\n"
    else:
        head = (
            f"Measured {_utc(time.time())} on {machine} (Python {platform.python_version()}) "
            f"by {command} in {time.perf_counter() - started:.0f} s.\n"
        )
    block = head + "\n" + "\n".join(lines)
    (out_root / "results.md").write_text(block)
    (out_root / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    print(block)
    if args.write_docs:
        write_docs(block)
    return 0 if all_met else 1


if __name__ == "__main__":
    sys.exit(main())
