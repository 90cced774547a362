"""A small external WSP ECU: a separate CAN node that answers rigctl's WSP_INPUTS with WSP_COMMAND.

It stands for the real device under test (``antiskid.controller: external`` in a manoeuvre): it knows only
the CAN contract (``drivers/rig.dbc``, via cantools) and a python-can bus — any interface python-can opens
(socketcan ``vcan0``/``can0``, ``udp_multicast``, …) — and nothing of rigctl.

Its control law is a creepage band: the pressure follows the demand while the creepage estimate stays below
``target_creepage`` and is taken back in proportion to the excess above it. It answers every inputs frame
with the inputs' Counter (rigctl matches the answer to its question by it) and sends its heartbeat
HB_WSP_ECU every 100 ms of the inputs' time, just before the answer it precedes.

For tests it can misbehave on purpose: ``--silent-after S`` stops answering (and heartbeating) S seconds
into the brake; ``--implausible-bar P --implausible-at S --implausible-count N`` commands P bar for N answers.

    python examples/ecu/wsp_ecu.py --interface socketcan --channel vcan0 [--dbc drivers/rig.dbc] [--record F]

Once its bus is open it prints one line (``wsp_ecu: listening on ...``): a process that starts it waits for
that line instead of sleeping (tests/vcan/test_vcan_ecu.py).
"""

from __future__ import annotations

import argparse
import math
import signal
import threading
from dataclasses import dataclass, field
from pathlib import Path

import can
import cantools

DBC = Path(__file__).resolve().parents[2] / "drivers" / "rig.dbc"
HB_PERIOD_S = 0.1


@dataclass
class Misbehaviour:
    silent_after_s: float | None = None
    implausible_bar: float | None = None
    implausible_at_s: float = 0.5
    implausible_count: int = 3


@dataclass
class WspEcu:
    """The ECU's logic: one inputs frame in, the frames to send out (heartbeat if due, then the command)."""

    db: cantools.database.can.Database
    target_creepage: float = 0.01
    release_gain_bar_per_s: float = 30_000.0
    reapply_rate_bar_s: float = 16.0
    misbehave: Misbehaviour = field(default_factory=Misbehaviour)
    sent: list[tuple[float, int, float]] = field(default_factory=list)
    """(inputs' timestamp, counter, pressure command) of every answer, for tests."""

    def __post_init__(self) -> None:
        self.inputs = self.db.get_message_by_name("WSP_INPUTS")
        self.command = self.db.get_message_by_name("WSP_COMMAND")
        self.heartbeat = self.db.get_message_by_name("HB_WSP_ECU")
        self.p_bar = 0.0
        self.t_prev: float | None = None
        self.t_first: float | None = None
        self.t_hb = -math.inf
        self.hb_counter = 0
        self.uptime_s = 0.0
        self.implausible_left = self.misbehave.implausible_count

    def on_frame(self, msg: can.Message) -> list[can.Message]:
        if msg.arbitration_id != self.inputs.frame_id or msg.is_error_frame:
            return []
        v = self.inputs.decode(msg.data, decode_choices=False)
        t = msg.timestamp
        if self.t_first is None or (self.t_prev is not None and t - self.t_prev > 0.5):
            self.t_first = t  # a new brake application
            self.p_bar = 0.0
        brake_s = t - self.t_first
        dt = 0.0 if self.t_prev is None else min(max(t - self.t_prev, 0.0), 0.05)
        self.t_prev = t  # also while silent: a gap in the inputs, not in the answers, is a new brake
        m = self.misbehave
        if m.silent_after_s is not None and brake_s >= m.silent_after_s:
            return []
        out = []
        if t - self.t_hb >= HB_PERIOD_S:
            self.t_hb = t
            self.uptime_s += HB_PERIOD_S
            data = self.heartbeat.encode(
                {
                    "State": 1,
                    "Errors": 0,
                    "UptimeS": min(int(self.uptime_s), 65535),
                    "Counter": self.hb_counter,
                }
            )
            self.hb_counter = (self.hb_counter + 1) % 16
            out.append(
                can.Message(
                    timestamp=t, arbitration_id=self.heartbeat.frame_id, data=data, is_extended_id=False
                )
            )
        demand = float(v["Demand"])
        excess = float(v["Creepage"]) - self.target_creepage
        if float(v["RefSpeed"]) < 0.5:
            self.p_bar = demand
        elif excess > 0:
            self.p_bar -= self.release_gain_bar_per_s * excess * dt
        else:
            self.p_bar += self.reapply_rate_bar_s * dt
        self.p_bar = min(max(self.p_bar, 0.0), demand)
        cmd = 0.0 if self.p_bar < 1.0 else self.p_bar  # the valve regulates 1–8 bar, or vents
        if m.implausible_bar is not None and brake_s >= m.implausible_at_s and self.implausible_left > 0:
            self.implausible_left -= 1
            cmd = m.implausible_bar
        cmd = round(cmd / 0.005) * 0.005
        data = self.command.encode(
            {"PressureCmd": cmd, "Active": int(cmd < demand), "Counter": int(v["Counter"])}
        )
        out.append(
            can.Message(timestamp=t, arbitration_id=self.command.frame_id, data=data, is_extended_id=False)
        )
        self.sent.append((t, int(v["Counter"]), cmd))
        return out


def serve(bus: can.BusABC, ecu: WspEcu, stop: threading.Event) -> None:
    """Answer until ``stop`` is set (the ECU's main loop; run it in a thread or as the process's main)."""
    while not stop.is_set():
        msg = bus.recv(0.05)
        if msg is None:
            continue
        for out in ecu.on_frame(msg):
            bus.send(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--interface", default="socketcan")
    ap.add_argument("--channel", default="vcan0")
    ap.add_argument("--dbc", type=Path, default=DBC)
    ap.add_argument("--target-creepage", type=float, default=0.01)
    ap.add_argument("--silent-after", type=float, default=None, metavar="S")
    ap.add_argument("--implausible-bar", type=float, default=None, metavar="P")
    ap.add_argument("--implausible-at", type=float, default=0.5, metavar="S")
    ap.add_argument("--implausible-count", type=int, default=3, metavar="N")
    ap.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="FILE",
        help="when stopped, write every answer as CSV: inputs' timestamp, counter, pressure command (bar)",
    )
    a = ap.parse_args()
    db = cantools.database.load_file(str(a.dbc))
    ecu = WspEcu(
        db,
        target_creepage=a.target_creepage,
        misbehave=Misbehaviour(a.silent_after, a.implausible_bar, a.implausible_at, a.implausible_count),
    )
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())  # stopped like Ctrl-C: the record is still written
    # only its inputs reach it (kernel filters on SocketCAN): an ECU does not decode the whole bus
    only_inputs = [{"can_id": ecu.inputs.frame_id, "can_mask": 0x7FF, "extended": False}]
    with can.Bus(interface=a.interface, channel=a.channel, can_filters=only_inputs) as bus:
        # the readiness handshake: from this line on, every WSP_INPUTS frame on the bus is answered
        print(f"wsp_ecu: listening on {a.interface} {a.channel}", flush=True)
        try:
            serve(bus, ecu, stop)
        except KeyboardInterrupt:
            stop.set()
        finally:
            if a.record is not None:
                a.record.write_text("".join(f"{t!r},{c},{p!r}\n" for t, c, p in ecu.sent))


if __name__ == "__main__":
    main()
