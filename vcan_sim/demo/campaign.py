"""A campaign: a grid of scenarios × seeds × speeds, each cell one ``morca demo`` run.

Cells run as processes of their own, on a local pool (``jobs`` at a time) or as tasks of
a Ray cluster. A finished cell leaves ``cells/<id>/cell.json`` (its table row) beside its
``report.json``; a campaign started again in the same directory runs only the cells
without one, so an interrupted campaign resumes where it stopped. The table
(``table.csv``, ``table.json``) holds only what a lockstep run determines, so the same
grid gives the same table on any backend; wall and CPU times are in ``timing.csv``.

More: ``docs/campaigns.md``.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vcan_sim.demo.verdict import CAUSES, wilson_interval

CELL_FILE = "cell.json"
INTERRUPTED = "interrupted"
"""The end reason of a run stopped from outside: never a finished cell."""
TABLE_COLUMNS = (
    "scenario",
    "seed",
    "speed_m_s",
    "latency_s",
    "stereo_period_s",
    "clean",
    "goal_reached",
    "estimate_arrived",
    "failure_cause",
    "end_reason",
    "goal_error_m",
    "goal_acceptance_m",
    "estimator_error_pct",
    "collisions",
    "pebble_contacts",
    "body_collisions",
    "avoidance_manoeuvres",
    "backups",
    "backup_stops",
    "stops",
    "min_clearance_m",
    "distance_m",
    "sim_s",
)
"""The table's columns: all fixed by the run's inputs in lockstep."""
TIMING_COLUMNS = ("scenario", "seed", "speed_m_s", "wall_s", "cpu_s", "setup_wall_s", "run_wall_s")
DRIFT_PCT = 2.0
"""The estimator's error at the end, in % of the distance driven, counted in the summary."""
RUN_TIMEOUT_S = 4 * 3600.0
EVALUATION_SEED_MIN = 1001
"""Tuning uses seeds 1-20; the evaluation set is drawn above 1,000."""
EVALUATION_SEED_SPAN = 1_000_000


@dataclass(frozen=True, slots=True)
class Cell:
    """One run of the grid: a scenario (a shipped name or a file), a seed, a speed."""

    scenario: str
    seed: int
    speed_m_s: float

    @property
    def cell_id(self) -> str:
        return f"{Path(self.scenario).stem}-seed{self.seed}-{self.speed_m_s:g}"

    def demo_args(self, options: CampaignOptions) -> list[str]:
        """The ``morca demo`` arguments of this cell (without ``--out``)."""
        where = (
            ["--scenario-file", self.scenario]
            if self.scenario.endswith(".toml")
            else ["--scenario", self.scenario]
        )
        args = [*where, "--seed", str(self.seed), "--speed", f"{self.speed_m_s:g}", "--no-mcap"]
        if options.latency_s is not None:
            args += ["--latency-s", f"{options.latency_s:g}"]
        if options.paper_timing:
            args.append("--paper-timing")
        if options.time_limit_s is not None:
            args += ["--time-limit-s", f"{options.time_limit_s:g}"]
        return [*args, *options.demo_args]


@dataclass(frozen=True, slots=True, kw_only=True)
class CampaignOptions:
    """The grid and how to run it (``docs/campaigns.md``)."""

    scenarios: tuple[str, ...]
    seeds: tuple[int, ...]
    speeds_m_s: tuple[float, ...]
    out_dir: Path
    jobs: int = 1
    ray_address: str | None = None
    latency_s: float | None = None
    paper_timing: bool = False
    time_limit_s: float | None = None
    nice: int = 0
    """Added to each run's niceness (a long campaign on a shared machine)."""
    demo_args: tuple[str, ...] = ()
    """More ``morca demo`` arguments for every cell (``--no-final-condition``)."""

    def cells(self) -> list[Cell]:
        """Seed by seed, so that a campaign cut short has run every scenario and speed."""
        return [
            Cell(scenario, seed, speed)
            for seed in self.seeds
            for scenario in self.scenarios
            for speed in self.speeds_m_s
        ]


@dataclass
class CampaignResult:
    """What a campaign call did: cells run now, found done, failed to run."""

    ran: list[str] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    errors: dict[str, str] = field(default_factory=dict)
    interrupted: bool = False
    rows: list[dict[str, Any]] = field(default_factory=list)


