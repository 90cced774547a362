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


def _reference(demand: Demand, drive_reports_torque: bool, safe_state: bool) -> tuple[object, ...]:
    """The interlocks as they were written before the unchanged demand was handed back as it is (a fresh
    ``Demand`` every call): what every call must still give, to the bit."""
    p = limit_pressure_bar(demand.pressure_bar)
    drive_enable = demand.drive_enable
    torque_off = demand.drive_torque_off or not drive_enable
    setpoint = demand.drive_speed_setpoint_mps if drive_enable else 0.0
    if safe_state and setpoint != 0.0:
        setpoint = 0.0
    if p > 0.0 and ((drive_enable and not torque_off) or drive_reports_torque):
        p = 0.0
    return (p, drive_enable, setpoint, torque_off)


def _bits(values: tuple[object, ...]) -> tuple[object, ...]:
    """Each value with its type and, for a float, its sign (0.0 and -0.0 are equal but not the same bits)."""
    return tuple((type(v), repr(v)) for v in values)


_PRESSURES = st.one_of(
    st.sampled_from([0.0, -0.0, 0, 1.0, 4.2, 8.0, 8.5, 0.5, math.nan, math.inf]), st.floats(allow_nan=True)
)
_SETPOINTS = st.one_of(st.sampled_from([0.0, -0.0, 0, 12.42]), st.floats(allow_nan=True))


@given(_PRESSURES, st.booleans(), _SETPOINTS, st.booleans(), st.booleans(), st.booleans())
def test_an_unchanged_demand_is_handed_back_and_every_other_is_the_reference(
    p: float, enable: bool, setpoint: float, torque_off: bool, drive_torque: bool, safe: bool
) -> None:
    """``apply_interlocks`` returns the demand itself when the interlocks change nothing (the loop's every
    cycle), else a new one; either way its fields are the reference's to the bit (a -0.0 or an int 0 in the
    demand is never passed through as the interlocks' 0.0), and the demand is never changed."""
    demand = Demand(p, enable, setpoint, torque_off)
    before = _bits(
        (demand.pressure_bar, demand.drive_enable, demand.drive_speed_setpoint_mps, demand.drive_torque_off)
    )
    ref = _reference(demand, drive_torque, safe)
    out = apply_interlocks(
        demand, drive_reports_torque=drive_torque, safe_state=safe, counters=InterlockCounters()
    )
    got = (out.pressure_bar, out.drive_enable, out.drive_speed_setpoint_mps, out.drive_torque_off)
    assert _bits(got) == _bits(ref)
    assert (
        _bits(
            (
                demand.pressure_bar,
                demand.drive_enable,
                demand.drive_speed_setpoint_mps,
                demand.drive_torque_off,
            )
        )
        == before
    )
    # handed back exactly when the result is the demand to the bit
    assert (out is demand) == (_bits(ref) == before)


def test_the_loops_every_cycle_demands_are_handed_back() -> None:
    """The spin-up's, the coast's and a braking cycle's demands pass the interlocks as they are."""
    c = InterlockCounters()
    for d in (Demand(0.0, True, 12.42, False), Demand(0.0, False, 0.0, True), Demand(3.7, False, 0.0, True)):
        assert apply_interlocks(d, drive_reports_torque=False, safe_state=False, counters=c) is d
