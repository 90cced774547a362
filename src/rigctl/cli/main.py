"""Entry point of the ``rigctl`` command: the subcommand table, and the dispatch.

Why a table and lazy imports: ``rigctl --help`` must be instant (no numpy, scipy, cantools, rerun or
matplotlib), so the top-level parser is built from :data:`SUBCOMMANDS` alone and only the module of the
command being run is imported (its ``add_parser`` builds its own parser). Registration is explicit: a name
in the table whose module is missing fails loudly (``tests/test_cli_main.py`` builds every parser), never a
silently absent command. Adding a command: one module in ``rigctl/cli/`` and one row here.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import import_module
from typing import Any

from rigctl import __version__
from rigctl.base.errors import RigctlError
from rigctl.base.outcome import EXIT_ABORTED, EXIT_INVALID_INPUT
from rigctl.base.paths import ENV_RIG, set_rig


@dataclass(frozen=True)
class Subcommand:
    name: str
    help: str
    module: str = ""
    """Module under ``rigctl.cli`` (default: the name)."""

    @property
    def module_name(self) -> str:
        return f"rigctl.cli.{self.module or self.name}"


# Order is the order of ``rigctl --help``.
SUBCOMMANDS: tuple[Subcommand, ...] = (
    Subcommand("run", "run a braking manoeuvre (simulated plant unless --backend can)"),
    Subcommand("sim", "run the simulated plant on a CAN bus (wall clock), for another process to drive"),
    Subcommand("check", "check every node: present, at its DBC rate, plausible values"),
    Subcommand("reset", "clear a latched e-stop (the rig must stand still: roller encoder and drive agree)"),
    Subcommand("calibrate", "calibrate the force beam or the valve"),
    Subcommand("monitor", "live decoded view of the CAN bus"),
    Subcommand("init", "write a rig folder (rig config, calibration, manoeuvres) to start from"),
    Subcommand("model", "the physical model offline: a braking manoeuvre, or the optimal adhesion"),
    Subcommand("paper", "reproduce the paper's tables with the model (paper vs model, %% error)"),
    Subcommand("bench", "benches of the control software (anti-skid, fault insertion)"),
    Subcommand(
        "campaign", "a campaign file's manoeuvre × scenario × controller × seed runs, on a pool or Dask"
    ),
    Subcommand("runs", "the run summaries of a log folder as one table (Parquet)"),
    Subcommand("report", "metrics of a run recomputed from its MCAP log, plots, CSV"),
    Subcommand("compare", "metrics of several runs side by side, plots overlaid"),
    Subcommand("identify", "fit each friction law to the measured adhesion against sliding velocity"),
    Subcommand("export", "a run log's CAN frames as candump .log, .asc, .blf or .mf4"),
    Subcommand("view", "open a run log in Rerun with the live view's dashboard"),
)
BY_NAME = {c.name: c for c in SUBCOMMANDS}

EPILOG = """\
The rig: --rig DIR (or RIGCTL_RIG=DIR) names your rig folder (rig.yaml, calibration.yaml, manoeuvres/),
made with `rigctl init DIR`; without it the shipped defaults are used. Manoeuvres and scenarios are given
by path or by name (`rigctl run paper-100kmh-12t --scenario wet`).
Backend: run, check and calibrate use the simulated plant unless --backend can (or RIGCTL_BACKEND=can,
which the rig PC sets). Exit codes: 0 ok, 1 fault / check failed, 2 invalid input, 3 aborted.
"""


_ROLE = re.compile(r":(?:func|class|meth|mod|attr|data|obj):`~?([^`]+)`")


def plain_text(text: str) -> str:
    """A docstring as terminal help: reStructuredText's ``literal`` and :role:`target` as `literal`."""
    return _ROLE.sub(lambda m: f"`{m.group(1).rsplit('.', 1)[-1]}`", text).replace("``", "`")


class _HelpFromTable:
    """The subparsers action, handing each command's one-line help from the table (its one home) and its
    description (often the module's docstring) as plain text."""

    def __init__(self, action: Any) -> None:
        self._action = action
        self.parsers: dict[str, argparse.ArgumentParser] = {}

    def add_parser(self, name: str, **kw: Any) -> argparse.ArgumentParser:
        kw.setdefault("help", BY_NAME[name].help if name in BY_NAME else None)
        if not kw.get("description") and kw["help"]:  # at least the one line, never an empty page
            kw["description"] = str(kw["help"]).replace("%%", "%")
        if kw.get("description"):
            kw["description"] = plain_text(kw["description"])
        sub: argparse.ArgumentParser = self._action.add_parser(name, **kw)
        self.parsers[name] = sub
        return sub


class _Parser(argparse.ArgumentParser):
    """The top-level parser, knowing its commands' parsers so that a stray argument is reported by the
    command it was given to (its usage line, not rigctl's)."""

    commands: dict[str, argparse.ArgumentParser]

    def parse_args(self, args: Sequence[str] | None = None, namespace: Any = None) -> Any:  # type: ignore[override]
        parsed, extra = self.parse_known_args(args, namespace)
        if extra:
            owner = self.commands.get(getattr(parsed, "command", None) or "", self)
            owner.error("unrecognized arguments: " + " ".join(extra))
        return parsed


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand named on the command line (the first non-option word), if it is one."""
    for word in argv:
        if word == "--":
            return None
        if not word.startswith("-"):
            return word if word in BY_NAME else None
    return None


def build_parser(argv: Sequence[str] | None = None, *, full: bool = False) -> argparse.ArgumentParser:
    """The parser; the chosen command's module (every module with ``full``) adds its own sub-parser, the
    others are listed by name and help only."""
    parser = _Parser(
        prog="rigctl",
        description="Control software of the 1:5 scale braking roller rig.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"rigctl {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = _chosen(sys.argv[1:] if argv is None else argv)
    table = _HelpFromTable(subparsers)
    parser.commands = table.parsers
    for cmd in SUBCOMMANDS:
        if full or cmd.name == chosen:
            import_module(cmd.module_name).add_parser(table)
        else:
            subparsers.add_parser(cmd.name, help=cmd.help, add_help=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_INVALID_INPUT
    rig = getattr(args, "rig", None)
    old_env = os.environ.get(ENV_RIG)
    if rig is not None:
        set_rig(rig)
        os.environ[ENV_RIG] = str(rig.resolve())  # worker processes (bench --jobs) see the same rig
    try:
        return int(args.func(args))
    except RigctlError as exc:
        print(f"rigctl {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    except KeyboardInterrupt:
        print(f"rigctl {args.command}: interrupted", file=sys.stderr)
        return EXIT_ABORTED
    finally:
        if rig is not None:  # main() called in-process (tests) leaves nothing behind
            set_rig(None)
            if old_env is None:
                os.environ.pop(ENV_RIG, None)
            else:
                os.environ[ENV_RIG] = old_env


if __name__ == "__main__":
    raise SystemExit(main())