def evaluation_seeds(draw_seed: int, count: int) -> tuple[int, ...]:
    """The evaluation set of one round: ``count`` seeds above ``EVALUATION_SEED_MIN``,
    drawn without replacement from ``draw_seed`` (recorded in ``docs/experiments.md``
    before the draw is run), in increasing order."""
    rng = np.random.default_rng(draw_seed)
    drawn = rng.choice(EVALUATION_SEED_SPAN, size=count, replace=False)
    return tuple(sorted(int(EVALUATION_SEED_MIN + s) for s in drawn))


# --- one cell ---------------------------------------------------------------------------------


def run_cell_process(args: Sequence[str], *, nice: int = 0) -> dict[str, Any]:
    """Run ``morca demo ARGS`` in a temporary directory of this node; return its report
    and log (what a Ray task sends back: the driver may be on another machine)."""
    with tempfile.TemporaryDirectory(prefix="morca-cell-") as tmp:
        out = Path(tmp) / "run"
        done = _demo_process([*args, "--out", str(out)], nice=nice)
        report_path = out / "report.json"
        return {
            "exit_status": done.returncode,
            "stdout": done.stdout,
            "stderr": done.stderr[-4000:],
            "report": json.loads(report_path.read_text()) if report_path.is_file() else None,
            "files": {
                name: (out / name).read_bytes()
                for name in ("trajectory.csv", "trajectory.png", "demo.log")
                if (out / name).is_file()
            },
        }


_children: set[subprocess.Popen[str]] = set()
_children_lock = threading.Lock()


