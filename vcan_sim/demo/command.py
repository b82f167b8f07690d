"""``morca demo``: the paper's experiments end to end, on the embedded default.

More: ``docs/demo.md`` (vcan_sim.demo.command).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from gateway.config import is_zenoh_endpoint
from vcan_sim.scenarios.model import Scenario, ScenarioError, StereoSpec
from vcan_sim.scenarios.reader import load_scenario, scenario_path

if TYPE_CHECKING:
    from vcan_sim.demo.run import DemoResult

Run = Callable[[argparse.Namespace], int]

DEFAULT_SCENARIO = "fig13"
DEFAULT_SPEED_M_S = 0.1
MAX_SPEED_M_S = 0.5
"""The pilot's ``max_speed_m_s``: DO_CHANGE_SPEED above it is refused."""
MIN_RATE_HZ, MAX_RATE_HZ = 10.0, 100.0
DEFAULT_LATENCY_S = 0.3
MAX_LATENCY_S = 60.0
PAPER_TIMING_S = 8.0
"""Rocky 7's stereo: a pair every 8 s, its map 8 s after it was taken (paper §5)."""
BUS_LOG_SUFFIXES = (".log", ".asc", ".blf", ".csv", ".trc")
"""What ``--record-bus`` writes, by suffix (python-can's ``can.Logger``)."""
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
MISSING_SIM_EXTRA = (
    "morca demo needs {module} ({why}), which is not installed here.\n"
    "Install the sim extra:  pip install 'morca[sim]'"
)
_NEEDED = (
    ("pybullet", "the plant's physics engine"),
    ("matplotlib", "the trajectory plot"),
    ("foxglove", "run.mcap and the live view (foxglove-sdk)"),
)


def configure(parser: argparse.ArgumentParser) -> Run:
    """Run a scenario end to end: plant, pilot, zenoh and a MAVLink ground station."""
    which = parser.add_mutually_exclusive_group()
    which.add_argument(
        "--scenario",
        metavar="NAME",
        help=f"a shipped scenario (fig11, fig13, marsyard, …) or a scenario file's path "
        f"(default {DEFAULT_SCENARIO})",
    )
    which.add_argument("--scenario-file", type=Path, metavar="FILE", help="a scenario file")
    parser.add_argument(
        "--seed", type=int, help="replace the scenario's seed (a rock field is drawn from it)"
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=DEFAULT_SPEED_M_S,
        metavar="M_S",
        help=f"cruise speed in m/s, sent as DO_CHANGE_SPEED (default {DEFAULT_SPEED_M_S}, "
        f"at most {MAX_SPEED_M_S})",
    )
    parser.add_argument(
        "--out", type=Path, metavar="DIR", help="output directory (default out/<scenario>)"
    )
    parser.add_argument(
        "--rate-hz",
        type=float,
        default=50.0,
        metavar="HZ",
        help="control cycle (SYNC) rate, 10–100 Hz; physics advances 1/rate per SYNC (default 50)",
    )
    parser.add_argument(
        "--time-limit-s",
        type=float,
        metavar="S",
        help="stop after this much sim time (default: the scenario's time_limit_s)",
    )
    parser.add_argument(
        "--latency-s",
        type=float,
        metavar="S",
        help="perception latency: each stereo map reaches the pilot this long after its "
        f"pair was taken (default {DEFAULT_LATENCY_S:g}, at most {MAX_LATENCY_S:g})",
    )
    parser.add_argument(
        "--paper-timing",
        action="store_true",
        help=f"Rocky 7's timing: a stereo pair every {PAPER_TIMING_S:g} s and a latency of "
        f"{PAPER_TIMING_S:g} s (sets the stereo period; --latency-s still overrides)",
    )
    parser.add_argument(
        "--no-final-condition",
        action="store_true",
        help="deactivate the pilot's final condition, as the paper's Fig. 11 did: a goal is "
        "never done, the rover keeps steering to it until the time limit",
    )
    parser.add_argument(
        "--drives",
        choices=("rocky7", "cia402"),
        default="rocky7",
        help="the drive protocol of plant and pilot: rocky7 (dbc/rocky7.dbc) or cia402 "
        "(CANopen CiA 402 drives, docs/drives.md); default rocky7",
    )
    parser.add_argument(
        "--rover",
        choices=("rocky7", "osr"),
        default="rocky7",
        help="the simulated rover: rocky7 (the paper's) or osr (a larger rocker-bogie with "
        "the JPL Open Source Rover's wheel layout, docs/plant.md); default rocky7",
    )
    parser.add_argument(
        "--no-mcap",
        action="store_true",
        help="do not record DIR/run.mcap (the Foxglove view of the run)",
    )
    parser.add_argument(
        "--foxglove",
        type=int,
        metavar="PORT",
        help="serve the run live to Foxglove over its WebSocket protocol on "
        "127.0.0.1:PORT (0: any free port, printed)",
    )
    parser.add_argument(
        "-l",
        "--zenoh-listen",
        metavar="ENDPOINT",
        help="the zenoh endpoint the pilot listens on, for `morca telemetry -e ENDPOINT` "
        "(default: a free one on 127.0.0.1, printed at the start)",
    )
    parser.add_argument(
        "--record-bus",
        type=Path,
        metavar="FILE",
        help="write the run's CAN traffic to FILE, in the format of its suffix: .log "
        "(candump -L, what `cantools decode` reads), .asc, .blf, .csv, .trc (python-can)",
    )
    parser.add_argument(
        "--processes",
        action="store_true",
        help="run the plant and the pilot as separate processes (morca sim, morca pilot) over "
        "udp_multicast in a private network namespace (needs root)",
    )
    return run


