"""``morca sim``: the simulated Rocky 7 as a process, on any CAN bus and zenoh configuration.

More: ``docs/plant.md`` (vcan_sim.plant.command).
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
from collections.abc import Callable
from types import FrameType
from typing import TYPE_CHECKING, Literal

import zenoh

from drivers.bus_config import BusConfig, BusConfigError, open_bus
from gateway import stereo_wire
from gateway.config import ZenohSection, check_zenoh_file
from gateway.zenoh_keys import rover_key
from gateway.zenoh_link import ZenohLink, session_config
from vcan_sim.scenarios.fault_entries import parse_fault_option
from vcan_sim.scenarios.model import ScenarioError
from vcan_sim.scenarios.reader import load_scenario

if TYPE_CHECKING:
    from vcan_sim.plant.loop import Plant

Run = Callable[[argparse.Namespace], int]

DEFAULT_CAN = "socketcan:vcan0"
DEFAULT_ZENOH_LISTEN = "tcp/127.0.0.1:7447"
MISSING_SIM_EXTRA = (
    "morca sim needs pybullet (the plant's physics engine), which is not installed here.\n"
    "Install the sim extra:  pip install 'morca[sim]'"
)
EXIT_USAGE = 2


def configure(parser: argparse.ArgumentParser) -> Run:
    """Run the simulated Rocky 7 (pybullet plant and emulated electronics) on a CAN bus."""
    parser.add_argument(
        "--scenario", required=True, help="a shipped scenario (fig11, fig13, marsyard, …) or a path"
    )
    parser.add_argument(
        "--can",
        default=DEFAULT_CAN,
        metavar="INTERFACE:CHANNEL[,KEY=VALUE]",
        help=(
            f"the CAN bus (default {DEFAULT_CAN}); udp_multicast only inside a private network "
            "namespace; virtual only reaches this process (useless here, for the library API)"
        ),
    )
    parser.add_argument(
        "--clock",
        choices=("lockstep", "wall"),
        default="lockstep",
        help="lockstep: one physics period per SYNC; wall: physics paced by the clock",
    )
    parser.add_argument(
        "--rate-hz",
        type=float,
        default=50.0,
        help="cycle rate: the physics period per SYNC is 1/rate (10–100 Hz, default 50)",
    )
    parser.add_argument("--rover-id", default="rocky7", help="zenoh keys live under rover/<id>/")
    parser.add_argument(
        "--drives",
        choices=("rocky7", "cia402"),
        default="rocky7",
        help="the drive electronics: rocky7 (dbc/rocky7.dbc) or cia402 (CiA 402 drives from "
        "the EDS files in dbc/; the IMU stays on the DBC). Default rocky7",
    )
    # Zenoh's own tools' short flags: -m mode, -l listen, -e connect, -c config.
    parser.add_argument("-m", "--zenoh-mode", choices=("peer", "client"), default="peer")
    parser.add_argument(
        "-l",
        "--zenoh-listen",
        action="append",
        metavar="ENDPOINT",
        help=f"zenoh endpoint to listen on (repeatable; default {DEFAULT_ZENOH_LISTEN})",
    )
    parser.add_argument(
        "-e",
        "--zenoh-connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="(repeatable)",
    )
    parser.add_argument(
        "-c",
        "--zenoh-config",
        metavar="FILE",
        default="",
        help="zenoh JSON5 file with the plant's credentials (docs/security.md); the "
        "--zenoh-* options override its mode and endpoints",
    )
    parser.add_argument("--no-zenoh", action="store_true", help="publish nothing on zenoh")
    parser.add_argument(
        "--stereo-period-s",
        type=float,
        help="seconds of sim time between stereo frames (default: the scenario's)",
    )
    parser.add_argument("--no-stereo", action="store_true", help="render no stereo frames")
    parser.add_argument(
        "--stereo-in-process",
        action="store_true",
        help="render the stereo pair on the plant's own thread (default: two render processes)",
    )
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="KIND:KEY=VALUE,...",
        help="add a fault to the scenario's plan, e.g. dead_node:target=WD_LF,start_s=5,end_s=9",
    )
    parser.add_argument(
        "--duration-s", type=float, help="stop after this much sim time (default: run until killed)"
    )
    parser.add_argument(
        "--seed", type=int, help="replace the scenario's seed (a rock field is drawn from it)"
    )
    parser.add_argument(
        "--contacts",
        action="store_true",
        help="also publish the rocks touching the rover on rover/<id>/sim/contacts (on change)",
    )
    parser.add_argument(
        "--await-stereo-subscriber-s",
        type=float,
        default=0.0,
        metavar="S",
        help="before answering the first SYNC, wait up to S s for a subscriber to the stereo "
        "frames (lockstep: so the first frame is not lost); 0: do not wait",
    )
    return run


def run(args: argparse.Namespace) -> int:
    """``morca sim`` itself (see the module docstring)."""
    try:
        importlib.import_module("pybullet")
    except ImportError:
        print(MISSING_SIM_EXTRA, file=sys.stderr)
        return EXIT_USAGE
    built = _build(args)
    if built is None:
        return EXIT_USAGE
    plant, link, session = built
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        print(
            f"morca sim: ready scenario={args.scenario} clock={args.clock} bus={args.can} "
            f"rover={args.rover_id}",
            flush=True,
        )
        if session is not None and args.await_stereo_subscriber_s > 0 and plant.stereo_period_s:
            _await_stereo_subscriber(session, args)
        plant.run(stop, until_s=args.duration_s)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        plant.close()
        if link is not None:
            link.close()
    c = plant.counters
    print(
        f"morca sim: stopped at {plant.sim_time_s:.2f} s sim time after {c.cycles} cycles; "
        f"{c.stereo_frames} stereo frames, {c.syncs_rejected} SYNCs rejected, "
        f"frames rejected by nodes {plant.rejected_by_nodes() or 'none'}, "
        f"faults applied {c.faults_applied or 'none'}, overruns {c.overruns}, "
        f"late SYNCs {c.late_syncs}",
        file=sys.stderr,
    )
    return 0


def _await_stereo_subscriber(session: zenoh.Session, args: argparse.Namespace) -> None:
    """Wait (bounded) until the pilot's session subscribes to the stereo frames; the
    pilot's first SYNCs wait in the bus's receive buffer meanwhile."""
    from vcan_sim.plant.outputs import wait_for_subscriber  # noqa: PLC0415 (heavy: see above)

    timeout_s = args.await_stereo_subscriber_s
    if not wait_for_subscriber(session, rover_key(args.rover_id, "stereo"), timeout_s=timeout_s):
        print(f"morca sim: no stereo subscriber within {timeout_s:g} s; going on", file=sys.stderr)


def _build(
    args: argparse.Namespace,
) -> tuple[Plant, ZenohLink | None, zenoh.Session | None] | None:
    """The plant (and its zenoh link and session) the arguments describe, or None after
    printing why they cannot be built."""
    # pybullet (and the stereo wire format) load only here, when the command runs: the
    # module docstring says why.

    from vcan_sim.plant.loop import Plant, PlantOutput  # noqa: PLC0415
    from vcan_sim.plant.outputs import ContactsOutput, ZenohOutput  # noqa: PLC0415

    def fail(message: str) -> None:
        print(f"morca sim: {message}", file=sys.stderr)

    try:
        scenario = load_scenario(args.scenario, seed=args.seed)
        faults = [parse_fault_option(text) for text in args.fault]
    except ScenarioError as exc:
        fail(str(exc))
        return None
    if not 10.0 <= args.rate_hz <= 100.0:
        fail(f"--rate-hz {args.rate_hz:g} is outside 10–100 Hz")
        return None
    if args.stereo_period_s is not None and args.stereo_period_s <= 0:
        fail("--stereo-period-s must be > 0")
        return None
    try:
        bus = open_bus(BusConfig.parse(args.can))
    except BusConfigError as exc:
        fail(str(exc))
        return None
    outputs: list[PlantOutput] = []
    link: ZenohLink | None = None
    session: zenoh.Session | None = None
    contacts: ContactsOutput | None = None
    if not args.no_zenoh:
        section = ZenohSection(
            mode=args.zenoh_mode,
            listen=tuple(args.zenoh_listen or [DEFAULT_ZENOH_LISTEN]),
            connect=tuple(args.zenoh_connect),
            config_file=args.zenoh_config,
        )
        problems = (
            check_zenoh_file(args.zenoh_config, name="--zenoh-config") if args.zenoh_config else []
        )
        if problems:
            bus.shutdown()
            fail("; ".join(problems))
            return None
        try:
            session = zenoh.open(session_config(section))
        except Exception as exc:  # zenoh raises its own ZError for a bad endpoint
            bus.shutdown()
            fail(f"cannot open the zenoh session: {exc}")
            return None
        link = ZenohLink(session, args.rover_id)
        outputs.append(ZenohOutput(link, encode_stereo=stereo_wire.encode))
        if args.contacts:
            contacts = ContactsOutput(link)
            outputs.append(contacts)
    stereo: float | Literal["scenario"] | None = "scenario"
    if args.no_stereo:
        stereo = None
    elif args.stereo_period_s is not None:
        stereo = float(args.stereo_period_s)
    try:
        plant = Plant.create(
            scenario,
            bus=bus,
            clock=args.clock,
            period_s=1.0 / args.rate_hz,
            extra_faults=faults,
            stereo_period_s=stereo,
            outputs=outputs,
            owns_bus=True,
            render_workers=not args.stereo_in_process,
            drives=args.drives,
        )
    except BaseException:
        bus.shutdown()
        if link is not None:
            link.close()
        raise
    if contacts is not None:
        contacts.attach(plant.model)
    return plant, link, session
