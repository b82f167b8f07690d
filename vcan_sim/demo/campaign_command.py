"""``morca campaign``: a grid of scenarios × seeds × speeds, resumable, locally or on Ray.

More: ``docs/campaigns.md``.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable
from pathlib import Path
from types import FrameType

from vcan_sim.demo.command import DEFAULT_LATENCY_S, MAX_LATENCY_S, MAX_SPEED_M_S

Run = Callable[[argparse.Namespace], int]
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
MAX_CELLS = 100_000


def configure(parser: argparse.ArgumentParser) -> Run:
    """Run a grid of demo runs and tabulate them, judged by the truth."""
    parser.add_argument(
        "--scenarios",
        nargs="+",
        required=True,
        metavar="NAME",
        help="shipped scenario names or scenario files (*.toml)",
    )
    seeds = parser.add_mutually_exclusive_group(required=True)
    seeds.add_argument("--seeds", metavar="LIST", help="seeds: 1-20, 1001,1004 or 1-5,9")
    seeds.add_argument(
        "--draw",
        metavar="SEED:COUNT",
        help="the evaluation set: COUNT seeds above 1000 drawn from SEED (docs/experiments.md)",
    )
    parser.add_argument(
        "--speeds", default="0.1", metavar="LIST", help="cruise speeds in m/s (default 0.1)"
    )
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="campaign dir")
    parser.add_argument(
        "--jobs", type=int, default=1, metavar="N", help="local runs at a time (default 1)"
    )
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        help="run the cells as tasks on the Ray cluster at ADDRESS (the ray extra)",
    )
    parser.add_argument(
        "--latency-s",
        type=float,
        metavar="S",
        help=f"perception latency of every run (default: morca demo's, {DEFAULT_LATENCY_S:g})",
    )
    parser.add_argument("--paper-timing", action="store_true", help="morca demo --paper-timing")
    parser.add_argument("--time-limit-s", type=float, metavar="S", help="each run's time limit")
    parser.add_argument(
        "--nice", type=int, default=0, metavar="N", help="run each cell N steps nicer (0-19)"
    )
    return run


def parse_seeds(text: str) -> tuple[int, ...]:
    """``1-20``, ``1001,1004``, ``1-5,9`` → the seeds, in order, without repeats."""
    seeds: list[int] = []
    for item in text.split(","):
        part = item.strip()
        low, sep, high = part.partition("-")
        try:
            values = range(int(low), int(high) + 1) if sep else [int(part)]
        except ValueError:
            raise ValueError(f"--seeds: {part!r} is not a seed or a range a-b") from None
        if sep and int(high) < int(low):
            raise ValueError(f"--seeds: the range {part!r} runs backwards")
        seeds += [s for s in values if s not in seeds]
    if any(s < 0 for s in seeds):
        raise ValueError("--seeds: seeds are >= 0")
    return tuple(seeds)


def parse_draw(text: str) -> tuple[int, ...]:
    """``SEED:COUNT`` → the evaluation seeds drawn from SEED."""
    from vcan_sim.demo.campaign import evaluation_seeds  # noqa: PLC0415 (numpy)

    seed, sep, count = text.partition(":")
    if not (sep and seed.isdigit() and count.isdigit() and 0 < int(count) <= MAX_CELLS):
        raise ValueError(f"--draw: expected SEED:COUNT (two whole numbers), got {text!r}")
    return evaluation_seeds(int(seed), int(count))


def parse_speeds(text: str) -> tuple[float, ...]:
    try:
        speeds = tuple(float(s) for s in text.split(","))
    except ValueError:
        raise ValueError(f"--speeds: {text!r} is not a comma-separated list of m/s") from None
    bad = [s for s in speeds if not 0.0 < s <= MAX_SPEED_M_S]
    if bad:
        raise ValueError(f"--speeds: {bad[0]:g} is outside (0, {MAX_SPEED_M_S:g}] m/s")
    return speeds


def _interrupt(_signum: int, _frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """``morca campaign`` itself (see the module docstring)."""
    from vcan_sim.demo.campaign import (  # noqa: PLC0415 (after the arguments are checked)
        CampaignError,
        CampaignOptions,
        run_campaign,
        summarise,
        summary_markdown,
    )

    try:
        seeds = parse_seeds(args.seeds) if args.seeds is not None else parse_draw(args.draw)
        speeds = parse_speeds(args.speeds)
        if args.jobs < 1:
            raise ValueError(f"--jobs {args.jobs} must be >= 1")
        if not 0 <= args.nice <= 19:
            raise ValueError(f"--nice {args.nice} is outside 0-19")
        if args.latency_s is not None and not 0.0 <= args.latency_s <= MAX_LATENCY_S:
            raise ValueError(f"--latency-s {args.latency_s:g} is outside [0, {MAX_LATENCY_S:g}]")
        if args.time_limit_s is not None and not args.time_limit_s > 0:
            raise ValueError(f"--time-limit-s {args.time_limit_s:g} must be > 0")
        cells = len(seeds) * len(speeds) * len(args.scenarios)
        if cells > MAX_CELLS:
            raise ValueError(f"the grid has {cells:,} cells, at most {MAX_CELLS:,}")
    except ValueError as exc:
        print(f"morca campaign: {exc}", file=sys.stderr)
        return EXIT_USAGE
    scenarios = tuple(str(Path(s).resolve()) if s.endswith(".toml") else s for s in args.scenarios)
    options = CampaignOptions(
        scenarios=scenarios,
        seeds=seeds,
        speeds_m_s=speeds,
        out_dir=args.out,
        jobs=args.jobs,
        ray_address=args.ray,
        latency_s=args.latency_s,
        paper_timing=args.paper_timing,
        time_limit_s=args.time_limit_s,
        nice=args.nice,
    )
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        result = run_campaign(options)
    except CampaignError as exc:
        print(f"morca campaign: {exc}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(summary_markdown(summarise(result.rows, planned=options.cells())))
    for cell_id, error in result.errors.items():
        print(f"morca campaign: {cell_id}: {error}", file=sys.stderr)
    print(f"morca campaign: {len(result.ran)} run, {len(result.reused)} done before; {args.out}/")
    if result.interrupted:
        return EXIT_INTERRUPTED
    return EXIT_FAILED if result.errors else EXIT_OK


__all__ = ["configure", "parse_draw", "parse_seeds", "parse_speeds", "run"]
