"""``rigctl view RUN.mcap [--save FILE | --connect [URL]]``: a finished log in Rerun, as the live dashboard."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rigctl.base.outcome import EXIT_OK


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "view",
        help="open a run log in Rerun with the live view's dashboard",
        description="Sends a finished run log to Rerun as real time series (Rerun's own MCAP importer does not "
        "plot JSON channels), with the same blueprint as `rigctl run --rerun`. Default: spawn a local viewer "
        "(listening on 127.0.0.1 only).",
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
    from rigctl.runlog.live import RerunSpec, open_recording, send_run
    from rigctl.runlog.reader import read_run

    log = read_run(args.log)
    if args.save:
        spec = RerunSpec("save", path=args.save)
    elif args.connect is not None:
        spec = RerunSpec.parse(f"connect={args.connect}" if args.connect else "connect")
    else:
        spec = RerunSpec("spawn")
    rec = open_recording(spec, recording_name=log.path.stem)
    send_run(rec, log)
    rec.flush()
    rec.disconnect()
    if args.save:
        print(f"wrote {args.save}", file=sys.stderr)
    return EXIT_OK
