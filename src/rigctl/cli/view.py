"""``rigctl view RUN.mcap [--save FILE | --connect [URL]]``: a finished log in Rerun, as the live dashboard."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rigctl.base.outcome import EXIT_INVALID_INPUT, EXIT_OK


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "view",
        description="Sends a finished run log to Rerun as real time series (Rerun's own MCAP importer does not "
        "plot JSON channels), with the same blueprint as `rigctl run --rerun`. Default: spawn a local viewer "
        "(listening on 127.0.0.1 only; needs a display). Needs the viewer extra: pip install 'rigctl[viewer]'. "
        "Exit codes: 0 shown or saved, 2 the log cannot be read or no viewer can be reached (the message "
        "says what to do instead).",
    )
    p.add_argument("log", type=Path, metavar="RUN.mcap")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--save", type=Path, metavar="FILE", help="write an .rrd file instead of showing it")
    where.add_argument(
        "--connect",
        nargs="?",
        const="",
        metavar="URL",
        help="send to a running viewer (default rerun+http://127.0.0.1:9876/proxy)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigctl.runlog.live import RerunSpec, close_recording, open_recording, send_run, viewer_problem
    from rigctl.runlog.reader import read_run

    if args.save:
        spec = RerunSpec("save", path=args.save)
    elif args.connect is not None:
        spec = RerunSpec.parse(f"connect={args.connect}" if args.connect else "connect")
    else:
        spec = RerunSpec("spawn")
    problem = viewer_problem(spec)  # before reading a long log
    if problem is not None:
        problem = problem.replace("--rerun save=", "--save ")
        print(f"rigctl view: error: {problem}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    log = read_run(args.log)
    rec = open_recording(spec, recording_name=log.path.stem)  # a ViewerError is reported by main (exit 2)
    send_run(rec, log)
    failed = close_recording(rec)
    if failed:
        print(f"rigctl view: error: the viewer went away: {failed}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.save:
        print(f"wrote {args.save}", file=sys.stderr)
    return EXIT_OK
