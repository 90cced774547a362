"""Phase logic alone, driven by plain values."""

from __future__ import annotations

import pytest

from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.phases import Phase, PhaseInputs, Sequencer


def _seq(**kw: object) -> Sequencer:
    m = Manoeuvre.model_validate({"v0_kmh": 100, "axle_load_t": 12, **kw})
    return Sequencer(
        m,
        v0_mps=12.42,
        stop_speed_mps=0.05,
        stop_hold_s=0.01,
        preflight_timeout_s=1.0,
        release_vented_bar=0.3,
    )


def _inp(t: float, v: float, *, torque: bool = False, ok: bool = True, p: float = 0.0) -> PhaseInputs:
    return PhaseInputs(t_s=t, roller_speed_mps=v, drive_torque_on=torque, preflight_ok=ok, pressure_bar=p)


def test_full_sequence_and_brake_law() -> None:
    s = _seq(brake={"pressure_bar": 6.0, "ramp_s": 1.0}, spinup={"settle_s": 0.1, "coast_s": 0.05})
    out = s.step(_inp(0.0, 0.0))
    assert s.phase is Phase.SPINUP and out.transition == "phase preflight -> spinup"
    assert out.demand.drive_enable and out.demand.drive_speed_setpoint_mps == pytest.approx(12.42)
    s.step(_inp(1.0, 6.0, torque=True))
    assert s.phase is Phase.SPINUP
    s.step(_inp(2.0, 12.40, torque=True))
    assert s.phase is Phase.SETTLE
    s.step(_inp(2.11, 12.41, torque=True))
    assert s.phase is Phase.COAST
    out = s.step(_inp(2.12, 12.41, torque=True))
    assert out.demand.drive_torque_off and out.demand.pressure_bar == 0.0
    s.step(_inp(2.20, 12.41, torque=False))
    assert s.phase is Phase.BRAKE and s.brake_start_s == pytest.approx(2.20)
    out = s.step(_inp(2.70, 11.0))
    assert out.brake_demand_bar == pytest.approx(3.0)
    out = s.step(_inp(3.70, 5.0))
    assert out.brake_demand_bar == pytest.approx(6.0)
    s.step(_inp(5.00, 0.04))
    s.step(_inp(5.02, 0.0, p=6.0))
    assert s.phase is Phase.RELEASE and s.stop_s == pytest.approx(5.00)
    out = s.step(_inp(5.3, 0.0, p=6.0))
    assert out.demand.pressure_bar == 6.0  # held after stop
    out = s.step(_inp(5.6, 0.0, p=0.1))
    assert s.phase is Phase.DONE and out.demand.pressure_bar == 0.0 and s.finished


def test_brake_not_started_while_drive_reports_torque() -> None:
    s = _seq(spinup={"settle_s": 0.0, "coast_s": 0.0})
    s.step(_inp(0.0, 0.0))
    s.step(_inp(0.1, 12.42, torque=True))
    s.step(_inp(0.2, 12.42, torque=True))
    assert s.phase is Phase.COAST
    for t in (0.3, 0.4, 0.5):
        s.step(_inp(t, 12.42, torque=True))
        assert s.phase is Phase.COAST


def test_preflight_timeout_and_spinup_timeout_are_faults() -> None:
    s = _seq()
    s.step(_inp(0.0, 0.0, ok=False))
    assert s.fault is None
    s.step(_inp(1.5, 0.0, ok=False))
    assert s.fault is not None and "pre-flight" in s.fault.text
    s = _seq(spinup={"timeout_s": 2.0})
    s.step(_inp(0.0, 0.0))
    s.step(_inp(2.5, 3.0, torque=True))
    assert s.fault is not None and "spin-up" in s.fault.text


def test_trip_is_final() -> None:
    s = _seq()
    s.step(_inp(0.0, 0.0))
    assert s.trip(0.1) == "phase spinup -> safe"
    assert s.trip(0.2) is None
    out = s.step(_inp(0.3, 5.0))
    assert s.phase is Phase.SAFE and not out.demand.drive_enable and out.demand.pressure_bar == 0.0


def test_brake_starts_only_within_a_tenth_of_a_percent_of_v0() -> None:
    """The spin-up lands within ±1 %, but the drive lets go only once the roller has held ±0.1 % of V0 for
    settle_s, and the brake starts only if the coasting roller is still within ±0.2 % (else: settle again)."""
    s = _seq(spinup={"settle_s": 0.1, "coast_s": 0.05})
    s.step(_inp(0.0, 0.0))
    s.step(_inp(1.0, 12.42 * 1.008, torque=True))
    assert s.phase is Phase.SETTLE
    for k in range(1, 30):  # 0.8 % high: inside the old ±2 % band, outside ±0.1 %
        s.step(_inp(1.0 + 0.01 * k, 12.42 * 1.008, torque=True))
    assert s.phase is Phase.SETTLE
    s.step(_inp(1.30, 12.42 * 1.0005, torque=True))
    s.step(_inp(1.41, 12.42 * 1.0005, torque=True))
    assert s.phase is Phase.COAST
    s.step(_inp(1.47, 12.42 * 1.003, torque=False))  # drifted while coasting: the drive takes it back
    assert s.phase is Phase.SETTLE and s.brake_start_s is None
    s.step(_inp(1.48, 12.42, torque=True))
    s.step(_inp(1.59, 12.42, torque=True))
    assert s.phase is Phase.COAST
    s.step(_inp(1.65, 12.42 * 0.999, torque=False))
    assert s.phase is Phase.BRAKE


def test_preflight_trip_names_what_is_missing() -> None:
    """The pre-flight trip says what pre-flight waited for (the nodes missing), not only that it failed."""
    s = _seq()
    why = "drive stale; no heartbeat from DRIVE, VALVE"
    s.step(PhaseInputs(0.0, 0.0, False, False, 0.0, why))
    s.step(PhaseInputs(1.5, 0.0, False, False, 0.0, why))
    assert s.fault is not None and s.fault.text == f"pre-flight checks did not pass: {why}"
