"""``rigctl runs LOGDIR [--parquet FILE] [--json]``: the run summaries of a log folder as one table.

One row per MCAP log under LOGDIR (recursively): the summary ``rigctl run --json`` printed (nested keys
dotted), the run's backend, clock, seed and controller, and the versions of rigctl and its libraries — for
trend analysis across controller versions with DuckDB (``SELECT * FROM 'runs.parquet'``) or polars
(``pl.read_parquet``). Exit code 0, or 2 when LOGDIR is not a folder or holds no run log.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Literal

from rigctl.base.outcome import EXIT_INVALID_INPUT, EXIT_OK


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "runs",
        help="the run summaries of a log folder as one table (Parquet)",
        description="Collect the summary of every run log (*.mcap) under LOGDIR into one table.",
    )
    p.add_argument("log_dir", type=Path, metavar="LOGDIR", help="folder of run logs (searched recursively)")
    p.add_argument("--parquet", metavar="FILE", help="write the table as Parquet (DuckDB, polars, pandas)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigctl.campaign.results import collect_runs, write_parquet

    rows = collect_runs(args.log_dir)
    if not rows:
        print(f"rigctl runs: error: no run log (*.mcap) under {args.log_dir}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.parquet:
        write_parquet(args.parquet, rows)
        print(f"rigctl runs: {len(rows)} runs → {args.parquet}", file=sys.stderr)
    if args.json:
        print(json.dumps(rows, default=str))
    elif not args.parquet:
        print_runs(rows)
    return EXIT_OK


# what an operator scans a folder of runs for (key, title, justify: text left, figures right); the Parquet
# and the JSON carry every column
TABLE_COLUMNS: tuple[tuple[str, str, Literal["left", "right"]], ...] = (
    ("file", "log", "left"),
    ("manoeuvre", "manoeuvre", "left"),
    ("controller", "controller", "left"),
    ("result", "result", "left"),
    ("v0_actual_kmh", "V0 km/h", "right"),
    ("s_stop_m", "s_stop m", "right"),
    ("s_stop_norm_m", "s_stop_norm m", "right"),
    ("wheel_lock_s", "lock s", "right"),
    ("cause", "cause", "left"),
)


def print_runs(rows: list[dict[str, Any]]) -> None:
    from rich.table import Table

    from rigctl.analysis.report import format_value
    from rigctl.base.console import table_console

    table = Table(show_header=True)
    for _, title, justify in TABLE_COLUMNS:
        table.add_column(title, justify=justify)
    for r in rows:
        cells = {key: r.get(key) for key, _, _ in TABLE_COLUMNS}
        if "error" in r:  # a log that could not be read at all says why in `error`
            cells["result"], cells["cause"] = "unreadable", r["error"]
        table.add_row(*(format_value(value) for value in cells.values()))
    table_console().print(table)
