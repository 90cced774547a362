"""``rigctl campaign FILE``: any list of manoeuvre × scenario × controller × seed (a campaign file, see
:mod:`rigctl.campaign.spec`), each a lockstep run on the simulated plant, on a local process pool (default)
or a Dask cluster (``--executor dask [--scheduler tcp://HOST:PORT]``; a LocalCluster on 127.0.0.1 without
one).

Results stream back per run as it finishes (a progress bar on a terminal, a line per run otherwise) and are
written at once, one JSON line each, to ``--results`` (default ``logs/campaigns/NAME.jsonl``): a campaign
that is killed keeps every finished run, and ``--resume`` runs only the missing ones. The logs of runs that
did not end ``ok`` are kept beside it (``NAME.logs/``). ``--parquet FILE`` writes the per-run table for
DuckDB or polars. Exit code: 0 when every run ended ``ok``, 1 when one did not (or crashed), 2 for invalid
input (a campaign file's errors name the file, the field and the rule).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rigctl.base.outcome import EXIT_INVALID_INPUT, EXIT_OK
from rigctl.cli.common import add_rig_option

EXIT_RUN_FAILED = 1


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("campaign", description=__doc__)
    p.add_argument("file", type=Path, metavar="FILE", help="the campaign file (YAML)")
    p.add_argument("--executor", choices=("pool", "dask"), default="pool", help="where the runs go")
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="the Dask scheduler to submit to (--executor dask; default: a LocalCluster on 127.0.0.1)",
    )
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: CPU count)")
    p.add_argument(
        "--results",
        metavar="FILE.jsonl",
        help="per-run results, one JSON line as each run finishes (default logs/campaigns/NAME.jsonl)",
    )
    p.add_argument(
        "--resume", action="store_true", help="keep the finished runs of --results, run only the missing ones"
    )
    p.add_argument("--parquet", metavar="FILE", help="write the per-run results as a Parquet table")
    p.add_argument("--json", action="store_true", help="print only JSON on stdout")
    add_rig_option(p)  # every worker's runs use it (main() exports RIGCTL_RIG before they start)
    p.set_defaults(func=run)


def _label(rec: dict[str, Any]) -> str:
    m = Path(str(rec.get("manoeuvre", ""))).stem
    sc = Path(str(rec.get("scenario"))).stem if rec.get("scenario") else "dry"
    return f"{m} × {sc} × {rec.get('controller') or '(own)'} × seed {rec.get('seed', 0)}"


def _progress(total: int) -> Any:
    """Per finished run: a line on stderr (CI logs), or a live bar when stderr is a terminal."""
    if sys.stderr.isatty():
        from rigctl.campaign.progress import ProgressBar

        return ProgressBar(total)

    def line(rec: dict[str, Any], done: int, _total: int) -> None:
        res = rec.get("result") or {}
        what = res.get("result", "?") if rec.get("status") == "ok" else "CRASHED"
        print(f"[{done}/{total}] {_label(rec)}: {what}", file=sys.stderr)

    return line


def run(args: argparse.Namespace) -> int:
    import contextlib

    from rigctl.base.errors import ConfigError
    from rigctl.base.paths import logs_dir
    from rigctl.campaign.campaign import parquet_rows, run_campaign
    from rigctl.campaign.spec import load_campaign

    if args.scheduler and args.executor != "dask":
        print("rigctl campaign: error: --scheduler is for --executor dask", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.jobs is not None and args.jobs < 1:
        print(f"rigctl campaign: error: --jobs: must be ≥ 1 (got {args.jobs})", file=sys.stderr)
        return EXIT_INVALID_INPUT
    campaign = load_campaign(args.file)  # ConfigError: exit 2 naming file, field, rule (cli.main)
    results = Path(args.results) if args.results else logs_dir() / "campaigns" / f"{campaign.name}.jsonl"
    progress = _progress(len(campaign.jobs))
    try:
        with progress if hasattr(progress, "__enter__") else contextlib.nullcontext():
            res = run_campaign(
                campaign.jobs,
                executor=args.executor,
                scheduler=args.scheduler,
                workers=args.jobs,
                results_path=results,
                resume=args.resume,
                logs_dir=results.with_suffix(".logs"),
                progress=progress,
            )
    except ConfigError as exc:
        print(f"rigctl campaign: error: {exc}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.parquet:
        from rigctl.campaign.results import write_parquet

        write_parquet(args.parquet, parquet_rows(res.records))
    failed = [r for r in res.records if r["status"] != "ok" or not r.get("pass")]
    data = {
        "campaign": campaign.name,
        "file": str(args.file),
        "runs": len(res.records),
        "ran": res.ran,
        "resumed": res.resumed,
        "ok": len(res.records) - len(failed),
        "failed": len(failed),
        "executor": res.executor,
        "results": str(results),
        "parquet": args.parquet,
        "cpu_s": res.cpu_s,
        "wall_s": res.wall_s,
        "records": res.records,
    }
    if args.json:
        print(json.dumps(data, indent=2, default=str))
    else:
        for r in res.records:
            s = r.get("result") or {}
            what = s.get("result", "?") if r["status"] == "ok" else "CRASHED"
            extra = (
                f"  stop {s.get('s_stop_m')} m  lock {s.get('wheel_lock_s')} s" if r["status"] == "ok" else ""
            )
            cause = f"  ({s.get('cause')})" if s.get("cause") else ""
            print(f"{_label(r)}: {what}{extra}{cause}")
        print(
            f"{data['ok']} of {data['runs']} ok ({res.ran} ran, {res.resumed} resumed) on {res.executor}; "
            f"results {results}"
        )
    for r in res.records:
        if r["status"] != "ok":
            print(
                f"rigctl campaign: {_label(r)} crashed (log {r.get('log')}):\n{r.get('error')}",
                file=sys.stderr,
            )
    return EXIT_RUN_FAILED if failed else EXIT_OK
