"""``rigctl model``: the physical model offline — one braking manoeuvre, or the optimal adhesion condition.

``brake``: brake from V0 with the paper's 1 s ramp to a constant brake torque (the pads' sliding torque; the
valve and piston are bypassed) until the roller stops. ``t_stop_s`` and ``s_stop_m`` count as ``rigctl run``
counts them (from brake application, the ramp's start, to the roller below 0.05 m/s: the same function
computes both), so the two compare directly; ``t_stop_paper_s`` / ``s_stop_paper_m`` are counted the way the
paper's Tables 3 and 6 count them (0.76 s and 1.20 s before the ramp starts; see docs/model.md).
``optimum``: the largest brake torque that does not make the wheel slide, and the creep-force peak.

Speeds and loads are full scale (``--v0-kmh``, ``--axle-load-t``, converted by the 1:5 similitude) or rig
scale (``--v0-mps``, ``--mass-kg``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from rigctl.base.outcome import EXIT_INVALID_INPUT, EXIT_OK
from rigctl.cli.common import add_rig_option
from rigctl.config import load_rig_config
from rigctl.model.friction import LAW_NAMES, make_law
from rigctl.model.offline import BrakeResult, optimum, simulate_brake
from rigctl.model.similitude import (
    axle_load_t_to_rig_kg,
    kmh_to_rig_mps,
    rig_kg_to_axle_load_t,
    rig_mps_to_kmh,
)


def _common(p: argparse.ArgumentParser) -> None:
    speed = p.add_mutually_exclusive_group(required=True)
    speed.add_argument("--v0-kmh", type=float, help="initial speed, full scale km/h")
    speed.add_argument("--v0-mps", type=float, help="initial speed, rig scale m/s")
    load = p.add_mutually_exclusive_group()
    load.add_argument("--axle-load-t", type=float, help="axle load, full scale t (default 12)")
    load.add_argument("--mass-kg", type=float, help="axle load and braked mass, rig scale kg")
    p.add_argument(
        "--law", default="fingberg", help=f"friction law: {', '.join(LAW_NAMES)} (default fingberg)"
    )
    p.add_argument(
        "--mu0", type=float, default=0.4, help="static wheel–roller friction coefficient (default 0.4)"
    )
    add_rig_option(p)
    p.add_argument("--json", action="store_true", help="print only the JSON result on stdout")


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "model",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="model_command", metavar="{brake,optimum}")
    b = sub.add_parser("brake", help="one braking manoeuvre at a constant brake torque after a 1 s ramp")
    _common(b)
    b.add_argument("--torque-nm", type=float, required=True, help="brake torque on the wheelset, Nm (rig)")
    b.set_defaults(func=run_brake)
    o = sub.add_parser("optimum", help="the optimal adhesion condition (largest torque without sliding)")
    _common(o)
    o.set_defaults(func=run_optimum)
    p.set_defaults(func=lambda args: _usage(p))


def _usage(p: argparse.ArgumentParser) -> int:
    p.print_help(sys.stderr)
    return EXIT_INVALID_INPUT


def _resolve(args: argparse.Namespace) -> tuple[float, float] | str:
    """(v0_mps, mass_kg), or an error message."""
    v0 = kmh_to_rig_mps(args.v0_kmh) if args.v0_kmh is not None else float(args.v0_mps)
    if args.mass_kg is not None:
        mass = float(args.mass_kg)
    else:
        mass = axle_load_t_to_rig_kg(12.0 if args.axle_load_t is None else args.axle_load_t)
    if not (math.isfinite(v0) and v0 > 0.0):
        return "the initial speed must be > 0"
    if not (math.isfinite(mass) and mass > 0.0):
        return "the axle load must be > 0"
    if not (math.isfinite(args.mu0) and 0.0 < args.mu0 <= 1.0):
        return "--mu0 must be in (0, 1]"
    return v0, mass


def _header(v0: float, mass: float, args: argparse.Namespace) -> str:
    return (
        f"V0 {v0:.3f} m/s ({rig_mps_to_kmh(v0):.1f} km/h), {mass:.1f} kg ({rig_kg_to_axle_load_t(mass):.2f} t/axle), "
        f"law {args.law}, μ0 {args.mu0:g}"
    )


def run_brake(args: argparse.Namespace) -> int:
    got = _resolve(args)
    if isinstance(got, str):
        print(f"rigctl model brake: error: {got}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    v0, mass = got
    if not (math.isfinite(args.torque_nm) and args.torque_nm >= 0.0):
        print("rigctl model brake: error: --torque-nm must be >= 0", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if args.torque_nm == 0.0:
        print("rigctl model brake: error: --torque-nm 0 never stops the rig", file=sys.stderr)
        return EXIT_INVALID_INPUT
    params = load_rig_config(args.rig).plant
    law = make_law(args.law, args.mu0)
    res = simulate_brake(params, mass, law, v0, torque_nm=args.torque_nm)
    out = brake_json(res)
    if args.json:
        print(json.dumps(out))
        return EXIT_OK
    print(_header(v0, mass, args) + f", brake torque {args.torque_nm:g} Nm")
    print(f"  t_stop_s    {_num(out['t_stop_s'], 3)}   (from brake application, as `rigctl run` counts)")
    print(f"  s_stop_m    {_num(out['s_stop_m'], 2)}")
    print(f"  paper count {res.t_stop_s:9.3f} s, {res.s_stop_m:.2f} m   (0.76 s / 1.20 s before the ramp)")
    print(f"  decel_mps2  {res.decel_mps2:9.3f}")
    print(
        f"  slid        {res.slid!s:>9}"
        + (f"   (at {res.slide_time_s:.3f} s)" if res.slide_time_s is not None else "")
    )
    if not res.stopped:
        print("  (did not stop within the simulated time)")
    return EXIT_OK


def _num(x: float | None, digits: int) -> str:
    return f"{'—':>9}" if x is None else f"{x:9.{digits}f}"


def brake_json(res: BrakeResult) -> dict[str, Any]:
    """``rigctl model brake --json``: stop time and distance counted by ``rigctl run``'s own function
    (:func:`rigctl.analysis.metrics.compute_summary`, from the ramp's start), the paper's counts beside."""
    import numpy as np

    from rigctl.analysis.metrics import compute_summary

    t = np.asarray(res.t_s, dtype=float)
    after = t >= 0.0
    cols = {
        "t_s": t[after],
        "phase": np.full(int(after.sum()), "brake"),
        "roller_speed_mps": np.asarray(res.roller_speed_mps, dtype=float)[after],
        "wheel_speed_mps": np.asarray(res.wheel_speed_mps, dtype=float)[after],
        "creepage": np.asarray(res.creepage, dtype=float)[after],
        "distance_m": np.asarray(res.distance_m, dtype=float)[after],
    }
    counted = compute_summary(cols)

    def clean(x: float) -> float | None:
        return None if not math.isfinite(x) else float(x)

    return {
        "t_stop_s": clean(counted["t_stop_s"]),
        "s_stop_m": clean(counted["s_stop_m"]),
        "decel_mps2": res.decel_mps2,
        "slid": res.slid,
        "t_stop_paper_s": res.t_stop_s,
        "s_stop_paper_m": res.s_stop_m,
        "max_creepage": res.max_creepage,
    }


def run_optimum(args: argparse.Namespace) -> int:
    got = _resolve(args)
    if isinstance(got, str):
        print(f"rigctl model optimum: error: {got}", file=sys.stderr)
        return EXIT_INVALID_INPUT
    v0, mass = got
    params = load_rig_config(args.rig).plant
    opt = optimum(params, mass, make_law(args.law, args.mu0), v0)
    if args.json:
        print(json.dumps(opt.as_json()))
        return EXIT_OK
    print(_header(v0, mass, args))
    print(f"  torque_nm      {opt.torque_nm:9.3f}   (largest brake torque without sliding)")
    print(f"  creepage_pct   {opt.creepage_pct:9.4f}")
    print(
        f"  creep_force_n  {opt.creep_force_n:9.2f}   (per wheel, at {opt.speed_mps:.2f} m/s: the ramp's end)"
    )
    print(f"  force_ratio    {opt.force_ratio:9.4f}   (F / μN)")
    return EXIT_OK
