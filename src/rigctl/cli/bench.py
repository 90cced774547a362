"""``rigctl bench antiskid``: every anti-skid controller over the bench matrix, against the ideal stop.

Prints a table (rich) to the terminal, or only JSON on stdout with ``--json``; ``--plot FILE`` writes a PNG.
Exit code: 0 when the bench ran and ``default`` (if benched) meets the acceptance in every cell; 1 when
``default`` fails it in any cell (the JSON and table are printed all the same: ``summary.default.pass``);
2 for invalid input. Controllers other than ``default`` never change the exit code.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rigctl.base.outcome import EXIT_INVALID_INPUT, EXIT_OK

EXIT_ACCEPTANCE_FAILED = 1
"""``default`` missed the acceptance (ratio ≤ 1.10 and lock ≤ 0.1 s) in at least one cell."""

DEFAULT_CONTROLLERS = "none,wsp,adhesion-wheelref,default"
QUICK_CONTROLLERS = "wsp,default"
"""``--quick`` without ``--controllers``: the product and the service WSP it is measured against. ``none``
slides for up to 4 × the ideal stop time on the very-low cells (~60 s of CPU on one cell alone) and
``adhesion-wheelref`` is a variant of ``default``: together they were two thirds of --quick's time."""


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("bench")
    sub = p.add_subparsers(dest="bench_command", metavar="BENCH")
    a = sub.add_parser(
        "antiskid",
        help="anti-skid controllers over μ0 × V0 × axle load, drop and patch, demand 8 bar",
        description="Stop distance against the ideal (oracle) stop, wheel-lock time, peak creepage and valve "
        "activity for each controller and cell.",
    )
    a.add_argument(
        "--controllers",
        default=None,
        help=f"comma-separated built-in names, entry points (group rigctl.antiskid), package.module:Class or "
        f"controller YAML files (default {DEFAULT_CONTROLLERS}; with --quick {QUICK_CONTROLLERS})",
    )
    a.add_argument("--json", action="store_true", help="print only JSON on stdout")
    a.add_argument("--plot", metavar="FILE", help="write a PNG of ratio and lock time per cell")
    a.add_argument(
        "--junit",
        metavar="FILE",
        help="write JUnit XML: one testcase per cell × controller, failures carry the cell's figures",
    )
    a.add_argument(
        "--quick",
        action="store_true",
        help="a subset: 6 matrix cells (dry/very low × 50/200 km/h, drop, patch) and the programme's quick cells; "
        f"controllers {QUICK_CONTROLLERS} unless --controllers is given",
    )
    a.add_argument(
        "--plant",
        choices=("stack", "model"),
        default="stack",
        help="stack: full stack in lockstep on the simulated plant (default); model: the fast harness",
    )
    a.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPU count)")
    a.add_argument(
        "--cells",
        default=None,
        metavar="GLOB[,GLOB]",
        help="only the cells whose name matches one of these shell patterns (e.g. 'mu0.07*,drop*')",
    )
    a.add_argument(
        "--set",
        choices=("all", "matrix", "programme"),
        default=None,
        help="today's μ0 × V0 × load matrix, the EN 15595-style programme (sim/scenarios/programme), or both "
        "(default all; with --programme, programme)",
    )
    a.add_argument(
        "--programme",
        metavar="FILE|DIR",
        help="programme cells from this file, or every *.yaml of this folder, instead of the shipped "
        "sim/scenarios/programme (same schema: docs/antiskid.md)",
    )
    a.add_argument(
        "--baseline",
        metavar="OLD.json",
        help="compare with an earlier run's JSON cell by cell: print what got better or worse",
    )
    a.add_argument(
        "--out",
        metavar="FILE",
        help="store this run's JSON here (default logs/bench/antiskid-<UTC time>.json; '-' = do not store)",
    )
    c = a.add_argument_group("campaign (where cells run, results streamed per cell, resume)")
    c.add_argument(
        "--executor",
        choices=("pool", "dask"),
        default="pool",
        help="pool: local worker processes (default); dask: a Dask distributed cluster",
    )
    c.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="the Dask scheduler to submit to (--executor dask; default: a LocalCluster on 127.0.0.1)",
    )
    c.add_argument(
        "--results",
        metavar="FILE.jsonl",
        help="per-cell results, one JSON line as each cell finishes (default logs/bench/antiskid-campaign.jsonl);"
        " failed full-stack cells' logs go to FILE.logs/",
    )
    c.add_argument(
        "--resume",
        action="store_true",
        help="keep the finished cells of --results and run only the missing ones",
    )
    c.add_argument("--parquet", metavar="FILE", help="write the per-cell results as a Parquet table")
    a.set_defaults(func=run)
    from rigctl.cli.bench_faults import add_subparser as add_faults

    add_faults(sub)  # rigctl bench faults: the fault-insertion campaign (its own module)
    p.set_defaults(func=lambda args: _no_bench(p))


