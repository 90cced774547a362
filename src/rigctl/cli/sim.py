"""``rigctl sim``: the simulated plant as its own process on wall-clock time, talking over a real bus.

Another process (``rigctl run --backend can --interface socketcan --channel vcan0``, ``rigctl monitor``,
``cantools monitor``...) sees the rig's nodes on that bus exactly as it would see the rig, except for timing.
Runs until ``--duration`` elapses, Ctrl-C, or SIGTERM; prints a summary (JSON with ``--json``).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from types import FrameType
from typing import Any

from rigctl.base.outcome import EXIT_INVALID_INPUT, EXIT_OK
from rigctl.cli.common import add_rig_option, load_scenario_arg


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "sim",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--interface", default="socketcan", help="python-can interface (default: socketcan)")
    p.add_argument("--channel", default="vcan0", help="bus channel (default: vcan0)")
    p.add_argument(
        "--scenario", default=None, metavar="NAME|FILE", help="plant scenario by name or file (default: dry)"
    )
    p.add_argument(
        "--axle-load-t", type=float, default=12.0, help="full-scale axle load the rig is set up for, t"
    )
    p.add_argument(
        "--duration", type=float, default=None, help="stop after this many seconds (default: run on)"
    )
    p.add_argument(
        "--seed", type=int, default=None, help="seed of the noise (default: sim.seed of the config)"
    )
    add_rig_option(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout, nothing else")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.duration is not None and args.duration <= 0:
        print("rigctl sim: error: --duration must be > 0", file=sys.stderr)
        return EXIT_INVALID_INPUT
    if not 0.0 < args.axle_load_t <= 25.0:
        print(
            "rigctl sim: error: --axle-load-t must be in (0, 25] t (the rig's design limit)", file=sys.stderr
        )
        return EXIT_INVALID_INPUT
    from rigctl.can.bus import open_bus
    from rigctl.config import load_rig_config
    from rigctl.model.similitude import axle_load_t_to_rig_kg
    from rigctl.sim.plant import RIGCTL, SimPlant

    rig = load_rig_config(args.rig)
    scenario, scenario_path = load_scenario_arg(args.scenario)
    mass_kg = axle_load_t_to_rig_kg(args.axle_load_t)
    bus_cfg = rig.can.model_copy(update={"interface": args.interface, "channel": args.channel})
    from rigctl.can.dbc import load_dbc

    db = load_dbc(rig.can.dbc)
    from rigctl.can.bus import filters_for

    rx_ids = sorted(m.frame_id for m in db.messages if RIGCTL in m.senders)
    bus = open_bus(bus_cfg, filters=filters_for(rx_ids))  # a BusError says what to do (exit 2)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    old_int = signal.signal(signal.SIGINT, on_signal)
    old_term = signal.signal(signal.SIGTERM, on_signal)
    timer: threading.Timer | None = None
    try:
        plant = SimPlant(rig, scenario, bus, mass_kg=mass_kg, seed=args.seed, dbc=db)
        print(
            f"rigctl sim: plant on {args.interface}/{args.channel}, {mass_kg:.0f} kg "
            f"({args.axle_load_t:g} t/axle), scenario {scenario_path.stem}; "
            "Ctrl-C to stop",
            file=sys.stderr,
        )
        if args.duration is not None:
            timer = threading.Timer(args.duration, stop.set)
            timer.daemon = True
            timer.start()
        plant.run_realtime(stop)
    finally:
        if timer is not None:
            timer.cancel()
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        bus.shutdown()
    summary = {
        "t_s": round(plant.t_s, 6),
        "frames_sent": plant.frames_sent,
        "commands_received": plant.commands_received,
        "late_frames": plant.late_frames,
        "brake_t_s": plant.brake_t_s,
        "faults": [
            {"t_s": e.t_s, "kind": e.kind, "target": e.target, "action": e.action} for e in plant.fault_events
        ],
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"rigctl sim: ran {summary['t_s']:.3f} s, sent {summary['frames_sent']} frames, "
            f"received {summary['commands_received']} commands, {summary['late_frames']} late frames",
            file=sys.stderr,
        )
    return EXIT_OK