def _demo_process(args: Sequence[str], *, nice: int) -> subprocess.CompletedProcess[str]:
    """``morca demo`` as a child in a process group of its own (ended on an interruption)."""
    command = [sys.executable, "-m", "gateway.cli", "demo", *args]

    def lower_priority() -> None:
        if nice:
            os.nice(nice)

    child = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lower_priority,  # noqa: PLW1509 (only os.nice, before exec)
    )
    with _children_lock:
        _children.add(child)
    try:
        stdout, stderr = child.communicate(timeout=RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        _end(child)
        stdout, stderr = child.communicate()
    finally:
        with _children_lock:
            _children.discard(child)
    return subprocess.CompletedProcess(command, child.returncode, stdout, stderr)


def _end(child: subprocess.Popen[str]) -> None:
    try:
        os.killpg(child.pid, signal.SIGINT)
        child.wait(timeout=20)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(child.pid, signal.SIGKILL)


def end_children() -> None:
    """End the runs this process started (their process groups)."""
    with _children_lock:
        children = list(_children)
    for child in children:
        _end(child)


def row_of(report: dict[str, Any]) -> dict[str, Any]:
    """The table row of one report (``TABLE_COLUMNS``)."""
    return {column: report.get(column) for column in TABLE_COLUMNS}


def _store(cell_dir: Path, outcome: dict[str, Any]) -> dict[str, Any] | None:
    """Write a cell's files and, when it has a report, its row last (the mark of done)."""
    cell_dir.mkdir(parents=True, exist_ok=True)
    for name, data in outcome["files"].items():
        (cell_dir / name).write_bytes(data)
    (cell_dir / "demo.out").write_text(outcome["stdout"] + outcome["stderr"])
    report = outcome["report"]
    if report is None or report.get("end_reason") == INTERRUPTED:
        return None
    (cell_dir / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    row = row_of(report)
    timing = {
        "wall_s": report.get("wall_s"),
        "cpu_s": report.get("cpu_s"),
        "setup_wall_s": report.get("setup_wall_s"),
        "run_wall_s": outcome.get("run_wall_s"),
    }
    partial = cell_dir / (CELL_FILE + ".part")
    partial.write_text(json.dumps({"row": row, "timing": timing}) + "\n")
    partial.replace(cell_dir / CELL_FILE)
    return row


# --- the backends -----------------------------------------------------------------------------

Submit = Callable[[list[str]], Future[dict[str, Any]]]


def _timed(args: list[str], nice: int) -> dict[str, Any]:
    import time  # noqa: PLC0415 (also on a Ray worker)

    started = time.perf_counter()
    outcome = run_cell_process(args, nice=nice)
    outcome["run_wall_s"] = time.perf_counter() - started
    return outcome


def _ray_backend(address: str, nice: int) -> tuple[Submit, Callable[[], None]]:
    """Cells as Ray tasks of one CPU each on the cluster at ``address``."""
    try:
        import ray  # noqa: PLC0415 (the optional ray extra)
    except ImportError as exc:
        raise CampaignError(
            "--ray needs the ray package, which is not installed here; "
            "install the ray extra:  pip install 'morca[ray]'"
        ) from exc
    ray.init(address=address, log_to_driver=False, include_dashboard=False)
    remote = ray.remote(num_cpus=1, max_retries=0)(_timed)

    def submit(args: list[str]) -> Future[dict[str, Any]]:
        return remote.remote(args, nice).future()

    return submit, ray.shutdown


class CampaignError(Exception):
    """A campaign that cannot start (bad grid, missing backend)."""


def run_campaign(options: CampaignOptions, *, log: Callable[[str], None] = print) -> CampaignResult:
    """Run the cells of the grid not yet done, then write the table, summary and plot."""
    result = CampaignResult()
    cells_dir = options.out_dir / "cells"
    cells_dir.mkdir(parents=True, exist_ok=True)
    (options.out_dir / "campaign.json").write_text(json.dumps(_describe(options), indent=2) + "\n")
    todo: list[Cell] = []
    for cell in options.cells():
        if (cells_dir / cell.cell_id / CELL_FILE).is_file():
            result.reused.append(cell.cell_id)
        else:
            todo.append(cell)
    log(f"morca campaign: {len(todo)} cells to run, {len(result.reused)} done before")
    pool: ThreadPoolExecutor | None = None
    if options.ray_address is not None:
        submit, close = _ray_backend(options.ray_address, options.nice)
    else:
        pool = ThreadPoolExecutor(max_workers=max(1, options.jobs))
        submit = lambda args: pool.submit(_timed, args, options.nice)  # noqa: E731
        close = lambda: pool.shutdown(wait=True, cancel_futures=True)  # noqa: E731
    running: dict[Future[dict[str, Any]], Cell] = {}
    try:
        for cell in todo:
            running[submit(cell.demo_args(options))] = cell
        while running:
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                cell = running.pop(future)
                try:
                    row = _store(cells_dir / cell.cell_id, future.result())
                except Exception as exc:  # a cell that failed to run is reported, not fatal
                    result.errors[cell.cell_id] = str(exc)
                    continue
                if row is None:
                    result.errors[cell.cell_id] = "no report (see its demo.out)"
                else:
                    result.ran.append(cell.cell_id)
                    log(f"  {cell.cell_id}: {_verdict(row)}")
    except KeyboardInterrupt:
        result.interrupted = True
        end_children()
        log("morca campaign: interrupted; run it again to resume")
    finally:
        for future in running:
            future.cancel()
        end_children()
        close()
    result.rows = write_tables(options)
    return result


def _verdict(row: dict[str, Any]) -> str:
    if row["clean"]:
        return "clean"
    return f"{row['failure_cause']} ({row['end_reason']})"


def _describe(options: CampaignOptions) -> dict[str, Any]:
    return {
        "scenarios": list(options.scenarios),
        "seeds": list(options.seeds),
        "speeds_m_s": list(options.speeds_m_s),
        "latency_s": options.latency_s,
        "paper_timing": options.paper_timing,
        "time_limit_s": options.time_limit_s,
        "demo_args": list(options.demo_args),
    }


# --- the table, the summary, the plot --------------------------------------------------------


def read_cells(options: CampaignOptions) -> list[tuple[Cell, dict[str, Any]]]:
    """The finished cells of the grid, in grid order, with their stored row and timing."""
    out = []
    for cell in options.cells():
        path = options.out_dir / "cells" / cell.cell_id / CELL_FILE
        if path.is_file():
            out.append((cell, json.loads(path.read_text())))
    return out


def write_tables(options: CampaignOptions) -> list[dict[str, Any]]:
    """``table.csv``/``table.json``, ``timing.csv``, ``summary.json``/``summary.md`` and
    ``clean_rate.png`` from the finished cells; returns the rows."""
    cells = read_cells(options)
    rows = [stored["row"] for _, stored in cells]
    out = options.out_dir
    _write_csv(out / "table.csv", TABLE_COLUMNS, rows)
    (out / "table.json").write_text(json.dumps(rows, indent=2) + "\n")
    timing = [
        {**{k: stored["row"][k] for k in ("scenario", "seed", "speed_m_s")}, **stored["timing"]}
        for _, stored in cells
    ]
    _write_csv(out / "timing.csv", TIMING_COLUMNS, timing)
    groups = summarise(rows, planned=options.cells())
    (out / "summary.json").write_text(json.dumps(groups, indent=2) + "\n")
    (out / "summary.md").write_text(summary_markdown(groups) + "\n")
    if rows:
        from vcan_sim.demo.campaign_plot import plot_clean_rate  # noqa: PLC0415 (matplotlib)

        plot_clean_rate(groups, out / "clean_rate.png")
    return rows


def _write_csv(path: Path, columns: Sequence[str], rows: Iterable[dict[str, Any]]) -> None:
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(columns), extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell_text(row.get(k)) for k in columns})


