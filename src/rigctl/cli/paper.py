"""``rigctl paper``: every table of the paper reproduced by the model, paper value beside model value.

Errors are model vs paper in %; a sliding threshold is compared with the bracket Table 3 gives (0 inside).
Withheld rows (Table 5 at μ0 0.2 and 0.14, Table 6 at 128 and 180 kg) print the model's prediction only.
The last column says what each row is held to by the acceptance criteria (blank: informative).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from rigctl.base.outcome import EXIT_INVALID_INPUT, EXIT_OK
from rigctl.cli.common import add_rig_option
from rigctl.config import load_rig_config
from rigctl.model.paper import PaperTable, reproduce


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "paper",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--table", type=int, choices=range(1, 7), metavar="1..6", help="only this table")
    add_rig_option(p)
    p.add_argument("--json", action="store_true", help="print only the JSON result on stdout")
    p.set_defaults(func=run)


def _fmt(x: float | None, unit: str = "") -> str:
    if x is None:
        return ""
    a = abs(x)
    if a >= 100:
        return f"{x:.1f}"
    if a >= 10:
        return f"{x:.2f}"
    if a >= 1:
        return f"{x:.3f}"
    return f"{x:.4f}"


def _err_style(err: float | None, limit: float | None) -> str:
    if err is None:
        return "dim"
    if limit is None:
        return "dim"
    return "green" if abs(err) <= limit else "bold red"


def _limit(acceptance: str | None) -> float | None:
    if acceptance and acceptance.endswith("%"):
        return float(acceptance.rstrip(" %"))
    if acceptance == "reproduced":
        return 5.0
    return None


def _render(tables: list[PaperTable], elapsed_s: float) -> None:
    from rich.table import Table
    from rich.text import Text

    from rigctl.base.console import table_console

    console = table_console()
    for t in tables:
        names = []
        for r in t.rows:
            for cell in r.cells:
                if (cell.name, cell.unit) not in names:
                    names.append((cell.name, cell.unit))
        grid = Table(
            title=t.title, title_justify="left", header_style="bold", show_lines=False, pad_edge=False
        )
        grid.add_column("row", no_wrap=True)
        for name, unit in names:
            label = f"{name} [{unit}]" if unit else name
            grid.add_column(f"{label}\npaper", justify="right")
            grid.add_column("\nmodel", justify="right")
            grid.add_column("\nerr %", justify="right")
        grid.add_column("held to", justify="center")
        grid.add_column("note", style="dim")
        for r in t.rows:
            cells: list[Text | str] = [Text(r.label, style="italic" if r.withheld else "")]
            by = {(c.name, c.unit): c for c in r.cells}
            lim = _limit(r.acceptance)
            for key in names:
                found = by.get(key)
                if found is None:
                    cells += ["", "", ""]
                    continue
                c = found
                if c.paper_range is not None:
                    paper = f"{_fmt(c.paper_range[0])}–{_fmt(c.paper_range[1])}"
                elif r.withheld:
                    paper = "withheld"
                else:
                    paper = _fmt(c.paper)
                err = c.err_pct
                cells += [
                    Text(paper, style="dim" if r.withheld else ""),
                    Text(_fmt(c.model), style="bold cyan" if r.withheld else ""),
                    Text("" if err is None else f"{err:+.2f}", style=_err_style(err, lim)),
                ]
            cells += [r.acceptance or "", r.note]
            grid.add_row(*cells)
        console.print(grid)
        for note in t.notes:
            console.print(f"  [dim]{note}[/dim]")
        console.print()
    console.print(f"[dim]model evaluated in {elapsed_s:.2f} s[/dim]")


def run(args: argparse.Namespace) -> int:
    params = load_rig_config(args.rig).plant
    t0 = time.perf_counter()
    try:
        tables = reproduce(params, [args.table] if args.table else None)
    except ValueError as exc:
        print(f"rigctl paper: error: {exc}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    elapsed = time.perf_counter() - t0
    if args.json:
        print(json.dumps({"tables": [t.as_json() for t in tables], "elapsed_s": elapsed}))
        return EXIT_OK
    _render(tables, elapsed)
    return EXIT_OK