def run(args: argparse.Namespace) -> int:
    """``morca demo`` itself (see the module docstring)."""
    for module, why in _NEEDED:
        try:
            importlib.import_module(module)
        except ImportError:
            print(MISSING_SIM_EXTRA.format(module=module, why=why), file=sys.stderr)
            return EXIT_USAGE
    problem = _check(args)
    if problem is not None:
        print(f"morca demo: {problem}", file=sys.stderr)
        return EXIT_USAGE
    try:
        scenario = _scenario(args)
    except ScenarioError as exc:
        print(f"morca demo: {exc}", file=sys.stderr)
        return EXIT_USAGE
    from vcan_sim.demo.preflight import scenario_problem  # noqa: PLC0415 (numpy, the plant)

    problem = scenario_problem(scenario)
    if problem is not None:
        print(f"morca demo: {problem}", file=sys.stderr)
        return EXIT_USAGE
    if args.processes:
        from vcan_sim.harness.netns import netns_unavailable  # noqa: PLC0415

        reason = netns_unavailable()
        if reason is not None:
            print(
                f"morca demo: --processes {reason}; without --processes the demo runs in "
                "one process on a virtual bus, which needs none",
                file=sys.stderr,
            )
            return EXIT_USAGE
    from vcan_sim.demo.run import DemoOptions, run_demo  # noqa: PLC0415 (heavy: see above)

    options = DemoOptions(
        scenario=scenario,
        latency_s=latency_s(args),
        pilot_overrides=("pilot.final_condition=false",) if args.no_final_condition else (),
        out_dir=args.out if args.out is not None else Path("out") / scenario.name,
        speed_m_s=args.speed,
        rate_hz=args.rate_hz,
        time_limit_s=args.time_limit_s,
        command_line=tuple(sys.argv),
        processes=args.processes,
        scenario_file=scenario_file(args),
        seed=args.seed,
        drives=args.drives,
        rover=args.rover,
        record_mcap=not args.no_mcap,
        foxglove_port=args.foxglove,
        record_bus=args.record_bus,
        zenoh_listen=args.zenoh_listen,
    )
    result = run_demo(options)
    print(summary(result))
    return EXIT_OK if result.success else EXIT_FAILED


