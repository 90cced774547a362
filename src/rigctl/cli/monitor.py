"""``rigctl monitor``: live decoded view of the bus (rates, last values, counter and validation errors).

``--once``/``--json`` listen for ``--duration`` seconds (default 1) and print one snapshot; otherwise a rich
Live table refreshes until ``--duration`` ends or Ctrl-C. ``--candump FILE`` also writes the raw traffic as a
candump log that ``cantools decode drivers/rig.dbc < FILE`` reads.

A message that sent nothing while listening is *silent* (red), and a bus with no frames at all says so
(never "OK"). ``--check``: exit 1 when any node's message (all but rigctl's own) is silent or stale, or the
bus reports a fault; 0 otherwise; 2 for invalid input or a bus that cannot be opened.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table

from rigctl.base.outcome import EXIT_FAULT, EXIT_OK
from rigctl.cli.common import add_rig_option


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "monitor", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--interface", help="python-can interface (default: the rig config's can.interface)")
    p.add_argument("--channel", help="channel (default: the rig config's can.channel)")
    add_rig_option(p)
    p.add_argument("--dbc", type=Path, help="CAN contract (default: the rig config's, the shipped rig.dbc)")
    p.add_argument("--duration", type=float, help="stop after this many seconds")
    p.add_argument(
        "--once", action="store_true", help="listen for --duration (default 1 s), print a snapshot"
    )
    p.add_argument("--json", action="store_true", help="snapshot as JSON on stdout (implies --once)")
    p.add_argument("--candump", type=Path, metavar="FILE", help="also write raw traffic as a candump log")
    p.add_argument("--refresh", type=float, default=0.25, help="live view refresh period, s")
    p.add_argument(
        "--check",
        action="store_true",
        help="exit 1 if a node's message is silent or stale or the bus has a fault (implies --once)",
    )
    p.set_defaults(func=run)


def _fmt(v: float) -> str:
    return f"{v:.0f}" if float(v).is_integer() else f"{v:.4g}"


OWN_NODE = "RIGCTL"
"""rigctl's own messages are on the bus only while a rigctl controller runs: never counted as silent."""


def assess(snap: dict[str, Any], listened_s: float) -> dict[str, Any]:
    """``snap`` with what a dead bus looks like made explicit: ``silent`` per message (no frame while
    listening; its ``stale`` is then true too), ``listened_s``, the list ``silent``/``stale`` of the nodes'
    messages, ``bus.silent`` (no frame at all) and ``ok`` (the ``--check`` verdict)."""
    silent: list[str] = []
    stale: list[str] = []
    for name, m in snap["messages"].items():
        m["silent"] = m["frames"] == 0
        if m["silent"]:
            m["stale"] = True
        if OWN_NODE in m["sender"].split(","):
            continue
        if m["silent"]:
            silent.append(name)
        elif m["stale"]:
            stale.append(name)
    snap["listened_s"] = listened_s
    snap["silent"] = silent
    snap["stale"] = stale
    snap["bus"]["silent"] = snap["frames"] == 0
    snap["ok"] = bool(snap["bus"]["ok"]) and not snap["bus"]["silent"] and not silent and not stale
    return snap


