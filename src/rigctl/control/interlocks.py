"""Interlocks: the last stage before the drivers, which no controller can bypass.

They are pure functions of the requested command and what the rig reports, so they are tested alone. The
rules (docs/safety.md):
  1. pressure is never above 8 bar; NaN/inf or negative → vent;
  2. pressure between 0 and 1 bar is never commanded (the valve cannot regulate there) → vent;
  3. no pressure while the drive drives (enabled with torque on, commanded or reported);
  4. in the safe state the drive may only bring the roller to rest (speed set-point 0), never drive it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rigctl.can.limits import VALVE, VALVE_MAX_BAR, VALVE_MIN_BAR

limit_pressure_bar = VALVE.limit
"""The valve's feasible set: 0 (vent) or [1, 8] bar (the DBC's range, :mod:`rigctl.can.limits`)."""


@dataclass
class InterlockCounters:
    clamped_high: int = 0
    vented_low: int = 0
    blocked_by_drive: int = 0
    reasons: dict[str, int] = field(default_factory=dict)


@dataclass(slots=True)
class Demand:
    """What the phase logic and the controller ask for this cycle."""

    pressure_bar: float
    drive_enable: bool
    drive_speed_setpoint_mps: float
    drive_torque_off: bool


def is_plus_zero(x: float) -> bool:
    """``x`` is the float +0.0 (not -0.0, not an int 0): where a reused Demand must equal, to the bit, the one a
    fresh build would give (the interlocks' unchanged demand, the sequencer's no-brake demand per phase)."""
    return type(x) is float and x == 0.0 and math.copysign(1.0, x) > 0.0


def apply_interlocks(
    demand: Demand, *, drive_reports_torque: bool, safe_state: bool, counters: InterlockCounters
) -> Demand:
    """Return the command that may go to the rig."""
    p = demand.pressure_bar
    if math.isfinite(p) and p > VALVE_MAX_BAR:
        counters.clamped_high += 1
    elif math.isfinite(p) and 0.0 < p < VALVE_MIN_BAR:
        counters.vented_low += 1
    p = limit_pressure_bar(p)

    drive_enable = demand.drive_enable
    torque_off = demand.drive_torque_off or not drive_enable
    setpoint = demand.drive_speed_setpoint_mps if drive_enable else 0.0
    if safe_state and setpoint != 0.0:
        counters.reasons["safe_state_setpoint"] = counters.reasons.get("safe_state_setpoint", 0) + 1
        setpoint = 0.0
    drive_driving = (drive_enable and not torque_off) or drive_reports_torque
    if p > 0.0 and drive_driving:
        counters.blocked_by_drive += 1
        p = 0.0
    # Nothing changed (nearly every cycle): the demand itself, not a copy of it (a Demand is never changed
    # once built; building one is ~2.5k instructions). "Unchanged" is to the bit: the same float object, or
    # both positive zeros (the zeros come from different constants), never a -0.0 or an int taken for 0.0.
    dp, ds = demand.pressure_bar, demand.drive_speed_setpoint_mps
    if (
        torque_off is demand.drive_torque_off
        and (p is dp or (p == 0.0 and is_plus_zero(dp)))
        and (setpoint is ds or (setpoint == 0.0 and is_plus_zero(ds)))
    ):
        return demand
    return Demand(p, drive_enable, setpoint, torque_off)  # positionally: every cycle
