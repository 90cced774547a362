"""Interlocks: no request gets past them that the rig must not do."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rigctl.control.interlocks import Demand, InterlockCounters, apply_interlocks, limit_pressure_bar


@pytest.mark.parametrize(
    ("req", "out"),
    [
        (0.0, 0.0),
        (0.5, 0.0),
        (0.999, 0.0),
        (1.0, 1.0),
        (4.2, 4.2),
        (8.0, 8.0),
        (8.01, 8.0),
        (50.0, 8.0),
        (-3.0, 0.0),
        (math.nan, 0.0),
        (math.inf, 0.0),
    ],
)
def test_pressure_is_vent_or_regulated_range(req: float, out: float) -> None:
    assert limit_pressure_bar(req) == out


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_pressure_never_in_forbidden_set(p: float) -> None:
    q = limit_pressure_bar(p)
    assert q == 0.0 or 1.0 <= q <= 8.0


def _demand(p: float, drive: bool) -> Demand:
    return Demand(
        pressure_bar=p, drive_enable=drive, drive_speed_setpoint_mps=10.0, drive_torque_off=not drive
    )


def test_no_brake_while_drive_drives() -> None:
    c = InterlockCounters()
    out = apply_interlocks(_demand(5.0, True), drive_reports_torque=False, safe_state=False, counters=c)
    assert out.pressure_bar == 0.0 and c.blocked_by_drive == 1
    out = apply_interlocks(_demand(5.0, False), drive_reports_torque=True, safe_state=False, counters=c)
    assert out.pressure_bar == 0.0 and c.blocked_by_drive == 2
    out = apply_interlocks(_demand(5.0, False), drive_reports_torque=False, safe_state=False, counters=c)
    assert out.pressure_bar == 5.0


def test_safe_state_lets_the_drive_only_stop_the_roller() -> None:
    """In the safe state a drive request may only decelerate: the set-point is forced to 0."""
    c = InterlockCounters()
    out = apply_interlocks(_demand(0.0, True), drive_reports_torque=False, safe_state=True, counters=c)
    assert out.drive_enable and not out.drive_torque_off and out.drive_speed_setpoint_mps == 0.0
    assert c.reasons["safe_state_setpoint"] == 1
    out = apply_interlocks(_demand(0.0, False), drive_reports_torque=False, safe_state=True, counters=c)
    assert not out.drive_enable and out.drive_torque_off and out.drive_speed_setpoint_mps == 0.0


def test_counters_count_what_was_changed() -> None:
    c = InterlockCounters()
    apply_interlocks(_demand(9.0, False), drive_reports_torque=False, safe_state=False, counters=c)
    apply_interlocks(_demand(0.4, False), drive_reports_torque=False, safe_state=False, counters=c)
    assert (c.clamped_high, c.vented_low) == (1, 1)
