"""``rigctl run MANOEUVRE.yaml``: run one braking manoeuvre on the simulated plant or the rig."""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from types import FrameType
from typing import Any

from rigctl.base.outcome import EXIT_INVALID_INPUT
from rigctl.cli.common import (
    add_backend_options,
    add_rig_option,
    backend_of,
    check_backend_args,
    load_scenario_arg,
)


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "run",
        description="Run a braking manoeuvre: pre-flight, spin-up, settle, coast, brake, stop, release, summary. "
        "The simulated plant unless --backend can (or RIGCTL_BACKEND=can). "
        "Exit codes: 0 done, 1 stopped by a fault/watchdog (safe state), 2 invalid input, 3 aborted by the operator, "
        "4 done but the run log could not be written completely (log_error in the summary).",
    )
    p.add_argument(
        "manoeuvre",
        metavar="MANOEUVRE",
        help="manoeuvre file, or a name from the rig folder's or the shipped manoeuvres (paper-100kmh-12t)",
    )
    add_backend_options(p)
    p.add_argument(
        "--log-dir",
        type=Path,
        default=None,
        help="where the run's MCAP goes (default: the rig folder's logs/, in a checkout its logs/, else ./logs)",
    )
    p.add_argument("--no-log", action="store_true", help="do not write an MCAP file")
    p.add_argument(
        "--rerun",
        default="off",
        metavar="spawn|connect[=URL]|save=FILE|off",
        help="live Rerun view (default off; needs the viewer extra: pip install 'rigctl[viewer]')",
    )
    p.add_argument(
        "--json", action="store_true", help="print the summary as JSON on stdout, nothing else there"
    )
    add_rig_option(p)
    p.add_argument("--seed", type=int, default=None, help="simulated plant's random seed")
    p.add_argument(
        "--controller",
        default=None,
        help="override the manoeuvre's anti-skid controller ('none' disables it)",
    )
    p.add_argument(
        "--truth-rate-hz",
        type=float,
        default=None,
        metavar="HZ",
        help="sim only: /sim/truth records per simulated second in the log (default: every plant frame)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigctl.base.paths import logs_dir, resolve_manoeuvre
    from rigctl.config import load_rig_config
    from rigctl.control.manoeuvre import load_manoeuvre
    from rigctl.control.runner import RunOptions, run_manoeuvre, runner_state

    backend = backend_of(args)
    check_backend_args(args, backend)
    rig = load_rig_config(args.rig)
    m = load_manoeuvre(resolve_manoeuvre(args.manoeuvre))
    scenario = scenario_path = None
    if backend == "sim":
        scenario, scenario_path = load_scenario_arg(args.scenario)
    if args.truth_rate_hz is not None and not (args.truth_rate_hz > 0 and args.truth_rate_hz < float("inf")):
        print("rigctl run: error: --truth-rate-hz: must be a positive number", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.controller is not None and args.controller != "none":
        from rigctl.antiskid import get_controller

        get_controller(args.controller)  # validate the name before anything starts
    rerun = args.rerun
    if rerun and rerun != "off":
        from rigctl.runlog.live import parse_rerun_spec, viewer_problem

        spec = parse_rerun_spec(rerun)  # a malformed value is an input error (exit 2)
        problem = viewer_problem(spec)
        if problem is not None:  # the run goes on without the view; its exit code is the run's
            print(f"rigctl run: live view off: {problem}", file=sys.stderr)
            rerun = "off"
        elif args.no_log:
            print(
                "rigctl run: live view off: --rerun goes through the run log (drop --no-log)", file=sys.stderr
            )
            rerun = "off"

    console = None
    if not args.json:
        from rigctl.cli.console import LiveConsole

        console = LiveConsole(m)

    def _on_signal(signum: int, _frame: FrameType | None) -> None:
        loop = runner_state.get("loop")
        name = signal.Signals(signum).name
        if loop is not None:
            loop.request_abort(f"operator abort ({name})")
        else:
            raise KeyboardInterrupt

    old_int = signal.signal(signal.SIGINT, _on_signal)
    old_term = signal.signal(signal.SIGTERM, _on_signal)
    opts = RunOptions(
        backend=backend,  # type: ignore[arg-type]
        interface=args.interface,
        channel=args.channel,
        scenario=scenario,
        scenario_path=scenario_path,
        clock=args.clock,
        log_dir=None if args.no_log else (args.log_dir or logs_dir()),
        rerun=rerun,
        seed=args.seed,
        controller=args.controller,
        on_cycle=console.on_cycle if console else None,
        truth_rate_hz=args.truth_rate_hz,
    )
    try:
        if console:
            with console:
                result = run_manoeuvre(m, rig, opts)
        else:
            result = run_manoeuvre(m, rig, opts)
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)

    if result.summary.get("log_error"):
        print(
            f"rigctl run: warning: run log {result.log_path}: {result.summary['log_error']} "
            "(the run itself was not affected; what was written up to then is readable)",
            file=sys.stderr,
        )
    if args.json:
        print(json.dumps(result.summary, default=str))
    else:
        from rigctl.cli.console import print_summary

        print_summary(result.summary)
    return result.exit_code
