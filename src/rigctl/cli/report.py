"""``rigctl report RUN.mcap [--json] [--plots DIR] [--csv FILE]``: a run's summary recomputed from its log."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rigctl.base.outcome import EXIT_OK


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "report",
        description="The run summary's metrics recomputed from the log (same keys as `rigctl run --json`), "
        "plus adhesion_utilisation where the log has ground truth (/sim/truth).",
    )
    p.add_argument(
        "log", type=Path, metavar="RUN.mcap", help="a run log (a truncated one is read as far as it goes)"
    )
    p.add_argument("--json", action="store_true", help="print only the report as JSON on stdout")
    p.add_argument(
        "--plots",
        type=Path,
        metavar="DIR",
        help="write PNG plots into DIR (needs: pip install 'rigctl[plots]')",
    )
    p.add_argument("--csv", type=Path, metavar="FILE", help="write /rig/state as CSV to FILE")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigctl.analysis.compare import json_report, run_identity
    from rigctl.analysis.metrics import METRIC_FIELDS
    from rigctl.analysis.report import build_report, dumps, flat_rows, format_value, write_state_csv
    from rigctl.runlog.reader import read_run

    if args.plots:
        from rigctl.cli.plotting import require_matplotlib

        require_matplotlib()
    # the metrics need a few columns; the CSV and the plots want them all
    log = read_run(args.log, fields=None if args.csv or args.plots else METRIC_FIELDS)
    if log.truncated:
        print(
            f"rigctl report: {args.log} ends early (run killed?); read up to the last complete chunk",
            file=sys.stderr,
        )
    report = json_report({**build_report(log), "scenario": run_identity(log)["scenario"]})
    if args.csv:
        write_state_csv(log, args.csv)
        print(f"wrote {args.csv}", file=sys.stderr)
    if args.plots:
        from rigctl.cli.plotting import write_plots

        for path in write_plots([log], args.plots):
            print(f"wrote {path}", file=sys.stderr)
    if args.json:
        print(dumps(report))
        return EXIT_OK
    from rich.table import Table

    from rigctl.base.console import table_console

    table = Table(title=str(args.log), show_header=True)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key, value in flat_rows(report).items():
        table.add_row(key, format_value(value))
    table_console().print(table)
    return EXIT_OK
