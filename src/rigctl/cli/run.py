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


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "run",
        help="run a braking manoeuvre (simulated plant by default)",
        description="Run a braking manoeuvre: pre-flight, spin-up, settle, coast, brake, stop, release, summary. "
        "Exit codes: 0 done, 1 stopped by a fault/watchdog (safe state), 2 invalid input, 3 aborted by the operator, "
        "4 done but the run log could not be written completely (log_error in the summary).",
    )
    p.add_argument("manoeuvre", type=Path, help="manoeuvre file (configs/manoeuvres/*.yaml)")
    p.add_argument(
        "--backend",
        choices=("sim", "can"),
        default="sim",
        help="sim: simulated plant on the in-process bus (default); can: a real bus",
    )
    p.add_argument(
        "--interface", default=None, help="python-can interface for --backend can (default socketcan)"
    )
    p.add_argument("--channel", default=None, help="channel for --backend can (default can0)")
    p.add_argument("--scenario", type=Path, default=None, help="plant scenario (sim only; default dry rail)")
    p.add_argument(
        "--clock",
        choices=("lockstep", "realtime"),
        default="realtime",
        help="sim only: lockstep = simulated time, as fast as the CPU allows; realtime = wall clock",
    )
    p.add_argument("--log-dir", type=Path, default=None, help="where the run's MCAP goes (default logs/)")
    p.add_argument("--no-log", action="store_true", help="do not write an MCAP file")
    p.add_argument(
        "--rerun",
        default="off",
        metavar="spawn|connect[=URL]|save=FILE|off",
        help="live Rerun view (default off)",
    )
    p.add_argument(
        "--json", action="store_true", help="print the summary as JSON on stdout, nothing else there"
    )
    p.add_argument("--rig", type=Path, default=None, help="rig configuration (default configs/rig.yaml)")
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
    from rigctl.base.paths import logs_dir
    from rigctl.config import load_rig_config
    from rigctl.control.manoeuvre import load_manoeuvre
    from rigctl.control.runner import RunOptions, run_manoeuvre, runner_state

    if args.backend == "can" and args.scenario is not None:
        print("rigctl run: error: --scenario is for --backend sim only", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.backend == "can" and args.clock == "lockstep":
        print("rigctl run: error: --clock lockstep needs --backend sim", file=sys.stderr)
        return EXIT_INVALID_INPUT
    rig = load_rig_config(args.rig)
    m = load_manoeuvre(args.manoeuvre)
    scenario = None
    if args.backend == "sim":
        from rigctl.sim.scenario import load_scenario

        scenario = load_scenario(args.scenario) if args.scenario else load_scenario(None)
    if args.truth_rate_hz is not None and not (args.truth_rate_hz > 0 and args.truth_rate_hz < float("inf")):
        print("rigctl run: error: --truth-rate-hz: must be a positive number", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.controller is not None and args.controller != "none":
        from rigctl.antiskid import get_controller

        get_controller(args.controller)  # validate the name before anything starts

    console = None
    if not args.json:
        from rigctl.control.console import LiveConsole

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
        backend=args.backend,
        interface=args.interface,
        channel=args.channel,
        scenario=scenario,
        scenario_path=args.scenario,
        clock=args.clock,
        log_dir=None if args.no_log else (args.log_dir or logs_dir()),
        rerun=args.rerun,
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
        from rigctl.control.console import print_summary

        print_summary(result.summary)
    return result.exit_code