def _check(args: argparse.Namespace) -> str | None:
    if not 0.0 < args.speed <= MAX_SPEED_M_S:
        return f"--speed {args.speed:g} is outside (0, {MAX_SPEED_M_S:g}] m/s"
    if not MIN_RATE_HZ <= args.rate_hz <= MAX_RATE_HZ:
        return f"--rate-hz {args.rate_hz:g} is outside {MIN_RATE_HZ:g}–{MAX_RATE_HZ:g} Hz"
    if args.time_limit_s is not None and not args.time_limit_s > 0:
        return f"--time-limit-s {args.time_limit_s:g} must be > 0"
    if args.latency_s is not None and not 0.0 <= args.latency_s <= MAX_LATENCY_S:
        return f"--latency-s {args.latency_s:g} is outside [0, {MAX_LATENCY_S:g}] s"
    if args.seed is not None and args.seed < 0:
        return f"--seed {args.seed} must be >= 0"
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        return f"--foxglove {args.foxglove} is outside 0-65535"
    if args.out is not None and args.out.exists() and not args.out.is_dir():
        return f"--out {args.out}: exists and is not a directory"
    if args.zenoh_listen is not None:
        if args.processes:
            return "--zenoh-listen is for the demo in one process (not with --processes)"
        if not is_zenoh_endpoint(args.zenoh_listen):
            return (
                f"--zenoh-listen {args.zenoh_listen!r} is not a zenoh endpoint "
                "(e.g. tcp/127.0.0.1:7447)"
            )
    if args.record_bus is not None:
        return _record_bus_problem(args.record_bus)
    return None


def _record_bus_problem(path: Path) -> str | None:
    suffix = path.suffix.lower()
    if suffix not in BUS_LOG_SUFFIXES:
        return (
            f"--record-bus {path}: unknown suffix {suffix or '(none)'!r}; one of "
            f"{', '.join(BUS_LOG_SUFFIXES)}"
        )
    if path.is_dir():
        return f"--record-bus {path}: is a directory"
    if not path.parent.is_dir():
        return f"--record-bus {path}: no directory {str(path.parent)!r}"
    return None


def _scenario(args: argparse.Namespace) -> Scenario:
    """The scenario the arguments name, with ``--seed`` and ``--paper-timing`` applied
    (ScenarioError if not)."""
    scenario = load_scenario(scenario_file(args), seed=args.seed)
    if args.paper_timing and scenario.stereo.enabled:
        scenario = dataclasses.replace(scenario, stereo=StereoSpec(PAPER_TIMING_S, enabled=True))
    return scenario


def latency_s(args: argparse.Namespace) -> float:
    """The perception latency ``--latency-s`` / ``--paper-timing`` ask for."""
    if args.latency_s is not None:
        return float(args.latency_s)
    return PAPER_TIMING_S if args.paper_timing else DEFAULT_LATENCY_S


def scenario_file(args: argparse.Namespace) -> Path:
    """The file of the scenario ``--scenario`` / ``--scenario-file`` name."""
    if args.scenario_file is not None:
        return Path(args.scenario_file)
    return scenario_path(args.scenario or DEFAULT_SCENARIO)


def summary(result: DemoResult) -> str:
    """The one-line outcome printed at the end."""
    r = result.report
    goal = "goal reached" if r["goal_reached"] else f"goal not reached ({r['end_reason']})"
    if r["goal_error_m"] is not None:
        goal += f" (truth: {r['goal_error_m']:.2f} m from it"
        goal += ", the pilot arrived)" if r["estimate_arrived"] else ", the pilot did not arrive)"
    cause = "" if r["clean"] else f" [{r['failure_cause']}]"
    error = r["estimator_error_pct"]
    from vcan_sim.demo.report import plural  # noqa: PLC0415 (numpy: only once a run ended)

    return (
        f"morca demo: {r['scenario']} seed {r['seed']} at {r['speed_m_s']:g} m/s: {goal}{cause}; "
        f"{plural(r['collisions'], 'collision')}, {plural(r['stops'], 'stop')}, "
        f"{plural(r['avoidance_manoeuvres'], 'manoeuvre')} ({plural(r['backups'], 'backup')}), "
        f"{r['distance_m']:.1f} m in {r['sim_s']:.0f} s "
        f"sim / {r['wall_s']:.1f} s wall ({r['rtf'] or 0:.1f}x), estimator error "
        f"{'n/a' if error is None else f'{error:.2f} %'}; {result.report_path.parent}/"
    )


__all__ = ["configure", "run", "summary"]
