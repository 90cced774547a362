"""``Sequencer.brake_law_bar`` writes ``min(1.0, max(0.0, tau / ramp))`` out as comparisons (issue 10's sixth
pass, every braking cycle): the same float as the builtins, before the brake, on the ramp, after it, at its
ends and for a NaN time."""

from __future__ import annotations

import math

import pytest

from rigctl.base.paths import data_root
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.phases import Sequencer


@pytest.mark.parametrize("ramp_s", [0.0, 0.2, 1.0])
def test_brake_law_equals_the_builtins(ramp_s: float) -> None:
    m = load_manoeuvre(data_root() / "configs" / "manoeuvres" / "paper-150kmh-12t.yaml")
    m = m.model_copy(update={"brake": m.brake.model_copy(update={"ramp_s": ramp_s})})
    s = Sequencer(m, v0_mps=41.0, stop_speed_mps=0.05, stop_hold_s=0.2, preflight_timeout_s=10.0)
    s.brake_start_s = 3.0
    for t in [-1.0, 2.999, 3.0, 3.0 + 1e-12, 3.05, 3.1, 3.2, 3.2000001, 3.5, 4.0, 4.5, 100.0, math.nan]:
        tau = t - 3.0
        frac = 1.0 if ramp_s <= 0 else min(1.0, max(0.0, tau / ramp_s))
        assert repr(s.brake_law_bar(t)) == repr(m.brake.pressure_bar * frac), t


def test_each_phases_demand_without_brake_is_built_once_and_equals_a_fresh_one() -> None:
    """Outside braking ``_demand`` hands back one ``Demand`` per phase (built at its first cycle) instead of
    a new one every cycle: each equals, field by field and to the bit, what ``_new_demand`` builds, and a
    brake pressure (a positive one, or a -0.0 or an int 0 that only compare equal to 0.0) always gets the
    sequencer's braking demand, refilled with every field as a fresh one would have them, carrying it as given."""
    from rigctl.control.phases import Phase

    m = load_manoeuvre(data_root() / "configs" / "manoeuvres" / "paper-150kmh-12t.yaml")
    s = Sequencer(m, v0_mps=41.0, stop_speed_mps=0.05, stop_hold_s=0.2, preflight_timeout_s=10.0)

    def bits(d: object) -> tuple[object, ...]:
        return tuple(
            (type(v), repr(v))
            for v in (d.pressure_bar, d.drive_enable, d.drive_speed_setpoint_mps, d.drive_torque_off)  # type: ignore[attr-defined]
        )

    for phase in Phase:
        s.phase = phase
        first = s._demand(0.0)
        assert s._demand(0.0) is first
        assert bits(first) == bits(s._new_demand(phase, 0.0))
        for p in (-0.0, 0, 3.5):
            d = s._demand(p)  # type: ignore[arg-type]
            assert d is not first and bits(d) == bits(s._new_demand(phase, p)), (phase, p)  # type: ignore[arg-type]
            assert (type(d.pressure_bar), repr(d.pressure_bar)) == (type(p), repr(p))


def test_step_refills_one_output_equal_to_a_fresh_build() -> None:
    """``step`` hands back the sequencer's one ``PhaseOutput`` (refilled, not built, every cycle) whose fields
    are, to the bit, what ``PhaseOutput(_demand(brake_bar), brake_bar, transition)`` gave: through the brake
    phase (a demand with pressure every cycle) and into release."""
    from rigctl.control.phases import Phase, PhaseInputs

    m = load_manoeuvre(data_root() / "configs" / "manoeuvres" / "paper-150kmh-12t.yaml")
    s = Sequencer(m, v0_mps=41.0, stop_speed_mps=0.05, stop_hold_s=0.2, preflight_timeout_s=10.0)
    s.phase, s.t_phase_s, s.brake_start_s = Phase.BRAKE, 0.0, 0.0
    first = None
    for k in range(1, 200):
        t = 0.01 * k
        v = 0.0 if k > 150 else 10.0
        out = s.step(PhaseInputs(t, v, False, True, 3.0))
        first = first or out
        assert out is first
        bar = s._brake_demand_bar(t)
        assert repr(out.brake_demand_bar) == repr(bar)
        fresh = s._new_demand(s.phase, bar)
        got = out.demand
        assert [
            (type(x), repr(x))
            for x in (got.pressure_bar, got.drive_enable, got.drive_speed_setpoint_mps, got.drive_torque_off)
        ] == [
            (type(x), repr(x))
            for x in (
                fresh.pressure_bar,
                fresh.drive_enable,
                fresh.drive_speed_setpoint_mps,
                fresh.drive_torque_off,
            )
        ]
    assert s.phase is Phase.RELEASE
