"""``rigctl check``: are all nodes there, at the right rates, with plausible values?

Listens for ``duration_s`` while sending rigctl's own heartbeat (state IDLE, valve vented, drive torque off,
so the nodes see a live controller asking for nothing), then compares every message's measured rate with its
DBC cycle time and each device's reading with what a rig at rest shows.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Any

from rigctl.can.limits import VENTED_BAR
from rigctl.control.backend import Backend
from rigctl.drivers.hardware import RigCommand, RigReadings
from rigctl.drivers.safety import ControllerState

RATE_TOLERANCE = 0.2
"""A message passes when its rate is within ±20 % of 1 / GenMsgCycleTime."""


@dataclass
class MessageCheck:
    name: str
    expected_hz: float
    measured_hz: float
    frames: int
    rejected: int
    counter_errors: int
    ok: bool
    problem: str = ""


@dataclass
class CheckReport:
    ok: bool
    duration_s: float
    messages: list[MessageCheck] = field(default_factory=list)
    values: dict[str, Any] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    def as_json(self) -> dict[str, Any]:
        return asdict(self)


def _values(r: RigReadings) -> tuple[dict[str, Any], list[str]]:
    problems: list[str] = []
    v_w = r.wheel.speed_mps
    v_r = r.roller.speed_mps
    vals: dict[str, Any] = {
        "wheel_speed_mps": v_w,
        "roller_speed_mps": v_r,
        "brake_force_n": r.force.force_n,
        "pressure_bar": r.valve.pressure_bar,
        "drive_speed_mps": r.drive.speed_mps,
        "drive_enabled": r.drive.enabled,
        "estop": r.safety.estop,
        "heartbeats": dict(r.safety.heartbeats),
        "bus_ok": r.bus.ok,
    }
    for name, rd in r.devices():
        if rd.stale:
            problems.append(f"{name}: stale")
        elif not rd.valid:
            problems.append(f"{name}: invalid")
    for node, alive in r.safety.heartbeats.items():
        if not alive:
            problems.append(f"{node}: no heartbeat")
    if r.safety.estop:
        problems.append("e-stop is latched")
    if r.valve.fault:
        problems.append("valve reports a fault")
    if r.drive.fault:
        problems.append("drive reports a fault")
    if math.isfinite(r.valve.pressure_bar) and r.valve.pressure_bar > VENTED_BAR:
        problems.append(f"valve not vented at rest ({r.valve.pressure_bar:.2f} bar)")
    if math.isfinite(r.force.force_n) and abs(r.force.force_n) > 50.0:
        problems.append(f"force beam reads {r.force.force_n:.0f} N at rest (tare or calibrate it)")
    if not r.bus.ok:
        problems.append(f"bus: {r.bus.last_error or 'errors'}")
    return vals, problems


def check_rig(
    b: Backend,
    *,
    duration_s: float = 1.0,
    period_s: float = 0.001,
) -> CheckReport:
    chans = b.hw.rx_channels()
    warm_s = 0.2  # let every node's first frames arrive before counting
    cmd = RigCommand(controller_state=int(ControllerState.IDLE))
    deque(b.hold(cmd, warm_s, period_s), maxlen=0)  # run it, keep nothing
    start_frames = {ch.name: ch.stats.frames for ch in chans}
    r = deque(b.hold(cmd, duration_s, period_s), maxlen=1)[0]  # the last cycle's readings
    msgs: list[MessageCheck] = []
    for ch in chans:
        n = ch.stats.frames - start_frames.get(ch.name, 0)
        expected = 1.0 / ch.cycle_s if ch.cycle_s > 0 else 0.0
        measured = n / duration_s
        ok = expected == 0.0 or abs(measured - expected) <= RATE_TOLERANCE * expected
        problem = "" if ok else f"rate {measured:.1f} Hz, expected {expected:.1f} Hz"
        if ch.stats.rejected:
            ok, problem = False, f"{ch.stats.rejected} frames rejected ({ch.stats.last_error})"
        msgs.append(
            MessageCheck(
                ch.name, expected, measured, n, ch.stats.rejected, ch.stats.counter_errors, ok, problem
            )
        )
    values, problems = _values(r)
    problems = [f"{m.name}: {m.problem}" for m in msgs if not m.ok] + problems
    return CheckReport(
        ok=not problems, duration_s=duration_s, messages=msgs, values=values, problems=problems
    )
