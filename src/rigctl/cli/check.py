"""``rigctl check``: are all nodes there, at the right rates, with plausible values."""

from __future__ import annotations

import argparse
import json
from typing import Any

from rigctl.base.errors import ConfigError
from rigctl.base.outcome import EXIT_FAULT, EXIT_OK
from rigctl.cli.common import (
    add_backend_options,
    add_rig_option,
    backend_of,
    check_backend_args,
    load_scenario_arg,
)


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "check",
        description="Listen to every node while sending rigctl's idle heartbeat: each message present at its DBC "
        "rate, each reading plausible for a rig at rest. The simulated plant unless --backend can (or "
        "RIGCTL_BACKEND=can). Exit codes: 0 all nodes ok, 1 a node missing / off-rate / implausible, 2 invalid "
        "input or a bus that cannot be opened.",
    )
    add_backend_options(p)
    p.add_argument("--duration", type=float, default=1.0, help="seconds to listen (default 1)")
    add_rig_option(p)
    p.add_argument("--json", action="store_true", help="report as JSON on stdout")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rigctl.config import load_rig_config
    from rigctl.control.backend import open_backend
    from rigctl.control.check import check_rig

    backend = backend_of(args)
    check_backend_args(args, backend)
    if not args.duration > 0:
        raise ConfigError("--duration must be > 0")
    rig = load_rig_config(args.rig)
    scenario = load_scenario_arg(args.scenario)[0] if backend == "sim" else None
    with open_backend(
        rig,
        kind=backend,  # type: ignore[arg-type]
        clock=args.clock,
        scenario=scenario,
        interface=args.interface,
        channel=args.channel,
    ) as b:
        rep = check_rig(
            b,
            duration_s=args.duration,
            period_s=1.0 / rig.loop.rate_hz,
        )
    where = (
        "simulated plant"
        if backend == "sim"
        else f"{args.interface or rig.can.interface}/{args.channel or rig.can.channel}"
    )
    if args.json:
        print(json.dumps({**rep.as_json(), "backend": backend}, default=str))
    else:
        from rich.table import Table

        from rigctl.base.console import table_console

        t = Table(title=f"rigctl check ({where})")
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
        c = table_console()
        c.print(t)
        for k, v in rep.values.items():
            c.print(f"  {k}: {v}")
        for p in rep.problems:
            c.print(f"[red]problem:[/] {p}")
        c.print("[green]all nodes ok[/]" if rep.ok else "[red]check failed[/]")
    return EXIT_OK if rep.ok else EXIT_FAULT
