"""``rigctl check``: are all nodes there, at the right rates, with plausible values."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rigctl.base.outcome import EXIT_FAULT, EXIT_OK


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("check", help="check every node: present, at its DBC rate, plausible values")
    p.add_argument(
        "--backend", choices=("sim", "can"), default="can", help="can: the rig's bus (default); sim"
    )
    p.add_argument("--interface", default=None, help="python-can interface (default from configs/rig.yaml)")
    p.add_argument("--channel", default=None, help="channel (default from configs/rig.yaml)")
    p.add_argument("--clock", choices=("lockstep", "realtime"), default="realtime", help="sim only")
    p.add_argument("--scenario", type=Path, default=None, help="sim only: plant scenario")
    p.add_argument("--duration", type=float, default=1.0, help="seconds to listen (default 1)")
    p.add_argument("--rig", type=Path, default=None, help="rig configuration (default configs/rig.yaml)")
    p.add_argument("--json", action="store_true", help="report as JSON on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigctl.config import load_rig_config
    from rigctl.control.backend import open_backend
    from rigctl.control.check import check_rig
    from rigctl.sim.scenario import load_scenario

    rig = load_rig_config(args.rig)
    scenario = load_scenario(args.scenario) if args.backend == "sim" else None
    with open_backend(
        rig,
        kind=args.backend,
        clock=args.clock,
        scenario=scenario,
        interface=args.interface,
        channel=args.channel,
    ) as b:
        rep = check_rig(
            b,
            duration_s=args.duration,
            wheel_radius_m=rig.plant.geometry.wheel_radius_m,
            roller_radius_m=rig.plant.geometry.roller_radius_m,
            period_s=1.0 / rig.loop.rate_hz,
        )
    if args.json:
        print(json.dumps(rep.as_json(), default=str))
    else:
        from rich.console import Console
        from rich.table import Table

        t = Table(title="rigctl check")
        for col in ("message", "expected Hz", "measured Hz", "rejected", "counter errors", "status"):
            t.add_column(col, justify="right" if col != "message" else "left")
        for m in rep.messages:
            t.add_row(
                m.name,
                f"{m.expected_hz:.1f}",
                f"{m.measured_hz:.1f}",
                str(m.rejected),
                str(m.counter_errors),
                "[green]ok[/]" if m.ok else f"[red]{m.problem}[/]",
            )
        c = Console()
        c.print(t)
        for k, v in rep.values.items():
            c.print(f"  {k}: {v}")
        for p in rep.problems:
            c.print(f"[red]problem:[/] {p}")
        c.print("[green]all nodes ok[/]" if rep.ok else "[red]check failed[/]")
    return EXIT_OK if rep.ok else EXIT_FAULT
