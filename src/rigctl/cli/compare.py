"""``rigctl compare A.mcap B.mcap ... [--json] [--plots DIR]``: several runs' metrics side by side."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rigctl.base.outcome import EXIT_OK


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "compare",
        description="The `rigctl report` metrics of each run side by side, under what each run was (manoeuvre, "
        "scenario, controller, backend); with --plots, the standard plots with every run overlaid (needs the "
        "plots extra: pip install 'rigctl[plots]').",
    )
    p.add_argument("logs", type=Path, nargs="+", metavar="RUN.mcap")
    p.add_argument(
        "--json",
        action="store_true",
        help='print only {"runs": [report, ...]} as JSON on stdout (each with manoeuvre, scenario, controller)',
    )
    p.add_argument("--plots", type=Path, metavar="DIR", help="write overlaid PNG plots into DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigctl.analysis.compare import IDENTITY_KEYS, json_report, run_identity
    from rigctl.analysis.report import build_report, dumps, flat_rows, format_value
    from rigctl.runlog.reader import read_run

    if args.plots:
        from rigctl.cli.plotting import require_matplotlib

        require_matplotlib()
    runs = [read_run(path) for path in args.logs]
    reports = [json_report({**build_report(r), **run_identity(r)}) for r in runs]
    if args.plots:
        from rigctl.cli.plotting import write_plots

        for path in write_plots(runs, args.plots):
            print(f"wrote {path}", file=sys.stderr)
    if args.json:
        print(dumps({"runs": reports}))
        return EXIT_OK
    from rich.table import Table

    from rigctl.base.console import table_console

    rows = [flat_rows(rep) for rep in reports]
    keys: list[str] = list(IDENTITY_KEYS)  # what each run was, first
    for row in rows:
        keys.extend(k for k in row if k not in keys and k != "log")
    table = Table(show_header=True)
    table.add_column("metric")
    for r in runs:
        table.add_column(r.path.stem, justify="right")
    for key in keys:
        table.add_row(key, *(format_value(row.get(key)) for row in rows))
    table_console().print(table)
    return EXIT_OK
