"""``rigctl reset``: the operator's confirmation that clears a latched e-stop on a rig at rest.

The SAFETY node latches the e-stop (a button, the guard, rigctl's request, or rigctl's heartbeat lost when a
run ends) and clears it only on a ``RIGCTL_ESTOP_RESET`` request with every cause gone and the roller at rest
by its own standstill monitor. rigctl asks only when it sees rest itself, from two independent sources (the
roller encoder and the drive's own speed), sending its heartbeat (IDLE, valve vented, torque off) meanwhile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rigctl.control.backend import Backend
from rigctl.drivers.hardware import RigCommand
from rigctl.drivers.safety import ControllerState


@dataclass
class ResetReport:
    cleared: bool
    """The e-stop is not latched at the end (it was cleared, or was not latched at all)."""
    was_latched: bool
    at_rest: bool
    refused: bool
    problem: str = ""


def reset_estop(b: Backend, *, rest_speed_mps: float, period_s: float, timeout_s: float = 2.0) -> ResetReport:
    idle = RigCommand(controller_state=int(ControllerState.IDLE))
    hw = b.hw
    was_latched = False
    at_rest = False
    refused = False
    requested = False
    settle_s = 0.3  # listen first: every node's frames and the chain's state
    for k, r in enumerate(b.hold(idle, timeout_s + settle_s, period_s)):
        t = b.clock.now_s()
        if k * period_s < settle_s:
            continue
        s = r.safety
        if s.stale:
            return ResetReport(False, was_latched, at_rest, refused, "no SAFETY_ESTOP from the safety node")
        was_latched = was_latched or s.estop
        if not s.estop and (requested or not was_latched):
            return ResetReport(True, was_latched, at_rest, refused)
        roller = abs(r.roller.speed_mps) if r.roller.valid and not r.roller.stale else math.nan
        drive = abs(r.drive.speed_mps) if r.drive.valid and not r.drive.stale and r.drive.frames else math.nan
        at_rest = roller < rest_speed_mps and drive < rest_speed_mps  # NaN (a source missing) is not rest
        if not at_rest:
            return ResetReport(
                False,
                was_latched,
                at_rest,
                refused,
                f"rig not confirmed at rest (roller encoder {roller:.3f} m/s, drive {drive:.3f} m/s)",
            )
        refused = s.reset_refused and requested
        hw.request_estop_reset(t)
        requested = True
    problem = "the safety node refused the reset (a cause is still present)" if refused else "no answer"
    return ResetReport(False, was_latched, at_rest, refused, problem)