def render(snap: dict[str, Any]) -> Group:
    t = Table(
        title=f"CAN bus — {snap['frames']} frames, load {100 * snap['bus_load']:.1f} % (worst-case stuffing)"
    )
    for col in ("ID", "message", "sender", "Hz", "expected", "frames", "ctr err", "errors", "age s"):
        t.add_column(col, no_wrap=True)
    t.add_column("last values", overflow="fold", min_width=20)
    for name, m in snap["messages"].items():
        bad = m["counter_errors"] or m["errors"] or m["stale"]
        own = OWN_NODE in m["sender"].split(",")
        style = "dim" if own and not m["frames"] else ("red" if bad else "")
        age = "silent" if m.get("silent") else ("" if m["age_s"] is None else f"{m['age_s']:.3f}")
        last = " ".join(f"{k}={_fmt(v)}" for k, v in m["last"].items() if k != "Counter")
        t.add_row(
            m["id"],
            name,
            m["sender"],
            f"{m['rate_hz']:.1f}",
            f"{m['expected_hz']:.0f}",
            str(m["frames"]),
            str(m["counter_errors"]),
            str(m["errors"]),
            age,
            last,
            style=style,
        )
    bus = snap["bus"]
    flags = [k for k in ("bus_off", "error_passive", "error_warning", "bus_gone") if bus[k]]
    h = Table.grid(padding=(0, 2))
    if bus.get("silent"):
        state = (
            f"[red]silent: no frames in {snap.get('listened_s', 0.0):.1f} s[/] (nodes powered? interface up?)"
        )
    elif flags or not bus["ok"]:
        state = f"[red]{', '.join(flags) or 'fault'}[/]"
    elif snap.get("silent") or snap.get("stale"):
        quiet = [*snap.get("silent", []), *snap.get("stale", [])]
        state = f"[red]{len(quiet)} node message(s) silent or stale[/]: {', '.join(quiet)}"
    else:
        state = "OK"
    h.add_row(
        "bus:",
        state,
        f"error frames {bus['error_frames']}",
        f"unknown IDs {bus['unknown_ids']}",
        f"rx errors {bus['rx_errors']}",
        f"last: {bus['last_error'] or '-'}",
    )
    if snap["unknown_ids"]:
        h.add_row("unknown:", " ".join(f"{k}×{v}" for k, v in snap["unknown_ids"].items()))
    return Group(t, h)


def run(args: argparse.Namespace) -> int:
    from rigctl.can.bus import open_bus
    from rigctl.can.dbc import load_dbc
    from rigctl.can.export import CandumpExporter
    from rigctl.can.monitor import BusMonitor
    from rigctl.config import load_rig_config

    cfg = load_rig_config(args.rig).can
    update = {
        k: v for k, v in (("interface", args.interface), ("channel", args.channel), ("dbc", args.dbc)) if v
    }
    cfg = cfg.model_copy(update=update)
    db = load_dbc(cfg.dbc)
    snapshot_mode = args.once or args.json or args.check
    duration = args.duration if args.duration is not None else (1.0 if snapshot_mode else None)
    monitor = BusMonitor(db, bitrate=cfg.bitrate)
    bus = open_bus(cfg, filters=[], db=db)
    dump = CandumpExporter(args.candump, channel=cfg.channel) if args.candump else None
    err = Console(stderr=True)
    t0 = time.monotonic()
    end = t0 + duration if duration is not None else float("inf")

    def pump(until: float) -> None:
        while True:
            now = time.monotonic()
            if now >= until:
                return
            try:
                msg = bus.recv(min(0.05, until - now))
            except Exception as exc:  # the bus went away: show it, keep the view up
                monitor.health.on_recv_error(exc)
                time.sleep(min(0.05, max(0.0, until - time.monotonic())))
                continue
            if msg is None:
                continue
            monitor.feed(msg, time.monotonic() - t0)
            if dump is not None:
                dump(msg, "rx")

    snap: dict[str, Any] | None = None
    try:
        if snapshot_mode:
            pump(end)
            now = time.monotonic() - t0
            snap = assess(monitor.snapshot(now), now)
            if args.json:
                sys.stdout.write(json.dumps(snap, indent=2) + "\n")
            else:
                Console(width=None if sys.stdout.isatty() else 160).print(render(snap))
        else:
            first = assess(monitor.snapshot(0.0), 0.0)
            with Live(render(first), console=Console(), refresh_per_second=8) as live:
                try:
                    while time.monotonic() < end:
                        pump(min(end, time.monotonic() + args.refresh))
                        now = time.monotonic() - t0
                        monitor.tick(now)
                        live.update(render(assess(monitor.snapshot(now, live_rates=True), now)))
                except KeyboardInterrupt:
                    pass
    finally:
        bus.shutdown()
        if dump is not None:
            dump.close()
            err.print(f"candump log: {args.candump} ({dump.frames} frames)")
    if args.check and snap is not None and not snap["ok"]:
        return EXIT_FAULT
    return EXIT_OK
