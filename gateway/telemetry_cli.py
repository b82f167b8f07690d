"""``morca telemetry``: watch a rover's live telemetry in the terminal, or record it.

It subscribes to ``rover/<id>/telemetry/*`` and ``rover/<id>/events`` (schemas in
``docs/telemetry.md``). On a terminal it redraws a summary (pose, state, the 3×3 obstacle
grid, the latest events); with ``--record FILE`` it appends one JSON line per message
(``{"key", "received_s", "message"}``), losing none: a malformed payload is recorded as
``{"error": ...}`` with its raw text rather than dropped.

``--record FILE.mcap`` (by suffix) records the Foxglove view instead, and ``--foxglove
[HOST:]PORT`` serves it live (``gateway.viz``, ``docs/visualization.md``; both need the
``viz`` extra): stereo images, the plant's truth and, with ``--can``, the CAN frames too.
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import time
from collections import deque
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TextIO

import zenoh

from drivers.bus_config import BusConfig, BusConfigError, open_bus
from gateway.config import ZenohSection, check_zenoh_file, is_zenoh_endpoint
from gateway.exit_codes import ExitCode
from gateway.zenoh_link import TELEMETRY_TOPICS, rover_key, session_config

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
REACH_TIMEOUT_S = 5.0
"""How long ``morca telemetry`` waits to reach a zenoh router or peer before it fails."""
REACH_POLL_S = 0.05
GRID_ROWS = (("FL", "FF", "FR"), ("ML", "MF", "MR"), ("CL", "CF", "CR"))


def parse_payload(payload: bytes) -> dict[str, Any]:
    """The JSON object in ``payload``, or ``{"error", "raw"}`` when it is not one."""
    try:
        message = json.loads(payload)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        return {"error": f"not JSON: {exc}", "raw": payload.decode("utf-8", "replace")[:200]}
    if not isinstance(message, dict):
        return {"error": "not a JSON object", "raw": payload.decode("utf-8", "replace")[:200]}
    return message


def _num(message: Mapping[str, Any], key: str, fmt: str = "{:8.3f}") -> str:
    value = message.get(key)
    return fmt.format(value) if isinstance(value, int | float) else "       -"


def render(latest: Mapping[str, Mapping[str, Any]], events: list[Mapping[str, Any]]) -> str:
    """The terminal view of the latest message per topic and the recent events."""
    pose = latest.get("pose", {})
    state = latest.get("state", {})
    occupancy = latest.get("elevation", {}).get("occupancy", {})
    lines = [
        f"pose     x {_num(pose, 'x_m')} m  y {_num(pose, 'y_m')} m  "
        f"heading {_num(pose, 'heading_rad')} rad",
        f"state    mode {state.get('mode', '-')}  armed {state.get('armed', '-')}  "
        f"fsm {state.get('fsm_state', '-')}  command {state.get('command', '-')}",
        "grid     (far row on top; # occupied, . free, ? no data)",
    ]
    for row in GRID_ROWS:
        cells = []
        for label in row:
            value = occupancy.get(label)
            cells.append(f"{label}:{'?' if value is None else '#' if value else '.'}")
        lines.append("         " + "  ".join(cells))
    lines.append("events")
    for event in events[-5:]:
        lines.append(f"  [{event.get('severity_name', '?')}] {event.get('message', event)}")
    return "\n".join(lines)


class Watcher:
    """Collects messages handed over from zenoh threads; the main thread does the I/O."""

    def __init__(self, rover_id: str) -> None:
        self.rover_id = rover_id
        self.inbox: queue.Queue[tuple[str, bytes]] = queue.Queue()

    def handler(self, suffix: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            self.inbox.put((suffix, sample.payload.to_bytes()))

        return on_sample


def watch(
    session: zenoh.Session,
    rover_id: str,
    *,
    out: TextIO,
    record: Path | None,
    count: int | None,
    duration_s: float | None,
) -> int:
    """Run until ``count`` messages, ``duration_s`` seconds or Ctrl-C; return messages seen."""
    watcher = Watcher(rover_id)
    suffixes = [f"telemetry/{t}" for t in TELEMETRY_TOPICS] + ["events"]
    subscribers = [
        session.declare_subscriber(rover_key(rover_id, s), watcher.handler(s)) for s in suffixes
    ]
    latest: dict[str, dict[str, Any]] = {}
    events: deque[dict[str, Any]] = deque(maxlen=50)
    seen = 0
    deadline = None if duration_s is None else time.monotonic() + duration_s
    interactive = record is None and out.isatty()
    sink = record.open("a") if record is not None else None
    last_draw = 0.0
    try:
        while (count is None or seen < count) and (deadline is None or time.monotonic() < deadline):
            try:
                suffix, payload = watcher.inbox.get(timeout=0.1)
            except queue.Empty:
                continue
            seen += 1
            message = parse_payload(payload)
            if suffix == "events":
                events.append(message)
            else:
                latest[suffix.removeprefix("telemetry/")] = message
            if sink is not None:
                line = {
                    "key": rover_key(rover_id, suffix),
                    "received_s": time.time(),
                    "message": message,
                }
                sink.write(json.dumps(line) + "\n")
                sink.flush()
            elif interactive and time.monotonic() - last_draw > 0.2:
                out.write("\x1b[H\x1b[2J" + render(latest, list(events)) + "\n")
                out.flush()
                last_draw = time.monotonic()
            elif not interactive:
                out.write(f"{suffix} {json.dumps(message)}\n")
    except KeyboardInterrupt:
        pass
    finally:
        for subscriber in subscribers:
            subscriber.undeclare()
        if sink is not None:
            sink.close()
    return seen


def configure(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """Show a rover's live telemetry (pose, state, 3×3 grid, events) or record it."""
    parser.add_argument("--rover", default="rocky7", help="rover id (default: rocky7)")
    parser.add_argument(
        "-m",
        "--mode",
        choices=("peer", "client"),
        default="peer",
        help="zenoh mode; client to go through a zenoh router",
    )
    parser.add_argument(
        "-e",
        "--connect",
        action="append",
        default=None,
        metavar="ENDPOINT",
        help=f"zenoh endpoint of the pilot or router (default {DEFAULT_CONNECT})",
    )
    parser.add_argument(
        "-l",
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="zenoh endpoint to listen on as well (repeatable), for peers that connect here",
    )
    parser.add_argument(
        "-c",
        "--config",
        "--zenoh-config",
        dest="zenoh_config",
        metavar="FILE",
        default="",
        help="zenoh JSON5 file with this ground tool's credentials (docs/security.md); "
        "--mode and --connect override its mode and endpoints",
    )
    parser.add_argument(
        "--reach-timeout",
        type=float,
        default=REACH_TIMEOUT_S,
        metavar="S",
        help="fail (exit 1) when no zenoh router or peer is reached within S seconds "
        f"(default {REACH_TIMEOUT_S:g})",
    )
    parser.add_argument(
        "--record",
        type=Path,
        metavar="FILE",
        help="FILE.mcap: record the Foxglove view (MCAP); otherwise append every message "
        "as a JSON line to FILE",
    )
    parser.add_argument(
        "--foxglove",
        metavar="[HOST:]PORT",
        help="serve the Foxglove view live over the Foxglove WebSocket protocol "
        f"(host default {VIEW_HOST}; port 0: any free one)",
    )
    parser.add_argument(
        "--can",
        "--bus",
        dest="bus",
        metavar="INTERFACE:CHANNEL",
        help="with --foxglove or an .mcap record: also show this CAN bus's frames, "
        "decoded by the DBC (listen only), e.g. socketcan:can0",
    )
    parser.add_argument(
        "--time-base",
        choices=("wall", "sim"),
        default="wall",
        help="with the Foxglove view: stamp messages when they arrive (wall, a rover) or "
        "with the time they carry (sim, a lockstep simulation)",
    )
    parser.add_argument("--count", type=int, help="stop after this many messages")
    parser.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")

    def run(args: argparse.Namespace) -> int:
        endpoints = tuple(args.connect or [DEFAULT_CONNECT])
        section = ZenohSection(
            mode=args.mode,
            listen=tuple(args.listen),
            connect=endpoints,
            config_file=args.zenoh_config,
        )
        try:
            rover_key(args.rover, "events")
        except ValueError as exc:
            print(f"morca telemetry: {exc}", file=sys.stderr)
            return ExitCode.USAGE
        for flag, endpoint in [("-e", e) for e in endpoints] + [("-l", e) for e in args.listen]:
            if not is_zenoh_endpoint(endpoint):
                print(
                    f"morca telemetry: {flag} {endpoint!r} is not a zenoh endpoint "
                    "(e.g. tcp/127.0.0.1:7447)",
                    file=sys.stderr,
                )
                return ExitCode.USAGE
        if not args.reach_timeout > 0:
            print(
                f"morca telemetry: --reach-timeout {args.reach_timeout:g} must be > 0",
                file=sys.stderr,
            )
            return ExitCode.USAGE
        problems = (
            check_zenoh_file(args.zenoh_config, name="--zenoh-config") if args.zenoh_config else []
        )
        for problem in problems:
            print(f"morca telemetry: {problem}", file=sys.stderr)
        if problems:
            return ExitCode.USAGE
        if args.foxglove is not None or _is_mcap(args.record):
            return _run_view(args, section)
        if args.bus is not None:
            print("morca telemetry: --can needs --foxglove or an .mcap record", file=sys.stderr)
            return ExitCode.USAGE
        session = zenoh.open(session_config(section))
        try:
            if not reached(session, args.reach_timeout):
                print(unreached(section, args.reach_timeout), file=sys.stderr)
                return ExitCode.FAILED
            seen = watch(
                session,
                args.rover,
                out=sys.stdout,
                record=args.record,
                count=args.count,
                duration_s=args.duration,
            )
        finally:
            session.close()
        print(f"morca telemetry: {seen} messages", file=sys.stderr)
        return ExitCode.OK

    return run


