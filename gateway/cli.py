"""The ``morca`` command.

Subcommands are found through the ``morca.commands`` entry point group, so this module
never imports upward (DESIGN §2): the plant's ``sim`` and ``demo`` are registered by
``vcan_sim`` and are simply absent, with a clear message, when the sim extra is not
installed. An entry point names a function ``configure(parser) -> run`` that adds the
subcommand's arguments to ``parser`` and returns the function that runs it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from importlib.metadata import PackageNotFoundError, entry_points, version

from gateway.exit_codes import ExitCode

Run = Callable[[argparse.Namespace], int]
Configure = Callable[[argparse.ArgumentParser], Run]

GROUP = "morca.commands"


def _unavailable(name: str, exc: Exception) -> Configure:
    """A stand-in for a subcommand whose module cannot be imported: it says why."""
    reason = f"{type(exc).__name__}: {exc}"

    def configure(parser: argparse.ArgumentParser) -> Run:
        def run(_args: argparse.Namespace) -> int:
            print(f"morca {name}: unavailable in this installation ({reason})", file=sys.stderr)
            return ExitCode.FAILED

        return run

    configure.__doc__ = f"(unavailable: {reason})"
    return configure


def _version() -> str:
    """The installed distribution's version."""
    try:
        return version("morca")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subparser per installed subcommand."""
    parser = argparse.ArgumentParser(
        prog="morca", description="Fuzzy reactive piloting for planetary micro-rovers."
    )
    parser.add_argument("--version", action="version", version=f"morca {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        try:
            configure: Configure = ep.load()
        except Exception as exc:  # a broken plugin must not take morca pilot down with it
            configure = _unavailable(ep.name, exc)
        summary = (configure.__doc__ or "").strip().split("\n")[0] or None
        sp = sub.add_parser(ep.name, help=summary, description=summary)
        sp.set_defaults(_run=configure(sp))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script ``morca``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    run: Run = args._run
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
