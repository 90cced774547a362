"""The real-time stepper: agreement with the offline solver at 1 kHz, stability at standstill and lock."""

from __future__ import annotations

import pytest

from rigctl.model.friction import make_law
from rigctl.model.offline import simulate_brake
from rigctl.model.params import PlantParams
from rigctl.model.plant import PlantInputs, PlantTruth
from rigctl.model.stepper import RealtimeStepper

P = PlantParams()


def _brake_with_stepper(law_name: str, v0: float, torque: float) -> tuple[float, float, bool]:
    """Paper manoeuvre on the stepper at 1 kHz: torque ramp over 1 s; stop time/distance from the ramp start,
    interpolated to the stop speed inside the last frame."""
    law = make_law(law_name, 0.4)
    st = RealtimeStepper(P, 96.0, law, frame_s=1e-3)
    prev = st.reset(v0)
    stop = P.counting.stop_speed_mps
    inputs = PlantInputs()
    slid = False
    for _ in range(200_000):
        inputs.brake_torque_cmd_nm = torque * min((prev.t_s + 1e-3) / P.counting.ramp_s, 1.0)
        tr = st.step(inputs)
        slid = slid or tr.creepage > P.counting.slide_creepage
        if tr.roller_speed_mps <= stop:
            f = (prev.roller_speed_mps - stop) / (prev.roller_speed_mps - tr.roller_speed_mps)
            t = prev.t_s + f * (tr.t_s - prev.t_s)
            s = (
                prev.roller_angle_rad + f * (tr.roller_angle_rad - prev.roller_angle_rad)
            ) * P.geometry.roller_radius_m
            return t, s, slid
        prev = tr
    raise AssertionError("the stepper never stopped")


@pytest.mark.parametrize(
    ("law", "v0", "torque"),
    [
        ("fingberg", 12.42, 20.0),
        ("fingberg", 18.63, 31.0),  # close below the sliding threshold
        ("fingberg", 6.21, 33.5),
        ("fingberg", 12.42, 34.0),  # slides and locks
        ("constant", 12.42, 34.0),
    ],
)
def test_fixed_step_agrees_with_offline_within_half_percent(law: str, v0: float, torque: float) -> None:
    ref = simulate_brake(P, 96.0, make_law(law, 0.4), v0, torque_nm=torque)
    t, s, slid = _brake_with_stepper(law, v0, torque)
    assert slid == ref.slid
    assert t == pytest.approx(ref.t_stop_from_ramp_s, rel=0.005)
    assert s == pytest.approx(ref.s_stop_from_ramp_m, rel=0.005)


def _run(st: RealtimeStepper, inputs: PlantInputs, frames: int) -> list[PlantTruth]:
    return [st.step(inputs) for _ in range(frames)]


def test_standstill_with_brake_applied_is_quiet() -> None:
    st = RealtimeStepper(P, 96.0, make_law("fingberg", 0.4))
    st.reset(0.0)
    out = _run(st, PlantInputs(pressure_cmd_bar=8.0), 2000)
    for tr in out:
        assert tr.wheel_omega_radps == 0.0 and tr.roller_omega_radps == 0.0
        assert tr.creep_force_n == 0.0
    assert out[-1].caliper_pressure_bar == pytest.approx(8.0, rel=1e-3)


def test_locked_wheel_and_final_stop_without_chatter() -> None:
    st = RealtimeStepper(P, 96.0, make_law("fingberg", 0.2))
    st.reset(12.42)
    out = _run(st, PlantInputs(pressure_cmd_bar=8.0), 40_000)
    locked = [tr for tr in out if tr.wheel_locked]
    assert locked, "8 bar at μ0 0.2 must lock the wheel"
    # locked: the wheel never turns backwards, and never oscillates between signs
    assert min(tr.wheel_speed_mps for tr in out) > -1e-4
    # stopped at the end: both bodies at rest, quiet over the last second
    tail = out[-1000:]
    assert max(abs(tr.roller_speed_mps) for tr in tail) < 1e-4
    assert max(abs(tr.wheel_speed_mps) for tr in tail) < 1e-4
    roller_dir = [tr.roller_speed_mps >= 0 for tr in out]
    assert roller_dir.count(False) == 0 or all(not d for d in roller_dir[roller_dir.index(False) :])


def test_drive_spins_the_rig_up_and_the_brake_releases() -> None:
    st = RealtimeStepper(P, 96.0, make_law("fingberg", 0.4))
    st.reset(0.0)
    out = _run(st, PlantInputs(roller_drive_torque_nm=60.0), 3000)
    tr = out[-1]
    # rigid rolling: a = T_drive·R / (J_R + J_w·(R/r)²) on the roller surface
    k = st.k
    jeq = k.roller_inertia_kgm2 + k.wheelset_inertia_kgm2 * (k.roller_radius_m / k.wheel_radius_m) ** 2
    expected = 60.0 / jeq * 3.0 * k.roller_radius_m
    assert tr.roller_speed_mps == pytest.approx(expected, rel=2e-3)
    assert abs(tr.creepage) < 0.01
    assert tr.roller_angle_rad > 0 and tr.wheel_angle_rad > 0


