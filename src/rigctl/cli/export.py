"""``rigctl export RUN.mcap --format log|asc|blf|mf4 [-o FILE]``: a run's CAN frames for other CAN tools.

Every frame of the log's ``/can/frames`` channel (received and sent, in order, with their bus timestamps)
through python-can's writers: candump ``.log`` (``cantools decode rig.dbc < FILE``, ``canplayer``),
Vector ``.asc`` / ``.blf`` (CANalyzer, CANoe, asammdf), ASAM ``.mf4`` (needs ``pip install 'rigctl[mf4]'``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rigctl.base.outcome import EXIT_OK

if TYPE_CHECKING:
    import can

    from rigctl.runlog.reader import Frames

FORMAT_NAMES = ("log", "asc", "blf", "mf4")


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "export", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("log", type=Path, metavar="RUN.mcap")
    p.add_argument("--format", choices=FORMAT_NAMES, default="log", help="file format (default log: candump)")
    p.add_argument(
        "-o", "--output", type=Path, default=None, metavar="FILE", help="output file (default: RUN.<format>)"
    )
    p.add_argument("--channel", default="can0", help="channel name written into the file (default can0)")
    p.set_defaults(func=run)


def messages(frames: Frames, channel: str) -> Iterator[can.Message]:
    """The logged frames as python-can messages (bus timestamps, direction as ``is_rx``)."""
    import math

    import can

    for i in range(len(frames)):
        ts = float(frames.bus_timestamp_s[i])
        if not math.isfinite(ts):
            ts = int(frames.log_time_ns[i]) * 1e-9
        yield can.Message(
            timestamp=ts,
            arbitration_id=int(frames.arbitration_id[i]),
            is_extended_id=bool(frames.extended[i]),
            dlc=int(frames.dlc[i]),
            data=frames.data[i],
            is_rx=str(frames.direction[i]) != "tx",
            channel=channel,
            check=False,
        )


def run(args: argparse.Namespace) -> int:
    from rigctl.can.export import FORMATS, export_frames
    from rigctl.runlog.reader import read_run

    out = args.output or args.log.with_suffix(FORMATS[args.format])
    log = read_run(args.log)
    if log.truncated:
        print(f"rigctl export: {args.log} ends early; exporting the frames up to the cut", file=sys.stderr)
    n = export_frames(messages(log.frames, args.channel), out, args.format, channel=args.channel)
    print(f"rigctl export: wrote {n} frames to {out}", file=sys.stderr)
    return EXIT_OK
