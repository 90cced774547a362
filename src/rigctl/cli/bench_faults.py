"""``rigctl bench faults``: the fault-insertion campaign (every fault kind and pairs × every phase × dry and
μ0 0.07, full stack in lockstep), judged from the simulated plant's ground truth.

Prints one row per cell (rich table) and a summary to the terminal, or only JSON on stdout with ``--json``
(``--json FILE`` writes it to FILE and prints the table); ``--markdown FILE`` writes the generated section
"Fault-insertion campaign" into FILE (docs/safety.md). Exit code: 0 when every cell is safe, 1 when any cell
is unsafe (the table and JSON are written all the same), 2 for invalid input, 3 when stopped (Ctrl-C,
SIGTERM): the cells that finished are reported all the same, marked ``interrupted``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import signal
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rigctl.base.outcome import EXIT_ABORTED, EXIT_INVALID_INPUT, EXIT_OK

if TYPE_CHECKING:
    from rigctl.sim.scenario import Scenario

EXIT_UNSAFE = 1
"""At least one campaign cell is unsafe."""


def add_subparser(sub: Any) -> None:
    """Register ``faults`` under ``rigctl bench``."""
    from rigctl.campaign.faults import DEFAULT_MAX_CPU_S, DEFAULT_MAX_SIM_S

    f = sub.add_parser(
        "faults",
        help="fault-insertion campaign: every fault kind and pairs × phase × dry/μ0 0.07, judged from the truth",
        description="Each cell runs a short manoeuvre (50 km/h) on the full stack in lockstep with one fault "
        "(or a pair) started in one phase, and reports detection cycles after the sensor's timeout, safe-stop "
        "time, true wheel lock, rest confirmed, the true roller speed at let-go, the trip's kind and cause, and "
        "the CPU time. Exit 1 if any cell is unsafe (docs/safety.md, 'Fault-insertion campaign').",
    )
    f.add_argument(
        "--json",
        nargs="?",
        const="-",
        metavar="FILE",
        help="write JSON to FILE (table still printed); without FILE print only JSON on stdout",
    )
    f.add_argument(
        "--quick", action="store_true", help="a subset: 5 single faults and 2 pairs × spin-up, brake"
    )
    f.add_argument("--jobs", type=int, default=None, help="worker processes (default: half the CPUs, ≥ 1)")
    f.add_argument(
        "--filter", metavar="TEXT", help="only cells whose name contains TEXT (e.g. 'stuck_valve')"
    )
    f.add_argument("--markdown", metavar="FILE", help="write the generated campaign section into FILE")
    f.add_argument(
        "--max-sim-s",
        type=float,
        default=DEFAULT_MAX_SIM_S,
        help="simulated-time cap per cell (reported hung)",
    )
    f.add_argument(
        "--max-cpu-s", type=float, default=DEFAULT_MAX_CPU_S, help="CPU-time cap per cell (reported hung)"
    )
    f.add_argument(
        "--mu0",
        metavar="LIST",
        help="comma-separated adhesion levels instead of the stored matrix's 0.4,0.07 (e.g. 0.02,0.03)",
    )
    f.add_argument("--v0-kmh", type=float, default=None, help="the manoeuvre's V0 (default 50 km/h)")
    f.add_argument("--axle-load-t", type=float, default=None, help="the manoeuvre's axle load (default 12 t)")
    f.add_argument(
        "--rail",
        metavar="SCENARIO",
        help="brake every cell on this scenario's adhesion (its changes and profiles along the roller "
        "distance, e.g. fluctuating-adhesion; the cell's μ0 outside them; a scenario with faults is refused: "
        "the campaign places its own)",
    )
    f.add_argument(
        "--valve-factor",
        type=float,
        default=1.0,
        metavar="F",
        help="the valve's lag and dead time × F in the simulated plant and in the rig config (a valve 2× "
        "slower or faster than nominal, calibrated as such: the anti-skid bench's valve variants; default 1)",
    )
    f.add_argument("--seed", type=int, default=0, help="plant noise seed")
    f.add_argument("--nice", type=int, default=10, help="niceness of the worker processes (default 10)")
    f.add_argument(
        "--from-json",
        metavar="FILE",
        nargs="+",
        help="render (table, --markdown, exit code) the results of earlier --json FILEs without running "
        "(several files, e.g. the chunks of a campaign split by --filter, are merged; a later file's cell "
        "replaces an earlier one's)",
    )
    f.add_argument(
        "--resume",
        action="store_true",
        help="with --json FILE: keep the cells FILE already holds and run only the others; FILE is rewritten "
        "after every cell, so a stopped or killed campaign loses at most the cells in progress",
    )
    f.set_defaults(func=run)


def _commit() -> str:
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty", "--abbrev=7"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


def _fmt(x: float | None, spec: str = ".2f") -> str:
    if x is None:
        return "—"
    return format(0.0 if abs(x) < 0.005 else x, spec)  # no "-0.00" for a roller at rest


def print_table(results: list[Any], summary: dict[str, Any]) -> None:
    from rich.table import Table

    from rigctl.base.console import table_console

    console = table_console()  # a file or a pipe: one line per cell, not a wrapped column of words
    table = Table(title="fault-insertion campaign (truth from the simulated plant)")
    for col in (
        "fault case",
        "phase",
        "μ0",
        "det cyc",
        "safe stop s",
        "lock s",
        "rest",
        "v let-go",
        "trip",
        "cpu s",
        "verdict",
    ):
        table.add_column(
            col, justify="left" if col in ("fault case", "phase", "trip", "verdict") else "right"
        )
    last = None
    for r in results:
        ok = r.safe
        trip = r.error or " ".join(x for x in (r.trip_kind, r.cause) if x) or "—"
        table.add_row(
            r.case if r.case != last else "",
            r.phase,
            f"{r.mu0:g}",
            _fmt(r.detection_cycles, "+.1f"),
            _fmt(r.safe_stop_s),
            f"{r.wheel_lock_s:.2f}",
            "—" if r.rest_confirmed is None else ("yes" if r.rest_confirmed else "no"),
            _fmt(r.letgo_roller_mps),
            trip[:48],
            f"{r.cpu_s:.1f}",
            "[green]safe[/green]" if ok else f"[red]{'; '.join(r.problems)[:60]}[/red]",
        )
        last = r.case
    console.print(table)
    console.print(
        f"{summary['cells']} cells: {summary['safe']} safe, {summary['unsafe']} unsafe "
        f"({summary['errors']} errors/hangs); worst detection {_fmt(summary['worst_detection_cycles'], '+.1f')} "
        f"cycles after the timeout, worst lock {_fmt(summary['worst_wheel_lock_s'])} s, worst let-go "
        f"{_fmt(summary['worst_letgo_roller_mps'])} m/s; CPU {summary['cpu_total_s']:.0f} s total, "
        f"{summary['cpu_mean_s']:.2f} s mean, {summary['cpu_max_s']:.2f} s max per cell"
    )


def _conditions(args: argparse.Namespace) -> tuple[tuple[float, ...], float, float] | None:
    """(μ0s, V0, axle load) of the cells, each the stored matrix's unless given; None after an error."""
    import math

    from rigctl.campaign.faults import AXLE_LOAD_T, MU0S, V0_KMH

    mus: tuple[float, ...] = MU0S
    if args.mu0:
        try:
            mus = tuple(float(x) for x in args.mu0.split(","))
        except ValueError:
            mus = ()
        if not mus or not all(0.0 < m <= 1.0 for m in mus):
            print(f"rigctl bench faults: error: --mu0: {args.mu0!r}: numbers in (0, 1]", file=sys.stderr)
            return None
    v0 = V0_KMH if args.v0_kmh is None else args.v0_kmh
    load = AXLE_LOAD_T if args.axle_load_t is None else args.axle_load_t
    for flag, x in (("--v0-kmh", v0), ("--axle-load-t", load)):
        if not (math.isfinite(x) and x > 0.0):
            print(f"rigctl bench faults: error: {flag}: must be positive", file=sys.stderr)
            return None
    return mus, v0, load


