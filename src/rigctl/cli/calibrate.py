"""``rigctl calibrate force|valve``: measure the force beam's zero and span, or the valve's characteristic.

Where the result goes: the rig folder's ``calibration.yaml`` (``--rig DIR`` / ``RIGCTL_RIG``), or
``--calibration FILE``, or ``--output FILE``. The shipped defaults are never written. On the simulated plant
nothing is written unless asked (``--write`` for the rig's file, or ``--output FILE``): a simulated
calibration must not replace the rig's real one. The result is always printed (JSON).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rigctl.base.errors import ConfigError
from rigctl.base.outcome import EXIT_OK
from rigctl.cli.common import add_backend_options, add_rig_option, backend_of, check_backend_args

INIT_HINT = "make a rig folder with `rigctl init DIR` and pass `--rig DIR` (or set RIGCTL_RIG=DIR)"


def _common(p: argparse.ArgumentParser) -> None:
    add_backend_options(p)
    add_rig_option(p)
    p.add_argument(
        "--calibration",
        type=Path,
        default=None,
        help="calibration file to start from and update (default: the rig folder's calibration.yaml)",
    )
    p.add_argument(
        "--output",
        "--out",
        dest="output",
        type=Path,
        default=None,
        metavar="FILE",
        help="write the new calibration here (any backend) instead of updating the rig's file",
    )
    p.add_argument(
        "--write",
        action="store_true",
        help="on the simulated plant, update the rig's calibration file all the same (off by default)",
    )
    p.add_argument("--json", action="store_true", help="print the result as one JSON line on stdout")


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "calibrate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = p.add_subparsers(dest="what", metavar="force|valve", required=True)
    f = sub.add_parser(
        "force",
        help="force beam: zero (tare) at no load, span with a known load",
        description="Zero at no load; with --load-n, the span from a known load hung on the beam.",
    )
    _common(f)
    f.add_argument(
        "--load-n", type=float, default=None, help="reference load for the span, N (omit: zero only)"
    )
    f.add_argument("--yes", action="store_true", help="do not wait for the operator to confirm the load")
    v = sub.add_parser(
        "valve",
        help="valve: step sweep over 1–8 bar at standstill, record the characteristic",
        description="Step the valve through the set-points at standstill and record the settled pressure.",
    )
    _common(v)
    v.add_argument("--steps", default="1,2,3,4,5,6,7,8", help="set-points in bar, comma separated")
    v.add_argument("--settle-s", type=float, default=0.5, help="settling time per step")
    p.set_defaults(func=run)


def target_file(args: argparse.Namespace, backend: str, rig_calibration: Path | None) -> Path | None:
    """Where the result will be written (None: only printed), decided before anything runs.

    Raises ConfigError when the rig's own file is asked for but is a shipped default."""
    from rigctl.base.paths import is_shipped

    if args.output is not None:
        return Path(args.output)
    if backend == "sim" and not args.write:
        return None
    target = args.calibration or rig_calibration
    if target is None or is_shipped(Path(target)):
        raise ConfigError(
            "no rig calibration file to update (the shipped default is read-only): "
            f"{INIT_HINT}, or give --output FILE"
        )
    return Path(target)


def run(args: argparse.Namespace) -> int:
    from rigctl.base.paths import default_calibration
    from rigctl.can.calibration import load_calibration, save_calibration
    from rigctl.config import load_rig_config
    from rigctl.control.backend import open_backend
    from rigctl.control.calibrate import calibrate_force, calibrate_valve

    backend = backend_of(args)
    check_backend_args(args, backend)
    rig = load_rig_config(args.rig)
    cal_path = args.calibration or rig.can.calibration or default_calibration()
    cal = load_calibration(cal_path)
    target = target_file(args, backend, rig.can.calibration)  # fail before the rig moves, not after
    steps: list[float] = []
    if args.what == "valve":
        try:
            steps = [float(x) for x in args.steps.split(",") if x.strip()]
        except ValueError:
            raise ConfigError(f"--steps {args.steps!r}: expected numbers in bar, comma separated") from None
    if args.calibration is not None:
        rig = rig.model_copy(update={"can": rig.can.model_copy(update={"calibration": args.calibration})})
    with open_backend(
        rig,
        kind=backend,  # type: ignore[arg-type]
        clock=args.clock,
        interface=args.interface,
        channel=args.channel,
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
            new = calibrate_valve(b, cal, setpoints_bar=steps, settle_s=args.settle_s, period_s=period)
            result = new.valve.model_dump(mode="json")
    result["backend"] = backend
    if target is not None:
        result["file"] = str(save_calibration(new, target))
    else:
        result["file"] = None
        print(
            "rigctl calibrate: simulated plant: nothing written (--write updates the rig's calibration file, "
            "--output FILE writes elsewhere)",
            file=sys.stderr,
        )
    print(json.dumps(result) if args.json else json.dumps(result, indent=2))
    return EXIT_OK