def test_set_law_changes_adhesion_limit_and_mu() -> None:
    st = RealtimeStepper(P, 96.0, make_law("fingberg", 0.4))
    a = st.reset(10.0).adhesion_limit_n
    st.set_law(make_law("fingberg", 0.14))
    tr = st.step(PlantInputs())
    assert tr.mu0 == 0.14
    assert tr.adhesion_limit_n == pytest.approx(a * 0.14 / 0.4, rel=0.05)


def test_valve_attributes_are_live() -> None:
    st = RealtimeStepper(P, 96.0, make_law("fingberg", 0.4))
    st.reset(5.0)
    st.valve.stuck_bar = 3.0
    tr = st.step(PlantInputs(pressure_cmd_bar=0.0))
    assert tr.caliper_pressure_bar == 3.0
    st.valve.stuck_bar = None
    st.valve.time_constant_s = 0.0
    st.valve.dead_time_s = 0.0
    assert st.step(PlantInputs(pressure_cmd_bar=6.0)).caliper_pressure_bar == pytest.approx(6.0)


def test_pressure_path_agrees_with_offline() -> None:
    """Valve (lag + dead time) and piston on both integrators: a 5 bar application ramped over 1 s."""
    law = make_law("fingberg", 0.4)
    ref = simulate_brake(P, 96.0, law, 12.42, pressure_bar=5.0)
    st = RealtimeStepper(P, 96.0, law)
    prev = st.reset(12.42)
    inputs = PlantInputs()
    for _ in range(20_000):
        inputs.pressure_cmd_bar = 5.0 * min(prev.t_s / P.counting.ramp_s, 1.0)
        tr = st.step(inputs)
        if tr.roller_speed_mps <= P.counting.stop_speed_mps:
            break
        prev = tr
    assert not ref.slid
    assert tr.t_s == pytest.approx(ref.t_stop_from_ramp_s, rel=2e-3)  # frame-quantised stop
    assert tr.roller_angle_rad * P.geometry.roller_radius_m == pytest.approx(ref.s_stop_from_ramp_m, rel=1e-3)
    assert prev.caliper_pressure_bar == pytest.approx(5.0, rel=1e-3)


def test_brake_holds_against_the_drive_at_standstill() -> None:
    """Brake at 8 bar, 20 Nm of drive: eq. 4's regularised stick holds the rig at a creep speed of about
    F_f/χ (≈ 1e-4 m/s), steady and without sign changes."""
    st = RealtimeStepper(P, 96.0, make_law("fingberg", 0.4))
    st.reset(0.0)
    out = _run(st, PlantInputs(pressure_cmd_bar=8.0, roller_drive_torque_nm=20.0), 3000)
    tail = out[-500:]
    assert max(abs(tr.roller_speed_mps) for tr in tail) < 5e-4
    assert all(tr.wheel_speed_mps >= 0.0 for tr in tail)
    assert tail[-1].roller_speed_mps == pytest.approx(tail[0].roller_speed_mps, rel=1e-3)
    # the brake carries the drive torque through the contact: T_b = 2·F·r = T_drive·r/R
    k = st.k
    assert tail[-1].brake_torque_nm == pytest.approx(20.0 * k.wheel_radius_m / k.roller_radius_m, rel=1e-3)


def test_printed_fingberg_runs_and_slides() -> None:
    """μ(0) = 0 (eq. 9 as printed): the contact is fully saturated at zero slip; no errors, no NaN, and the
    weak law (at most 0.435·μ0) cannot carry 25 Nm (2·μ·N·r needs μ ≥ 0.29)."""
    st = RealtimeStepper(P, 96.0, make_law("fingberg_printed", 0.4))
    st.reset(12.42)
    out = _run(st, PlantInputs(brake_torque_cmd_nm=25.0), 3000)
    assert all(tr.creep_force_n == tr.creep_force_n for tr in out)  # no NaN
    assert any(tr.creepage > 0.05 for tr in out)
    ref = simulate_brake(P, 96.0, make_law("fingberg_printed", 0.4), 12.42, torque_nm=25.0, t_max_s=5.0)
    assert ref.slid


@pytest.mark.parametrize("mu0", [0.05, 0.4])
def test_written_out_default_law_equals_the_call_bit_for_bit(mu0: float) -> None:
    """The sub-step loop writes the default law's shape (Fingberg) out instead of calling it: a spin-up, a
    brake through a slide to a lock and a release give the same floats, frame for frame, as the loop that
    calls ``Fingberg.f``/``Fingberg.df``."""
    law = make_law("fingberg", mu0)
    fast, plain = RealtimeStepper(P, 96.0, law), RealtimeStepper(P, 96.0, law)
    plain._inline_shape = False
    slid = False
    for st in (fast, plain):
        st.reset(0.0)
    inputs = PlantInputs()
    for k in range(6000):
        inputs.roller_drive_torque_nm = 40.0 if k < 2000 else 0.0
        inputs.pressure_cmd_bar = 0.0 if k < 2500 or k > 5000 else 8.0
        a, b = fast.step(inputs), plain.step(inputs)
        assert a == b, k
        slid = slid or a.creepage > 0.2
    assert slid and fast.live == plain.live
