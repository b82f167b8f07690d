"""``morca pilot``: the rover service (run under systemd as ``morca-pilot.service``).

``--param-metadata`` prints the tunables' metadata file (``gateway.param_store``) and
exits. ``--check-config FILE`` validates and exits (0 valid, 78 invalid: one line per problem,
naming the key); the service exits 78 (EX_CONFIG, ``gateway.exit_codes``) on an invalid
configuration too, which its unit does not restart. A valid configuration the service
still cannot start with (a port or endpoint in use, a CAN interface that is not there, an
unreadable signing state file) is one line too, and exit status 1. Under systemd
(``JOURNAL_STREAM`` set) each log line carries its syslog level for the journal.
SIGTERM and SIGINT stop the cycle: the service disarms, brakes the wheels to rest,
commands idle, disables the drives and sends NMT STOP before it exits (``docs/deployment.md``).
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from types import FrameType

import zenoh

from gateway.config import ConfigError, ServiceConfig, load_config
from gateway.exit_codes import ExitCode
from gateway.mavlink.signing import SigningError
from gateway.param_store import metadata_xml
from gateway.pilot_vehicle import PilotVehicle
from gateway.runtime import PilotService, build_pilot

CANNOT_START = (OSError, ValueError, SigningError, zenoh.ZError)
"""What opening the bus and the links raises for a cause outside the program (a port or
endpoint in use, no CAN interface, an unreadable signing state file): one line, exit 1."""


SYSLOG_PRIORITY = {
    logging.CRITICAL: 2,
    logging.ERROR: 3,
    logging.WARNING: 4,
    logging.INFO: 6,
    logging.DEBUG: 7,
}
"""Python's levels as syslog priorities (``<N>`` prefixes, sd-daemon(3))."""


class JournalFormatter(logging.Formatter):
    """``<N>`` in front of every line, so the journal files it at level N
    (``journalctl -p warning`` filters); systemd strips the prefix."""

    def format(self, record: logging.LogRecord) -> str:
        priority = SYSLOG_PRIORITY.get(record.levelno, 6)
        return f"<{priority}>{super().format(record)}"


def configure_logging() -> None:
    """The service's log to stderr: with syslog level prefixes under systemd (which sets
    ``JOURNAL_STREAM`` on the streams it connects to the journal), plain otherwise."""
    handler = logging.StreamHandler(sys.stderr)
    if os.environ.get("JOURNAL_STREAM"):
        handler.setFormatter(JournalFormatter("%(name)s: %(message)s"))
    else:
        handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    logging.basicConfig(level=logging.INFO, handlers=[handler])


CONFIG_FILE_NAME = "pilot.toml"
"""Read from ``$CONFIGURATION_DIRECTORY`` (the unit's ``ConfigurationDirectory=``) when no
``--config`` is given."""


def config_path(args: argparse.Namespace) -> Path | None:
    """``--check-config`` or ``--config``; else ``$CONFIGURATION_DIRECTORY/pilot.toml``
    under systemd; else None (the built-in defaults)."""
    path: Path | None = args.check_config or args.config
    directory = os.environ.get("CONFIGURATION_DIRECTORY", "").split(":")[0]
    if path is None and directory:
        path = Path(directory) / CONFIG_FILE_NAME
    return path


def _load(args: argparse.Namespace) -> ServiceConfig | None:
    try:
        return load_config(config_path(args), overrides=args.set, environ=os.environ)
    except ConfigError as exc:
        for problem in exc.problems:
            print(f"morca pilot: {problem}", file=sys.stderr)
        return None


def configure(parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """Run the rover pilot: CAN, Zenoh and MAVLink links around the MORCA piloting layer."""
    parser.add_argument("--config", type=Path, metavar="FILE", help="TOML configuration file")
    parser.add_argument(
        "--check-config", type=Path, metavar="FILE", help="validate FILE (with any --set) and exit"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a configuration key, e.g. --set can.channel=vcan0",
    )
    parser.add_argument("--max-cycles", type=int, help="stop after this many cycles (tests)")
    parser.add_argument(
        "--param-metadata",
        action="store_true",
        help="print the parameters' metadata (ArduPilot's pdef XML, for MAVProxy) and exit",
    )

    def run(args: argparse.Namespace) -> int:
        config = _load(args)
        if config is None:
            return ExitCode.CONFIG
        if args.check_config is not None:
            print(f"morca pilot: {args.check_config}: configuration is valid")
            return ExitCode.OK
        if args.param_metadata:
            pilot, _mapper = build_pilot(config)
            sys.stdout.write(metadata_xml(PilotVehicle(pilot).parameters()).decode())
            return ExitCode.OK
        configure_logging()
        stop = threading.Event()

        def on_signal(signum: int, _frame: FrameType | None) -> None:
            stop.set()

        signal.signal(signal.SIGTERM, on_signal)
        signal.signal(signal.SIGINT, on_signal)
        try:
            service = PilotService(config)
        except CANNOT_START as exc:
            print(f"morca pilot: cannot start: {exc}", file=sys.stderr)
            return ExitCode.FAILED
        service.run(stop, max_cycles=args.max_cycles)
        return ExitCode.OK

    return run