def reached(session: zenoh.Session, timeout_s: float) -> bool:
    """True once ``session`` has a zenoh router or peer, within ``timeout_s`` (monotonic)."""
    deadline = time.monotonic() + timeout_s
    while True:
        if any(True for _ in session.info.routers_zid()) or any(
            True for _ in session.info.peers_zid()
        ):
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(REACH_POLL_S)  # polling zenoh's session info, which has no event


def unreached(section: ZenohSection, timeout_s: float) -> str:
    """The one line for a session that reached nobody."""
    return (
        f"morca telemetry: reached no zenoh router or peer at {', '.join(section.connect)} "
        f"within {timeout_s:g} s (is the pilot running, and listening there?)"
    )


VIEW_HOST = "127.0.0.1"
MISSING_VIZ_EXTRA = (
    "morca telemetry: the Foxglove view needs foxglove-sdk, which is not installed here.\n"
    "Install the viz extra:  pip install 'morca[viz]'"
)


def _is_mcap(path: Path | None) -> bool:
    return path is not None and path.suffix.lower() == ".mcap"


def _run_view(args: argparse.Namespace, section: ZenohSection) -> int:
    """The Foxglove view: an MCAP recording and/or the live server (``gateway.viz``)."""
    try:
        from gateway.viz.view import TimeBase  # noqa: PLC0415 (optional: the viz extra)
        from gateway.viz.watch import Listen, WatchOptions, watch_view  # noqa: PLC0415
    except ImportError:
        print(MISSING_VIZ_EXTRA, file=sys.stderr)
        return ExitCode.USAGE
    try:
        listen = Listen.parse(args.foxglove) if args.foxglove is not None else None
        bus = open_bus(BusConfig.parse(args.bus)) if args.bus is not None else None
    except (ValueError, BusConfigError) as exc:
        print(f"morca telemetry: {exc}", file=sys.stderr)
        return ExitCode.USAGE
    record = args.record if _is_mcap(args.record) else None
    if args.record is not None and record is None:
        print("morca telemetry: with --foxglove, --record takes an .mcap file", file=sys.stderr)
        return ExitCode.USAGE

    def ready(port: int | None) -> None:
        if record is not None:
            print(f"morca telemetry: recording to {record}", file=sys.stderr, flush=True)
        if port is not None and listen is not None:
            print(
                f"morca telemetry: Foxglove live view on ws://{listen.host}:{port}",
                file=sys.stderr,
                flush=True,
            )

    session = zenoh.open(session_config(section))
    try:
        if not reached(session, args.reach_timeout):
            print(unreached(section, args.reach_timeout), file=sys.stderr)
            return ExitCode.FAILED
        seen = watch_view(
            session,
            WatchOptions(
                rover_id=args.rover,
                time_base=TimeBase(args.time_base),
                record=record,
                listen=listen,
                bus=bus,
                count=args.count,
                duration_s=args.duration,
            ),
            on_ready=ready,
        )
    finally:
        session.close()
        if bus is not None:
            bus.shutdown()
    print(f"morca telemetry: {seen} messages", file=sys.stderr)
    return ExitCode.OK