def _store(data: dict[str, Any], out: str | None) -> None:
    """Write the run's JSON (so that a later run can take it as ``--baseline``)."""
    if out == "-":
        return
    if out is None:
        import time

        from rigctl.base.paths import logs_dir

        path = logs_dir() / "bench" / f"antiskid-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}.json"
    else:
        path = Path(out)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=2))
    except OSError as exc:
        print(f"rigctl bench antiskid: results not stored in {path}: {exc}", file=sys.stderr)
        return
    print(f"rigctl bench antiskid: results stored in {path}", file=sys.stderr)


def _no_bench(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return EXIT_INVALID_INPUT


def _progress_printer(total: int) -> Any:
    """Per finished cell: a line on stderr (CI logs), or a live bar when stderr is a terminal."""
    if sys.stderr.isatty():
        from rigctl.campaign.progress import ProgressBar

        return ProgressBar(total)

    def line(rec: dict[str, Any], done: int, _total: int) -> None:
        res = rec.get("result") or {}
        ratio, lock = res.get("ratio"), res.get("wheel_lock_s")
        figs = (
            f"ratio {ratio if ratio is not None else float('inf'):6.3f} lock {lock or 0.0:5.2f}s"
            if rec.get("status") == "ok"
            else "CRASHED"
        )
        print(
            f"[{done}/{total}] {rec.get('cell', ''):24s} {rec.get('controller', ''):18s} {figs}",
            file=sys.stderr,
        )

    return line


def _run_campaign(
    args: argparse.Namespace, cells: list[Any], names: list[str], plant: str, progress: Any
) -> Any:
    """The bench as a campaign (``rigctl.campaign.campaign``): None (after saying why) for bad flags."""
    from rigctl.base.errors import ConfigError
    from rigctl.base.paths import logs_dir
    from rigctl.campaign.campaign import cell_jobs, run_campaign

    if args.scheduler and args.executor != "dask":
        print("rigctl bench antiskid: error: --scheduler is for --executor dask", file=sys.stderr)
        return None
    results_path = Path(args.results) if args.results else logs_dir() / "bench" / "antiskid-campaign.jsonl"
    try:
        with _closing(progress):
            return run_campaign(
                cell_jobs(cells, names, plant),
                executor=args.executor,
                scheduler=args.scheduler,
                workers=args.jobs,
                results_path=results_path,
                resume=args.resume,
                logs_dir=results_path.with_suffix(".logs") if plant == "stack" else None,
                progress=progress,
            )
    except ConfigError as exc:
        print(f"rigctl bench antiskid: error: {exc}", file=sys.stderr)
        return None


def _closing(progress: Any) -> Any:
    import contextlib

    return progress if hasattr(progress, "__enter__") else contextlib.nullcontext()


def campaign_json(campaign: Any, args: argparse.Namespace, plant: str) -> dict[str, Any]:
    return {
        "executor": campaign.executor,
        "ran": campaign.ran,
        "resumed": campaign.resumed,
        "errors": len(campaign.errors),
        "results": str(campaign.results_path) if campaign.results_path else None,
        "parquet": args.parquet,
        "logs": str(campaign.results_path.with_suffix(".logs"))
        if plant == "stack" and campaign.results_path
        else None,
    }


def select_cells(cells: list[Any], patterns: str) -> list[Any]:
    """The cells whose name matches any comma-separated shell pattern (in matrix order)."""
    import fnmatch

    pats = [p.strip() for p in patterns.split(",") if p.strip()]
    return [c for c in cells if any(fnmatch.fnmatchcase(c.name, p) for p in pats)]


def run(args: argparse.Namespace) -> int:
    from rigctl.antiskid import check_controller
    from rigctl.base.errors import ConfigError
    from rigctl.campaign.baseline import changes_json, compare, format_changes, load_results
    from rigctl.campaign.bench import bench_cells, results_json

    controllers = args.controllers
    if controllers is None:
        controllers = QUICK_CONTROLLERS if args.quick else DEFAULT_CONTROLLERS
    names = [n.strip() for n in controllers.split(",") if n.strip()]
    if not names:
        print("rigctl bench antiskid: error: unknown controller(s) (none given)", file=sys.stderr)
        return EXIT_INVALID_INPUT
    for n in names:  # built-in, entry point, package.module:Class or controller YAML: fail before any cell
        if n == "reference":  # the bench's causal reference: built per cell from the cell's adhesion
            continue
        try:
            check_controller(n, source="--controllers:")
        except ConfigError as exc:
            print(f"rigctl bench antiskid: error: {exc}", file=sys.stderr)
            return EXIT_INVALID_INPUT
    if args.plot:
        from rigctl.cli.plotting import require_matplotlib

        require_matplotlib("--plot")
    plant = args.plant
    old = load_results(args.baseline) if args.baseline else None  # bad file: exit 2 before the run
    try:
        cells = bench_cells(
            args.set or ("programme" if args.programme else "all"),
            quick=args.quick,
            programme=Path(args.programme) if args.programme else None,
        )
    except ConfigError as exc:  # a programme file of one's own: file, field and rule, exit 2
        print(f"rigctl bench antiskid: error: {exc}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.cells:
        cells = select_cells(cells, args.cells)
        if not cells:
            print(f"rigctl bench antiskid: error: --cells: no cell matches {args.cells!r}", file=sys.stderr)
            return EXIT_INVALID_INPUT
    total = len(cells) * len(names)

    progress = _progress_printer(total)

    campaign = _run_campaign(args, cells, names, plant, progress)
    if campaign is None:
        return EXIT_INVALID_INPUT
    results = campaign.cell_results()
    data = results_json(results, plant)
    data["campaign"] = campaign_json(campaign, args, plant)
    if campaign.errors:
        data["errors"] = [
            {k: e.get(k) for k in ("cell", "controller", "error", "log")} for e in campaign.errors
        ]
        for e in campaign.errors:
            print(
                f"rigctl bench antiskid: {e.get('cell')} × {e.get('controller')} crashed "
                f"(log {e.get('log')}):\n{e.get('error')}",
                file=sys.stderr,
            )
    if args.plot:
        from rigctl.campaign.benchplot import plot_bench

        plot_bench(results, args.plot)
        data["plot"] = args.plot
    changes = None
    if old is not None:
        changes = compare(old, {(r["cell"], r["controller"]): r for r in data["results"]})
        data["baseline"] = {"path": args.baseline, **changes_json(changes)}
    _store(data, args.out)
    if args.junit:
        from rigctl.campaign.results import write_junit

        write_junit(
            args.junit,
            results,
            plant,
            durations_s={
                (r["cell"], r["controller"]): float(r.get("cpu_s") or 0.0) for r in campaign.records
            },
            errors={(e["cell"], e["controller"]): str(e.get("error")) for e in campaign.errors},
        )
        data["junit"] = args.junit
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        from rigctl.campaign.benchplot import print_tables

        print_tables(results, data["summary"], plant)
    if args.parquet:
        from rigctl.campaign.campaign import parquet_rows
        from rigctl.campaign.results import write_parquet

        write_parquet(args.parquet, parquet_rows(campaign.records))
    if changes is not None:
        print(f"against {args.baseline}:", file=sys.stdout if not args.json else sys.stderr)
        print(format_changes(changes), file=sys.stdout if not args.json else sys.stderr)
    verdict = data["summary"].get("default")
    default_crashed = any(e.get("controller") == "default" for e in campaign.errors)
    if default_crashed or (verdict is not None and not verdict["pass"]):
        print("rigctl bench antiskid: `default` fails the acceptance", file=sys.stderr)
        return EXIT_ACCEPTANCE_FAILED
    return EXIT_OK
