"""``rigctl calibrate force|valve``: measure the force beam's zero and span, or the valve's characteristic."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rigctl.base.outcome import EXIT_FAULT, EXIT_OK


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=("sim", "can"), default="can", help="can: the rig (default); sim")
    p.add_argument("--interface", default=None)
    p.add_argument("--channel", default=None)
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="realtime", help="sim only")
    p.add_argument("--rig", type=Path, default=None, help="rig configuration (default configs/rig.yaml)")
    p.add_argument(
        "--calibration",
        type=Path,
        default=None,
        help="calibration file to update (default: the rig config's, configs/calibration.yaml)",
    )
    p.add_argument("--out", type=Path, default=None, help="write here instead of updating --calibration")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("calibrate", help="calibrate the force beam or the valve")
    sub = p.add_subparsers(dest="what", metavar="force|valve", required=True)
    f = sub.add_parser("force", help="force beam: zero (tare) at no load, span with a known load")
    _common(f)
    f.add_argument(
        "--load-n", type=float, default=None, help="reference load for the span, N (omit: zero only)"
    )
    f.add_argument("--yes", action="store_true", help="do not wait for the operator to confirm the load")
    v = sub.add_parser(
        "valve", help="valve: step sweep over 1–8 bar at standstill, record the characteristic"
    )
    _common(v)
    v.add_argument("--steps", default="1,2,3,4,5,6,7,8", help="set-points in bar, comma separated")
    v.add_argument("--settle-s", type=float, default=0.5, help="settling time per step")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigctl.can.calibration import load_calibration, save_calibration
    from rigctl.config import load_rig_config
    from rigctl.control.backend import open_backend
    from rigctl.control.calibrate import calibrate_force, calibrate_valve

    rig = load_rig_config(args.rig)
    cal_path = args.calibration or rig.can.calibration
    cal = load_calibration(cal_path)
    if args.calibration is not None:
        rig = rig.model_copy(update={"can": rig.can.model_copy(update={"calibration": args.calibration})})
    with open_backend(
        rig, kind=args.backend, clock=args.clock, interface=args.interface, channel=args.channel
    ) as b:
        period = 1.0 / rig.loop.rate_hz
        if args.what == "force":

            def apply_load(load_n: float) -> None:
                node = getattr(b.plant, "force_beam", None) if b.plant is not None else None
                if node is not None:
                    node.reference_load_n = load_n
                elif load_n and not args.yes:
                    print(
                        f"Hang the {load_n:g} N reference load on the beam, then press Enter.",
                        file=sys.stderr,
                    )
                    input()
                elif not load_n and not args.yes:
                    print("Remove the reference load, then press Enter.", file=sys.stderr)
                    input()

            new = calibrate_force(
                b, cal, reference_load_n=args.load_n, apply_load=apply_load, period_s=period
            )
            result: dict[str, Any] = new.force_beam.model_dump(mode="json")
        else:
            steps = [float(x) for x in args.steps.split(",") if x.strip()]
            new = calibrate_valve(b, cal, setpoints_bar=steps, settle_s=args.settle_s, period_s=period)
            result = new.valve.model_dump(mode="json")
    written = save_calibration(new, args.out or cal_path)
    result["file"] = str(written)
    if args.json:
        print(json.dumps(result))
    else:
        print(json.dumps(result, indent=2))
    return EXIT_OK if written else EXIT_FAULT
