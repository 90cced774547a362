"""``rigctl identify RUN.mcap ... [--json]``: which friction law explains the measured adhesion."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from rigctl.base.outcome import EXIT_OK


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from rigctl.analysis.identify import DEFAULT_MIN_CREEPAGE, PAPER_LAWS

    p = subparsers.add_parser(
        "identify",
        description="Fits each friction law (μ0 and a velocity scale free) to the measured adhesion "
        "(adhesion_force_n / normal force) against sliding velocity in full sliding, pooled over the given "
        "runs, and reports the best law (by BIC) with its residuals.",
    )
    p.add_argument("logs", type=Path, nargs="+", metavar="RUN.mcap")
    p.add_argument("--json", action="store_true", help="print only the result as JSON on stdout")
    p.add_argument(
        "--source",
        choices=("measured", "truth"),
        default="measured",
        help="fit the estimator's adhesion (default) or the ground truth's mu (validation)",
    )
    p.add_argument(
        "--min-creepage",
        type=float,
        default=DEFAULT_MIN_CREEPAGE,
        help=f"use samples at or above this creepage (full sliding; default {DEFAULT_MIN_CREEPAGE})",
    )
    p.add_argument(
        "--normal-force-n",
        type=float,
        default=None,
        help="total normal force on the wheelset, if the log does not say",
    )
    p.add_argument(
        "--laws",
        nargs="+",
        default=list(PAPER_LAWS),
        metavar="LAW",
        help=f"laws to fit (default: {' '.join(PAPER_LAWS)})",
    )
    p.add_argument(
        "--allow-antiskid",
        action="store_true",
        help="fit runs braked under anti-skid too (refused by default: their fit picks the wrong law)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigctl.analysis.identify import identify_runs
    from rigctl.analysis.report import dumps
    from rigctl.runlog.reader import read_run

    runs = [read_run(path) for path in args.logs]
    result = identify_runs(
        runs,
        source=args.source,
        min_creepage=args.min_creepage,
        normal_force=args.normal_force_n,
        laws=args.laws,
        allow_antiskid=args.allow_antiskid,
    )
    if args.allow_antiskid:
        from rigctl.analysis.identify import antiskid_of

        if any(antiskid_of(r) for r in runs):
            print(
                "rigctl identify: warning: runs braked under anti-skid: the fitted law is unreliable",
                file=sys.stderr,
            )
    if args.json:
        print(dumps(result.as_dict()))
        return EXIT_OK
    from rich.table import Table

    from rigctl.base.console import table_console

    console = table_console()
    table = Table(
        title=f"friction laws, {result.n_samples} samples, v_slide "
        f"{result.v_min_mps:.3g}–{result.v_max_mps:.3g} m/s (best first)"
    )
    for col in ("law", "μ0", "velocity scale (m/s)", "RMS residual", "max |residual|", "BIC"):
        table.add_column(col, justify="right")
    for f in result.fits:
        scale = "—" if math.isnan(f.velocity_scale_mps) else f"{f.velocity_scale_mps:.4g}"
        table.add_row(
            f.law, f"{f.mu0:.4f}", scale, f"{f.rms_residual:.4f}", f"{f.max_abs_residual:.4f}", f"{f.bic:.1f}"
        )
    console.print(table)
    res = Table(title=f"residuals of {result.best} (measured − law) by sliding velocity")
    for col in ("v from (m/s)", "v to (m/s)", "n", "mean", "RMS"):
        res.add_column(col, justify="right")
    for b in result.residuals:
        res.add_row(
            f"{b.v_lo_mps:.3g}",
            f"{b.v_hi_mps:.3g}",
            str(b.n),
            f"{b.mean_residual:+.4f}",
            f"{b.rms_residual:.4f}",
        )
    console.print(res)
    return EXIT_OK