def _cell_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def summarise(rows: Sequence[dict[str, Any]], *, planned: Sequence[Cell]) -> list[dict[str, Any]]:
    """Per scenario and speed: runs, clean with its Wilson 95 % interval, failure causes,
    and how many ended with the estimator within ``DRIFT_PCT`` of the distance."""
    keys: list[tuple[str, float]] = []
    for cell in planned:
        key = (Path(cell.scenario).stem, cell.speed_m_s)
        if key not in keys:
            keys.append(key)
    groups = []
    for name, speed in keys:
        mine = [r for r in rows if r["scenario"] == name and r["speed_m_s"] == speed]
        n = len(mine)
        clean = sum(bool(r["clean"]) for r in mine)
        low, high = wilson_interval(clean, n)
        within = sum(
            r["estimator_error_pct"] is not None and r["estimator_error_pct"] <= DRIFT_PCT
            for r in mine
        )
        groups.append(
            {
                "scenario": name,
                "speed_m_s": speed,
                "planned": sum(
                    1 for c in planned if Path(c.scenario).stem == name and c.speed_m_s == speed
                ),
                "runs": n,
                "clean": clean,
                "clean_rate": clean / n if n else None,
                "wilson_low": low,
                "wilson_high": high,
                "goal_reached": sum(bool(r["goal_reached"]) for r in mine),
                "estimate_arrived": sum(bool(r["estimate_arrived"]) for r in mine),
                "estimator_within_2pct": within,
                "causes": {c: sum(r["failure_cause"] == c for r in mine) for c in CAUSES},
                "failed_seeds": {
                    c: [r["seed"] for r in mine if r["failure_cause"] == c] for c in CAUSES
                },
            }
        )
    return groups


def summary_markdown(groups: Sequence[dict[str, Any]]) -> str:
    """The summary as a Markdown table (what ``docs/experiments.md`` quotes)."""
    head = (
        "| scenario | speed m/s | runs | clean | clean % (95 % CI) | goal by truth | "
        "pilot arrived | est. error <= 2 % | " + " | ".join(CAUSES) + " |"
    )
    lines = [head, "|" + "---|" * (8 + len(CAUSES))]
    for g in groups:
        n = g["runs"]
        low, high = 100 * g["wilson_low"], 100 * g["wilson_high"]
        rate = f"{100 * g['clean_rate']:.0f} ({low:.0f}–{high:.0f})" if n else "n/a"
        runs = f"{n}" if n == g["planned"] else f"{n} of {g['planned']}"
        lines.append(
            f"| {g['scenario']} | {g['speed_m_s']:g} | {runs} | {g['clean']} | {rate} | "
            f"{g['goal_reached']} | {g['estimate_arrived']} | {g['estimator_within_2pct']} | "
            + " | ".join(str(g["causes"][c]) for c in CAUSES)
            + " |"
        )
    return "\n".join(lines)


__all__ = [
    "TABLE_COLUMNS",
    "CampaignError",
    "CampaignOptions",
    "CampaignResult",
    "Cell",
    "evaluation_seeds",
    "read_cells",
    "row_of",
    "run_campaign",
    "summarise",
    "summary_markdown",
    "write_tables",
]
