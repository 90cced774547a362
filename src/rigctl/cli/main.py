"""Entry point of the ``rigctl`` command: collects the subcommand modules and dispatches."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from rigctl import __version__
from rigctl.base.errors import RigctlError
from rigctl.base.outcome import EXIT_INVALID_INPUT

# Order is the order of ``rigctl --help``. A module that is not there yet is skipped.
SUBCOMMANDS = [
    "run",
    "sim",
    "check",
    "reset",
    "calibrate",
    "monitor",
    "model",
    "paper",
    "bench",
    "runs",
    "report",
    "compare",
    "identify",
    "view",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rigctl",
        description="Control software of the 1:5 scale braking roller rig.",
    )
    parser.add_argument("--version", action="version", version=f"rigctl {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMANDS:
        modname = f"rigctl.cli.{name}"
        try:
            module = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue
            raise
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_INVALID_INPUT
    try:
        return int(args.func(args))
    except RigctlError as exc:
        print(f"rigctl {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    except KeyboardInterrupt:
        from rigctl.base.outcome import EXIT_ABORTED

        print(f"rigctl {args.command}: interrupted", file=sys.stderr)
        return EXIT_ABORTED


if __name__ == "__main__":
    raise SystemExit(main())
