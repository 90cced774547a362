"""Caliper (eqs. 2–4) and valve against hand-computed values."""

from __future__ import annotations

import math

import pytest

from rigctl.model.caliper import (
    PistonState,
    brake_torque_nm,
    pad_force_for_torque,
    pad_friction_force,
    piston_rate,
    piston_step,
    pressure_for_torque_bar,
    torque_for_pressure_nm,
)
from rigctl.model.params import CaliperParams, ValveParams
from rigctl.model.valve import Valve, regulated_target_bar

CP = CaliperParams()


def test_pad_friction_eq4_hand_values() -> None:
    # F = vχ / sqrt(1 + (vχ/(μ F_N))²)
    v, fn = 1e-4, 100.0
    z = v * 1e6
    assert pad_friction_force(v, fn, 0.4, 1e6) == pytest.approx(z / math.sqrt(1 + (z / 40.0) ** 2))
    # sliding: Coulomb limit μ F_N; standstill: zero; odd
    assert pad_friction_force(1.0, fn, 0.4, 1e6) == pytest.approx(40.0, rel=1e-6)
    assert pad_friction_force(0.0, fn, 0.4, 1e6) == 0.0
    assert pad_friction_force(-1.0, fn, 0.4, 1e6) == pytest.approx(-40.0, rel=1e-6)
    assert pad_friction_force(1.0, 0.0, 0.4, 1e6) == 0.0


def test_torque_step_of_table3() -> None:
    """NOTES: Table 3's torques step by 5.8 Nm = 2 × 0.4 × 100 N × 0.0725 m."""
    assert pad_force_for_torque(5.8, CP) == pytest.approx(100.0)
    assert brake_torque_nm(50.0, 100.0, CP) == pytest.approx(5.8, rel=1e-6)
    # eq. 3: 8 bar on the 32 mm piston = 643 N -> 37.3 Nm, above every sliding threshold of Table 3
    assert torque_for_pressure_nm(8.0, CP) == pytest.approx(2 * 0.4 * 0.0725 * 8e5 * 8.04e-4)
    assert pressure_for_torque_bar(torque_for_pressure_nm(3.3, CP), CP) == pytest.approx(3.3)


def test_piston_closes_clearance_then_holds_eq3_force() -> None:
    st = PistonState()
    for _ in range(200):  # 0.2 s at 1 ms
        st = piston_step(st, 5.0, 1e-3, CP)
    assert st.x_m > CP.clearance_m
    assert st.pad_force_n == pytest.approx(5e5 * CP.piston_area_m2, rel=1e-6)
    # the offline rate agrees at the same steady state
    xdot, fn = piston_rate(st.x_m, 5.0, CP)
    assert xdot == pytest.approx(0.0, abs=1e-9)
    assert fn == pytest.approx(st.pad_force_n, rel=1e-6)
    # vented: the pad force decays to zero and the piston rests at the pad
    for _ in range(200):
        st = piston_step(st, 0.0, 1e-3, CP)
    assert st.pad_force_n == pytest.approx(0.0, abs=1e-6)
    assert st.x_m == pytest.approx(CP.clearance_m, abs=1e-9)


def test_piston_no_force_inside_the_clearance() -> None:
    st = piston_step(PistonState(), 1.0, 1e-3, CP)  # 80 N drive, 4000 N s/m drag: 20 µm in 1 ms
    assert st.pad_force_n == 0.0
    assert st.x_m == pytest.approx(1e5 * CP.piston_area_m2 * 1e-3 / CP.piston_drag_n_s_per_m, rel=1e-6)


def test_valve_regulation_range() -> None:
    assert regulated_target_bar(0.5, 1.0, 8.0) == 0.0  # below 1 bar: vent
    assert regulated_target_bar(1.0, 1.0, 8.0) == 1.0
    assert regulated_target_bar(12.0, 1.0, 8.0) == 8.0
    assert regulated_target_bar(float("nan"), 1.0, 8.0) == 0.0


def test_valve_dead_time_and_lag() -> None:
    v = Valve(ValveParams(time_constant_s=0.05, dead_time_s=0.01), frame_s=1e-3)
    out = [v.step(5.0) for _ in range(11)]
    assert out[9] == 0.0  # nothing reaches the caliper before the 10 frames of dead time
    assert out[10] == pytest.approx(5.0 * (1 - math.exp(-1e-3 / 0.05)))
    for _ in range(1000):
        p = v.step(5.0)
    assert p == pytest.approx(5.0, rel=1e-6)


def test_valve_stuck_and_live_retuning() -> None:
    v = Valve(ValveParams(time_constant_s=0.0, dead_time_s=0.0), frame_s=1e-3)
    assert v.step(4.0) == pytest.approx(4.0)
    v.stuck_bar = 4.0
    assert v.step(0.0) == 4.0  # a stuck spool ignores the vent
    v.stuck_bar = None
    v.dead_time_s = 0.005
    v.time_constant_s = 0.02
    # healthy again: the caliper vents from the stuck 4 bar with the new time constant
    assert v.step(0.0) == pytest.approx(4.0 * math.exp(-1e-3 / 0.02))


def test_valve_delay_follows_a_live_dead_time() -> None:
    """The delay in frames is rounded once per dead time (not every frame): retuned live (the fault
    injector's slow valve), the next frame already takes the command of the new dead time."""
    v = Valve(ValveParams(time_constant_s=0.0, dead_time_s=0.003), frame_s=1e-3)
    cmds = [1.0 + 0.25 * i for i in range(20)]
    for i, c in enumerate(cmds):
        if i == 10:
            v.dead_time_s = 0.0071
        v.step(c)
        k = round(v.dead_time_s / v.frame_s)
        sent = [0.0, *cmds[: i + 1]]  # vented before the first command
        assert v.pressure_bar == (sent[-1 - k] if k < len(sent) else sent[0]), i


def test_regulated_target_is_the_builtin_min_to_the_bit() -> None:
    """``regulated_target_bar`` writes ``min(cmd_bar, max_bar)`` out as one compare (every frame): the same
    object the builtin gives, at the range's ends, for signed zeros, ±inf and NaN."""
    import math

    from rigctl.model.valve import regulated_target_bar

    for max_bar in (8.0, 0.0, -0.0, math.inf):
        for cmd in (1.0, 7.999, 8.0, 8.5, math.inf, -0.0, 0.0, math.nan, 1e300):
            got = regulated_target_bar(cmd, 0.0, max_bar)
            want = 0.0 if not cmd >= 0.0 else min(cmd, max_bar)
            assert got is want or (type(got), repr(got), math.copysign(1.0, got)) == (
                type(want),
                repr(want),
                math.copysign(1.0, want),
            ), (cmd, max_bar)