def run(args: argparse.Namespace) -> int:
    from rigctl.campaign.faults import campaign_matrix, execution_order, run_campaign

    if args.jobs is not None and args.jobs < 1:
        print("rigctl bench faults: error: --jobs: must be at least 1", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.max_sim_s <= 0 or args.max_cpu_s <= 0:
        print("rigctl bench faults: error: --max-sim-s/--max-cpu-s: must be positive", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.from_json:
        merged: dict[str, Any] = {}
        metas: list[dict[str, Any]] = []
        for name in args.from_json:
            loaded = _load_results(name, "--from-json")
            if loaded is None:
                return EXIT_INVALID_INPUT
            rows, meta_i = loaded
            metas.append(meta_i)
            merged.update((r.cell, r) for r in rows)
        meta_m = _merge_meta(metas)
        if len(metas) > 1:
            from rigctl.campaign.faults import campaign_matrix

            full = len(campaign_matrix())
            meta_m["interrupted"] = f"{len(merged)} of {full} cells" if len(merged) < full else None
        return _report(args, _matrix_order(list(merged.values())), meta_m)
    if args.resume and (not args.json or args.json == "-"):
        print("rigctl bench faults: error: --resume: needs --json FILE", file=sys.stderr)
        return EXIT_INVALID_INPUT
    conditions = _conditions(args)
    if conditions is None:
        return EXIT_INVALID_INPUT
    import math

    if not (math.isfinite(args.valve_factor) and 0.1 <= args.valve_factor <= 10.0):
        print("rigctl bench faults: error: --valve-factor: a number in [0.1, 10]", file=sys.stderr)
        return EXIT_INVALID_INPUT
    try:
        rail = _rail(args.rail)
    except ValueError as exc:
        print(f"rigctl bench faults: error: --rail: {exc}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    rail_name = Path(args.rail).stem if args.rail else ""
    cells = campaign_matrix(args.quick, *conditions, rail=rail, rail_name=rail_name)
    if args.filter:
        cells = [c for c in cells if args.filter in c.name]
        if not cells:
            print(f"rigctl bench faults: error: --filter: no cell matches {args.filter!r}", file=sys.stderr)
            return EXIT_INVALID_INPUT
    total = len(cells)
    done = [0]
    finished: dict[str, Any] = {}
    commit = _commit()  # of the code that runs: taken before the cells, not after
    started = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    kept_commits: list[str] = []
    if args.resume and Path(args.json).exists():
        loaded = _load_results(args.json, "--resume")
        if loaded is None:
            return EXIT_INVALID_INPUT
        wanted = {c.name for c in cells}
        for r in loaded[0]:
            if r.cell in wanted:
                finished[r.cell] = r
        resumed_factor = float(loaded[1].get("valve_factor") or 1.0)
        if resumed_factor != args.valve_factor:
            print(
                f"rigctl bench faults: error: --resume: {args.json} ran with --valve-factor "
                f"{resumed_factor:g}, not {args.valve_factor:g}",
                file=sys.stderr,
            )
            return EXIT_INVALID_INPUT
        if loaded[1].get("commit"):
            kept_commits.append(str(loaded[1]["commit"]))
        print(
            f"rigctl bench faults: resuming: {len(finished)} of {total} cells kept from {args.json}",
            file=sys.stderr,
        )
    todo = [c for c in cells if c.name not in finished]
    if kept_commits and kept_commits[0] != commit:
        commit = f"{commit} (and {kept_commits[0]} for cells resumed)"

    def _snapshot() -> None:
        """The JSON as it stands, written after every cell (atomically: a kill never leaves half a file)."""
        if not args.json or args.json == "-":
            return
        from rigctl.campaign.faults import results_json

        partial = [finished[c.name] for c in cells if c.name in finished]
        meta_now = {**meta, "interrupted": f"{len(partial)} of {total} cells (in progress)"}
        tmp = Path(f"{args.json}.tmp")
        tmp.write_text(json.dumps(results_json(partial, meta_now), indent=2), encoding="utf-8")
        tmp.replace(args.json)

    def progress(r: Any) -> None:
        done[0] += 1
        finished[r.cell] = r
        verdict = "safe" if r.safe else "UNSAFE: " + "; ".join(r.problems)
        print(f"[{done[0]}/{len(todo)}] {r.cell:52s} cpu {r.cpu_s:5.1f}s {verdict}"[:200], file=sys.stderr)
        _snapshot()

    def _sigterm(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt  # rigctl's interrupted path (exit 3); the campaign stops its workers

    meta: dict[str, Any] = {
        "date": started,
        "commit": commit,
        "quick": bool(args.quick),
        "filter": args.filter,
        "seed": args.seed,
        "rail": rail_name or None,
        "valve_factor": args.valve_factor,
    }
    rig = None
    if args.valve_factor != 1.0:
        from rigctl.campaign.stack import realism_rig
        from rigctl.config import load_rig_config

        rig = realism_rig(load_rig_config(), args.valve_factor, args.valve_factor)
    old_term = signal.signal(signal.SIGTERM, _sigterm)
    try:
        ran = run_campaign(
            execution_order(todo),
            jobs=args.jobs,
            max_sim_s=args.max_sim_s,
            max_cpu_s=args.max_cpu_s,
            seed=args.seed,
            nice=args.nice,
            progress=progress,
            rig=rig,
        )
    except KeyboardInterrupt:
        # Stopped (Ctrl-C, SIGTERM): the cells that finished are still results — report them, marked.
        partial = [finished[c.name] for c in cells if c.name in finished]
        print(f"rigctl bench faults: interrupted after {len(partial)} of {total} cells", file=sys.stderr)
        meta["interrupted"] = f"{len(partial)} of {total} cells"
        _report(args, partial, meta)
        return EXIT_ABORTED
    finally:
        signal.signal(signal.SIGTERM, old_term)
    by_name = {**finished, **{r.cell: r for r in ran}}
    return _report(args, [by_name[c.name] for c in cells], meta)  # the matrix's order, not the run's


def _rail(spec: str | None) -> Scenario | None:
    """The ``--rail`` scenario (None without the option); ValueError saying why it cannot be one."""
    if not spec:
        return None
    from rigctl.base.errors import ConfigError
    from rigctl.sim.scenario import load_scenario

    try:
        sc = load_scenario(spec)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    if sc.faults:
        raise ValueError(
            f"{spec}: has faults; the campaign places its own (give a scenario with only adhesion: and profiles:)"
        )
    if not sc.adhesion:
        raise ValueError(f"{spec}: no adhesion changes (uniform rail is --mu0)")
    return sc


def _load_results(name: str, option: str) -> tuple[list[Any], dict[str, Any]] | None:
    from rigctl.campaign.faults import results_from_json

    try:
        return results_from_json(json.loads(Path(name).read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        print(f"rigctl bench faults: error: {option}: {name}: {exc}", file=sys.stderr)
        return None


def _matrix_order(results: list[Any]) -> list[Any]:
    """Results in the full matrix's order (case, phase, μ0), unknown cells last in their given order."""
    from rigctl.campaign.faults import campaign_matrix

    rank = {c.name: i for i, c in enumerate(campaign_matrix())}
    return sorted(results, key=lambda r: rank.get(r.cell, len(rank)))


def _merge_meta(metas: list[dict[str, Any]]) -> dict[str, Any]:
    """One file's metadata as it was; several: dates and commits joined (whether the merge is partial is
    the caller's to say: it knows how many cells it holds)."""
    if len(metas) == 1:
        return metas[0]
    out = dict(metas[0])
    for key in ("date", "commit"):
        vals = list(dict.fromkeys(str(m.get(key)) for m in metas if m.get(key)))
        out[key] = "; ".join(vals) if vals else None
    out["filter"] = None
    out["interrupted"] = None
    return out


def _report(args: argparse.Namespace, results: list[Any], meta: dict[str, Any]) -> int:
    from rigctl.campaign.faults import markdown_section, results_json, summarise, write_markdown

    data = results_json(results, meta)
    summary = summarise(results)
    if args.json and args.json != "-":
        Path(args.json).write_text(json.dumps(data, indent=2), encoding="utf-8")
    if args.markdown:
        write_markdown(args.markdown, markdown_section(results, meta))
    if args.json == "-":
        print(json.dumps(data, indent=2))
    else:
        print_table(results, summary)
    if not summary["pass"]:
        print(f"rigctl bench faults: {summary['unsafe']} of {summary['cells']} cells unsafe", file=sys.stderr)
        return EXIT_UNSAFE
    return EXIT_OK
