"""``rigctl reset``: clear a latched e-stop on a rig at rest (the operator's confirmation)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rigctl.base.outcome import EXIT_FAULT, EXIT_OK


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "reset", help="clear a latched e-stop (the rig must stand still: roller encoder and drive agree)"
    )
    p.add_argument(
        "--backend", choices=("sim", "can"), default="can", help="can: the rig's bus (default); sim"
    )
    p.add_argument("--interface", default=None, help="python-can interface (default from the rig config)")
    p.add_argument("--channel", default=None, help="channel (default from the rig config)")
    p.add_argument("--rig", type=Path, default=None, help="rig configuration (default configs/rig.yaml)")
    p.add_argument("--json", action="store_true", help="report as JSON on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import asdict

    from rigctl.analysis.metrics import STOP_SPEED_MPS
    from rigctl.config import load_rig_config
    from rigctl.control.backend import open_backend
    from rigctl.control.reset import reset_estop

    rig = load_rig_config(args.rig)
    # a simulated plant answers in lockstep (nothing else runs it); the rig on its wall clock
    with open_backend(
        rig,
        kind=args.backend,
        clock="lockstep" if args.backend == "sim" else "realtime",
        interface=args.interface,
        channel=args.channel,
    ) as b:
        rep = reset_estop(
            b,
            rest_speed_mps=STOP_SPEED_MPS,
            period_s=1.0 / rig.loop.rate_hz,
        )
    if args.json:
        print(json.dumps(asdict(rep)))
    elif rep.cleared:
        print("e-stop clear" + (" (reset accepted)" if rep.was_latched else " (was not latched)"))
    else:
        print(f"e-stop still latched: {rep.problem}")
    return EXIT_OK if rep.cleared else EXIT_FAULT
