"""Controller unit tests on synthetic state sequences and on a small closed-loop toy plant (no bus, no model)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from antiskid_toyplant import CTX, ToyPlant, run_closed_loop

from rigctl.antiskid import ControllerContext, controller_names, get_controller
from rigctl.antiskid.adhesion import AdhesionMode, AdhesionSeeker
from rigctl.antiskid.common import LowPass, RecentPeak, ReferenceSpeed, ValveShaper, observed_adhesion_force_n
from rigctl.antiskid.wsp import WheelSlideProtection, WspMode
from rigctl.base.errors import ConfigError
from rigctl.base.state import RigState


def _state(t_s: float, v_ref: float, v_wheel: float, **kw: float) -> RigState:
    base = dict(
        t_s=t_s,
        dt_s=1e-3,
        wheel_speed_mps=v_wheel,
        roller_speed_mps=v_ref,
        wheel_accel_mps2=0.0,
        roller_accel_mps2=0.0,
        creepage=(v_ref - v_wheel) / v_ref,
        slide_velocity_mps=v_ref - v_wheel,
        brake_force_n=300.0,
        brake_torque_nm=21.75,
        pressure_bar=4.0,
        pressure_cmd_bar=4.0,
        adhesion_force_n=230.0,
        distance_m=0.0,
        valid=True,
    )
    base.update(kw)
    return RigState(**base)  # type: ignore[arg-type]


def _braking(
    c: AdhesionSeeker, t0: float, n: int, v_ref: float, v_wheel: float, f_n: float, pressure_bar: float
) -> float:
    """``n`` cycles from ``t0`` with the roller at ``v_ref``, the wheel at ``v_wheel`` and the force ``f_n`` braked
    and carried (torque, beam force and adhesion force agreeing), the valve steady at ``pressure_bar``; returns the
    next cycle's time."""
    r = c.ctx.wheel_radius_m
    for k in range(n):
        s = _state(
            t0 + k * 1e-3,
            v_ref,
            v_wheel,
            brake_torque_nm=f_n * r,
            brake_force_n=f_n * r / 0.0725,
            pressure_bar=pressure_bar,
            pressure_cmd_bar=pressure_bar,
            adhesion_force_n=f_n,
        )
        c.update(s, 8.0)
    return t0 + n * 1e-3


def test_registry_names_and_unknown_name() -> None:
    names = controller_names()
    assert {"none", "wsp", "adhesion", "adhesion-wheelref", "default"} <= set(names)
    for n in names:
        c = get_controller(n)
        c.reset(CTX)
        assert c.update(_state(0.0, 10.0, 10.0), 3.0).pressure_cmd_bar >= 0.0
    with pytest.raises(ConfigError, match="unknown anti-skid controller 'nope'"):
        get_controller("nope")


def test_none_passes_the_demand() -> None:
    c = get_controller("none")
    c.reset(CTX)
    out = c.update(_state(0.0, 10.0, 2.0), 8.0)
    assert out.pressure_cmd_bar == 8.0 and not out.active


def test_lowpass_first_order_step() -> None:
    f = LowPass(0.01)
    f.update(0.0, 1e-3)
    for _ in range(10):
        y = f.update(1.0, 1e-3)
    assert y == pytest.approx(1.0 - math.exp(-1.0), rel=1e-9)


def test_observer_recovers_a_known_force() -> None:
    """F = T/r + (J_w/r²)·a: a wheel decelerating at 20 m/s² under 30 Nm transmits less than T/r."""
    f_true = 150.0
    a_w = -20.0
    m_w = CTX.wheel_inertia_kgm2 / CTX.wheel_radius_m**2
    torque = (f_true - m_w * a_w) * CTX.wheel_radius_m
    st = _state(0.0, 10.0, 9.0, brake_torque_nm=torque, wheel_accel_mps2=a_w)
    assert observed_adhesion_force_n(CTX, st) == pytest.approx(f_true, rel=1e-12)


def test_recent_peak_takes_first_point_on_the_plateau() -> None:
    rp = RecentPeak(1.0)
    for k, (f, xi) in enumerate([(100, 0.001), (198, 0.002), (200, 0.003), (150, 0.01)]):
        rp.push(k * 0.01, f, xi)
    f_max, xi = rp.peak_since(0.0)
    assert f_max == 200 and xi == 0.002
    assert math.isnan(rp.peak_since(1.0)[0])


@pytest.mark.parametrize("wanted", [0.2, 0.45, 0.8])
def test_valve_shaper_modulates_vent_and_one_bar_to_the_mean(wanted: float) -> None:
    vs = ValveShaper()
    cmds = np.array([vs.command(wanted, 1e-3) for _ in range(2000)])
    assert set(np.unique(cmds)) <= {0.0, 1.0}
    assert cmds[500:].mean() == pytest.approx(wanted, abs=0.03)
    # a first-order caliper (50 ms) driven by the pulses sits at the wanted pressure with small ripple
    p = 0.0
    ps = []
    for c in cmds:
        p += (c - p) * (1 - math.exp(-1e-3 / 0.05))
        ps.append(p)
    tail = np.array(ps[1000:])
    assert tail.mean() == pytest.approx(wanted, abs=0.03)
    assert tail.max() - tail.min() < 0.12


def test_valve_shaper_regulated_range_and_vent() -> None:
    vs = ValveShaper()
    assert vs.command(3.5, 1e-3) == 3.5
    assert vs.command(9.0, 1e-3) == 8.0
    assert vs.command(0.01, 1e-3) == 0.0
    assert vs.command(float("nan"), 1e-3) == 0.0


def test_wheel_reference_speed_does_not_follow_a_sliding_wheel() -> None:
    ref = ReferenceSpeed(source="wheel", mass_kg=96.0)
    v = 10.0
    for k in range(200):  # rolling, vehicle decelerating 3 m/s² (F/M = 288 N / 96 kg)
        v -= 3.0e-3
        out = ref.update(_state(k * 1e-3, v, v, roller_speed_mps=v), 288.0)
    assert out == pytest.approx(v, abs=1e-9)
    v_w = v
    for k in range(100):  # the wheel falls away at 40 m/s² while the vehicle keeps 3 m/s²
        v -= 3.0e-3
        v_w -= 40e-3
        out = ref.update(_state(0.2 + k * 1e-3, v, v_w, roller_speed_mps=v), 288.0)
    assert v_w < out and abs(out - v) < 0.06


def _slip_ramp(
    ctrl: WheelSlideProtection, slips: list[float], v_ref: float = 10.0
) -> list[tuple[int, float]]:
    ctrl.reset(CTX)
    modes = []
    for k, slip in enumerate(slips):
        st = _state(k * 1e-3, v_ref, v_ref * (1 - slip))
        out = ctrl.update(st, 8.0)
        modes.append((int(ctrl.mode), out.pressure_cmd_bar))
    return modes


def test_wsp_holds_then_dumps_on_a_slip_ramp_then_reapplies_with_hysteresis() -> None:
    ctrl = WheelSlideProtection()
    p = ctrl.params
    up = list(np.linspace(0.0, 0.06, 600))  # slip ramps 0 → 6 % in 0.6 s
    down = list(np.linspace(0.06, 0.0, 300)) + [0.0] * 400
    modes = _slip_ramp(ctrl, up + down)
    v_ref = 10.0
    first_hold = next(k for k, (m, _) in enumerate(modes) if m == WspMode.HOLD)
    first_dump = next(k for k, (m, _) in enumerate(modes) if m == WspMode.DUMP)
    hold_at = max(p.hold_dv_min_mps, p.hold_slip * v_ref) / v_ref
    dump_at = max(p.dump_dv_min_mps, p.dump_slip * v_ref) / v_ref
    assert up[first_hold] >= hold_at - 1e-4 and up[first_hold - 1] < hold_at + 1e-4
    assert up[first_dump] >= dump_at - 1e-4 and up[first_dump - 1] < dump_at + 1e-4
    assert modes[first_dump][1] == 0.0
    # no re-application while the slip is still above the hold threshold on the way down
    slips = up + down
    for k in range(first_dump, len(modes)):
        if modes[k][0] == WspMode.APPLY:
            assert slips[k] < p.release_fraction * hold_at + 1e-9
            break
    else:
        pytest.fail("never re-applied")
    # re-application is gradual: the command rises by at most the re-apply rate per cycle
    k_apply = k
    cmds = [c for _, c in modes[k_apply:]]
    steps = np.diff(cmds)
    assert steps.max() <= p.reapply_rate_bar_s * 1e-3 + 1e-9 or cmds[-1] == 8.0


def test_wsp_release_time_limit_reapplies_even_if_slip_persists() -> None:
    ctrl = WheelSlideProtection()
    modes = _slip_ramp(ctrl, [0.2] * 3000)
    limit = round(ctrl.params.max_release_s / 1e-3)
    assert all(m != WspMode.APPLY for m, _ in modes[5 : limit - 5])
    assert any(m == WspMode.APPLY and c > 0 for m, c in modes[limit : limit + 10])


def test_adhesion_trips_on_a_slide_and_learns_the_peak() -> None:
    """A slide after the force peaked at 300 N: dump, and the target set just below the observed peak."""
    c = get_controller("adhesion")
    c.reset(CTX)
    v = 10.0
    m_w = CTX.wheel_inertia_kgm2 / CTX.wheel_radius_m**2
    out = None
    for k in range(400):
        t = k * 1e-3
        if k < 300:
            f, slide, acc = 300.0 * k / 300, 0.01 * k / 300, 0.0
        else:
            f, slide, acc = 250.0, 0.01 + 2.0 * (k - 300) * 1e-3, -2.0
        torque = (f - m_w * acc) * CTX.wheel_radius_m
        st = _state(t, v, v - slide, brake_torque_nm=torque, wheel_accel_mps2=acc, pressure_bar=4.0)
        out = c.update(st, 8.0)
        if out.internals["mode"] == 2:
            break
    assert out is not None
    assert out.internals["force_target_n"] == pytest.approx(0.95 * 300.0, rel=0.03)
    assert out.internals["drops"] == 0.0  # the force climbed over its top: over-braking, not a drop
    # over-braking by a little: the caliper goes to 60 % of F*'s torque (not a vent) while the slide is shallow
    partial = 0.6 * out.internals["force_target_n"] * CTX.wheel_radius_m / out.internals["torque_per_bar_nm"]
    assert out.pressure_cmd_bar == pytest.approx(partial, rel=0.05)
    # a slide that grows on (past 3 × the trip) is vented
    for k in range(400, 600):
        slide = 0.01 + 2.0 * (k - 300) * 1e-3
        st = _state(k * 1e-3, v, v - slide, brake_torque_nm=250.0 * CTX.wheel_radius_m, pressure_bar=2.0)
        out = c.update(st, 8.0)
    assert out.internals["mode"] == 2 and out.pressure_cmd_bar == 0.0


@pytest.mark.parametrize("mu0", [0.4, 0.2])
def test_adhesion_converges_on_the_peak_of_a_synthetic_curve(mu0: float) -> None:
    plant = ToyPlant(mu0=mu0)
    peak = plant.peak_force_n()
    tr = run_closed_loop(get_controller("adhesion"), plant, 4.0, 8.0)
    f = np.array(tr.force_n[1000:])
    # the toy's peak is sharper than the rig model's (stiffer contact): 85 % of it on average, where no
    # anti-skid transmits ~3 % (locked) and the service WSP ~55 %
    assert f.mean() > 0.85 * peak
    assert min(tr.wheel_mps) > 0.5 * plant.speed_mps  # never near a lock


def test_adhesion_modulates_vent_and_one_bar_where_the_optimum_is_below_one_bar() -> None:
    plant = ToyPlant(mu0=0.07, torque_per_bar_nm=9.3)  # a stronger caliper: 1 bar is too much here
    peak = plant.peak_force_n()
    # the optimum needs less torque than 1 bar gives
    assert peak * 0.092 < plant.torque_per_bar_nm
    tr = run_closed_loop(get_controller("adhesion"), plant, 4.0, 8.0)
    cmds = np.array(tr.cmd_bar[1000:])
    assert set(np.unique(cmds)) <= {0.0, 1.0}
    assert 0.2 < cmds.mean() < 0.9
    assert np.mean(tr.force_n[1000:]) > 0.9 * peak
    assert min(tr.wheel_mps) > 0.5 * plant.speed_mps


def _patch_exit_climb_s(ctx: ControllerContext, **params: float) -> float:
    """Seconds after a μ0 0.07 → 0.4 step (a low-adhesion patch ends at t = 2 s) until the toy's force is
    back at 80 % of the new peak."""
    plant = ToyPlant(mu0=0.4)
    peak = plant.peak_force_n()
    tr = run_closed_loop(
        get_controller("adhesion", params or None),
        plant,
        5.0,
        8.0,
        ctx=ctx,
        mu0_at=lambda t: 0.07 if t < 2.0 else 0.4,
    )
    f = np.array(tr.force_n)
    assert min(tr.wheel_mps) > 0.5 * plant.speed_mps
    above = np.nonzero(f[2000:] > 0.8 * peak)[0]
    return float(above[0]) * 1e-3 if above.size else math.inf


def test_adhesion_stiffness_test_finds_the_end_of_a_low_adhesion_patch_fast() -> None:
    """With the creep stiffness f11 known, the steep part of the new curve is recognised at once (force over
    creepage far above what it was at the learned low peak) and the target climbs as fast as the valve
    follows; without it, the creepage falling at the learned peak's force says the same (``creep_fall``, issue
    12's eighth round); without either, the regulator must wait ``quiet_s`` and probe at 60 %/s."""
    with_f11 = _patch_exit_climb_s(replace(CTX, creep_stiffness_n=ToyPlant().f11_n / 2))
    by_creepage = _patch_exit_climb_s(CTX)
    without = _patch_exit_climb_s(CTX, creep_fall=0.0)
    assert with_f11 < 0.5
    assert by_creepage < 0.5  # 0.34 s
    assert without > 1.0


@pytest.mark.parametrize("probe_low_speed_creep", [0.2, 0.0])
def test_below_the_stiffness_speed_a_peak_carried_far_below_its_creepage_is_probed(
    probe_low_speed_creep: float,
) -> None:
    """At 2.5 m/s σ is not read (``stiffness_min_speed_mps``). A peak learned on μ0 0.08 was held after the
    rail went up to μ0 0.3, F* moving only by the flat-top regulation (≤ +10 %/s). The creepage at that force
    is a small part of the learned peak's, so the probe now asks the rail and the force climbs to its peak."""
    plant = ToyPlant(mu0=0.3, speed_mps=2.5, wheel_speed_mps=2.5)
    peak = plant.peak_force_n()
    ctrl = get_controller("default", {"probe_low_speed_creep": probe_low_speed_creep})
    ctx = replace(CTX, creep_stiffness_n=plant.f11_n / 2)
    tr = run_closed_loop(ctrl, plant, 4.0, 8.0, ctx=ctx, mu0_at=lambda t: 0.08 if t < 1.5 else 0.3)
    mean_after = float(np.mean(tr.force_n[2500:]))
    if probe_low_speed_creep > 0.0:
        assert mean_after > 0.85 * peak  # 258 of 274 N
    else:
        assert mean_after < 0.5 * peak  # 85 N: the μ0 0.08 rail's peak and a slow creep
    assert min(tr.wheel_mps[1600:]) > 0.5 * plant.speed_mps


@pytest.mark.parametrize("creep_fall", [0.65, 0.0])
def test_the_creepage_falling_at_the_learned_peak_says_the_rail_carries_more(creep_fall: float) -> None:
    """μ0 0.1 → 0.3 under a wheel braked at the μ0 0.1 rail's learned peak, at 10 m/s, where σ cannot be read
    (no f11 in the context, as on the stack where the small forces after a patch read σ 0.35–0.6 on a dry
    contact). The same force now needs a much smaller creepage: ``creep_fall`` forgets the learned peak and
    climbs to the new rail's (issue 12, eighth round). Without it the flat-top regulation alone raised F* by a
    few %/s: 0.6 of the new peak 2 s later (stack, ``recovery 0.1-0.4 50km/h 22.5t ramp0.3``: 1.107 → 1.053)."""
    plant = ToyPlant(mu0=0.3)
    peak = plant.peak_force_n()
    ctrl = get_controller("default", {"creep_fall": creep_fall})
    tr = run_closed_loop(ctrl, plant, 4.0, 8.0, mu0_at=lambda t: 0.1 if t < 2.0 else 0.3)
    mean_after = float(np.mean(tr.force_n[3000:]))
    if creep_fall > 0.0:
        assert mean_after > 0.9 * peak  # 250 of 263 N
        assert ctrl.creep_falls >= 1  # type: ignore[attr-defined]
    else:
        assert mean_after < 0.7 * peak  # 160 N
    assert min(tr.wheel_mps[2100:]) > 0.5 * plant.speed_mps


def test_invalid_state_holds_the_last_command() -> None:
    c = get_controller("adhesion")
    c.reset(CTX)
    c.update(_state(0.0, 10.0, 10.0, pressure_bar=0.0), 3.0)
    out = c.update(replace(_state(1e-3, 10.0, 10.0), valid=False), 3.0)
    assert out.pressure_cmd_bar == 3.0


@pytest.mark.parametrize("factor", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("wanted", [0.2, 0.5, 0.8, 0.95])
def test_valve_shaper_mean_is_exact_whatever_the_valve(wanted: float, factor: float) -> None:
    """Issue 12: the mean caliper pressure below 1 bar read ~1.8 % low (0.8 bar) and 7 % high (0.2 bar); with
    the integral term it is the wanted one to 0.2 %, for the model's valve with lag and dead time × factor."""
    from rigctl.config import load_rig_config
    from rigctl.model.valve import Valve

    valve = Valve(load_rig_config().plant.valve, 1e-3)
    valve.time_constant_s *= factor
    valve.dead_time_s *= factor
    vs = ValveShaper()
    ps = np.array([valve.step(vs.command(wanted, 1e-3)) for _ in range(4000)])
    assert ps[1000:].mean() == pytest.approx(wanted, rel=0.002)


@pytest.mark.parametrize("factor", [0.5, 1.0, 2.0])
@pytest.mark.parametrize("wanted", [0.3, 0.75])
@pytest.mark.parametrize("band", [0.1, 0.0])
def test_valve_shaper_refill_from_vent_does_not_overshoot(wanted: float, factor: float, band: float) -> None:
    """Issue 12, seventh round: after a vent the fill runs at 1 bar for tens of ms with a large error, and the
    sigma-delta integral wound up on it: the caliper overshot 0.75 bar wanted to 0.86 (a slide wherever the
    rail's peak needs ~0.8 bar, every 0.15 s on μ0 0.03). With the integral kept to a band near the wanted
    pressure the overshoot is the pulses' ripple, and the mean stays exact."""
    from rigctl.config import load_rig_config
    from rigctl.model.valve import Valve

    valve = Valve(load_rig_config().plant.valve, 1e-3)
    valve.time_constant_s *= factor
    valve.dead_time_s *= factor
    vs = ValveShaper(integral_band_bar=band)
    peaks = []
    means = []
    for _ in range(3):  # vent, then refill to the wanted pressure: three times
        for _ in range(100):
            valve.step(vs.command(0.0, 1e-3))
        ps = np.array([valve.step(vs.command(wanted, 1e-3)) for _ in range(1500)])
        peaks.append(ps[:400].max())
        means.append(ps[700:].mean())
    assert np.mean(means) == pytest.approx(wanted, rel=0.003)
    if factor == 1.0:  # (a faster valve than the model's shows the pulses' larger ripple either way)
        if band > 0.0:
            assert max(peaks) < wanted + 0.04
        elif wanted > 0.5:
            assert max(peaks) > wanted + 0.15  # the old wind-up: 0.95 bar made for 0.75


def test_trim_runs_while_the_shaper_pulses() -> None:
    """Issue 12, seventh round: below 1 bar the command is 0 or 1 bar and the measured pressure never settles
    at it, so the torque trim froze at whatever it held (−0.06 bar held the force at 93 % of F* for seconds).
    'Settled' is now judged against the wanted (mean) pressure while the pulses run: a torque that falls 8 %
    short of the target at the wanted pressure is trimmed up."""
    for on in (True, False):
        c = get_controller("default", {"trim_pulsed_mean": on})
        c.reset(CTX)
        assert isinstance(c, AdhesionSeeker)
        c.mode = AdhesionMode.TRACK
        c.slides = 1
        c.f_target_n = 40.0
        c.f_peak_n = 300.0
        r = CTX.wheel_radius_m
        gain = CTX.brake_torque_per_bar_nm
        wanted0 = 40.0 * r / gain
        assert wanted0 < 1.0
        out = None
        trims = []
        for k in range(600):
            p_bar = wanted0  # the caliper sits at the pulses' mean...
            torque = 0.92 * p_bar * gain  # ...but makes 8 % less torque than the model says
            st = _state(k * 1e-3, 8.0, 8.0, pressure_bar=p_bar, brake_torque_nm=torque)
            out = c.update(st, 8.0)
            c.f_target_n = 40.0  # hold F* (this test is about the trim)
            trims.append(c.trim_bar)
        assert out is not None
        if on:
            assert trims[-1] > 0.5 * 0.08 * wanted0
        else:
            assert trims[-1] == 0.0


@pytest.mark.parametrize(
    ("peak_creepage", "v_mps", "aim"),
    [
        (0.0015, 20.0, 0.75),  # 30 mm/s of slide at the peak (dry, high speed): capped
        (0.001, 13.333, 0.7),  # 13.3 mm/s: 4 mm/s below the peak's slide
        (0.0005, 12.0, 0.6),  # 6 mm/s (μ0 0.07): the noise allows no nearer than the old 0.6
    ],
)
def test_flat_top_aim_nears_the_peak_only_where_its_slide_stands_above_the_noise(
    peak_creepage: float, v_mps: float, aim: float
) -> None:
    ctrl = get_controller("default")
    ctrl.reset(CTX)
    ctrl.peak_creepage = peak_creepage  # type: ignore[attr-defined]
    assert ctrl._creep_ref(v_mps) == pytest.approx(aim, abs=1e-3)  # type: ignore[attr-defined]


@pytest.mark.parametrize(("mu_peak", "dry"), [(0.35, True), (0.18, False)])
def test_flat_top_aims_nearer_the_peak_at_speed_only_on_dry_rail(mu_peak: float, dry: bool) -> None:
    """At the same 30 mm/s of slide at the peak (ξ* 0.15 %, 20 m/s), a learned peak of dry rail (μ 0.35) lets the
    flat-top regulation aim up to 0.85 ξ* at 0.3 /s, one of μ0 0.2 rail (0.18) keeps the 0.75 at 0.15 /s: at 0.8 ξ*
    the dry rail's F* still rises and the other's falls (``creep_dry_min_mu``; a partial recovery onto μ0 0.2 slid
    twice more with the nearer aim there)."""
    ctx = replace(CTX, creep_stiffness_n=5e5, normal_force_n=471.0)
    c = get_controller("default")
    c.reset(ctx)
    assert isinstance(c, AdhesionSeeker)
    c.mode, c.f_peak_n, c.slides = AdhesionMode.TRACK, 2.0 * mu_peak * ctx.normal_force_n, 1
    c.f_target_n = 0.95 * c.f_peak_n
    c.peak_creepage, c.v_ref_mps, c.t_since_slide_s = 0.0015, 20.0, 1.0
    rates = {x: c._probe_rate(x * 0.0015, c.f_target_n, 0.001) for x in (0.7, 0.8)}
    if dry:
        assert rates[0.7] == pytest.approx(0.3 * (0.85 - 0.7))
        assert rates[0.8] > 0.0
    else:
        assert rates[0.7] == pytest.approx(0.15 * (0.75 - 0.7))
        assert rates[0.8] < 0.0
    off = get_controller("default", {"creep_dry_min_mu": 0.0})
    off.reset(ctx)
    assert isinstance(off, AdhesionSeeker)
    off.mode, off.f_peak_n, off.slides, off.f_target_n = c.mode, c.f_peak_n, 1, c.f_target_n
    off.peak_creepage, off.v_ref_mps, off.t_since_slide_s = 0.0015, 20.0, 1.0
    assert off._probe_rate(0.8 * 0.0015, off.f_target_n, 0.001) < 0.0


@pytest.mark.parametrize("settled_band", [0.03, 0.0])
def test_after_over_braking_a_peak_is_forgotten_once_the_force_stands_at_it_on_a_steep_contact(
    settled_band: float,
) -> None:
    """After an over-braking slide the 'curve has changed' test waited 0.3 s (the refill reads stiff). On rail
    that changes every few metres the dry stretch after a patch is shorter than that (2 m at 100 km/h: 0.25 s
    on the stack) and the patch's peak was held over all of it. Once the force has stood at F* for 40 ms the
    refill is over: a contact that reads steep there forgets the peak 0.1 s after the slide."""
    c = get_controller("default", {"stiffer_settled_band": settled_band})
    ctx = replace(CTX, creep_stiffness_n=5e5)
    c.reset(ctx)
    assert isinstance(c, AdhesionSeeker)
    r = ctx.wheel_radius_m
    # as after an over-braking slide that taught a 100 N peak: re-applied at 0.95 of it, the wheel rolling
    c.mode, c.f_peak_n, c.f_target_n, c.slides = AdhesionMode.TRACK, 100.0, 95.0, 1
    c.slide_was_drop, c.t_since_slide_s = False, 0.05
    c.v_learned = 10.0
    forgotten_at = math.nan
    for k in range(150):  # 0.15 s at the peak's force, 0.5 mm/s of slide at 10 m/s: σ ≈ 1.9 (steep)
        s = _state(
            1.0 + k * 1e-3,
            10.0,
            9.9995,
            brake_torque_nm=95.0 * r,
            brake_force_n=95.0 * r / 0.0725,
            pressure_bar=2.0,
            pressure_cmd_bar=2.0,
            adhesion_force_n=95.0,
        )
        c.update(s, 8.0)
        if not math.isfinite(c.f_peak_n) and math.isnan(forgotten_at):
            forgotten_at = c.t_since_slide_s
    if settled_band > 0.0:
        assert forgotten_at < 0.15
    else:
        assert math.isnan(forgotten_at)  # the old wait: not before 0.3 s after the slide


def test_recent_peak_passes_over_non_finite_forces() -> None:
    """A NaN or infinite force in the window is not a peak (it made the plateau NaN: StopIteration)."""
    rp = RecentPeak(1.0)
    for t, f in ((0.0, 10.0), (0.1, math.nan), (0.2, 30.0), (0.3, math.inf), (0.4, 29.9)):
        rp.push(t, f, t)
    assert rp.peak_since(0.0) == (30.0, 0.2)
    only_nan = RecentPeak(1.0)
    only_nan.push(0.0, math.nan, 0.1)
    assert all(math.isnan(x) for x in only_nan.peak_since(0.0))


def _patch_then_dry(exit_push: float, hold_s: float) -> tuple[float, float, int]:
    """The first application slides on a μ0 0.05 patch (learned as over-braking: without f11 no slide is a drop);
    the patch ends ``hold_s`` after the dump began, while the wheel still slides. Returns (the dry rail's peak,
    the mean contact force 0.3–1.0 s after the patch's end, the controller's ``exit_pushes``)."""
    plant = ToyPlant(mu0=0.4)
    dry = plant.peak_force_n()
    plant.mu0 = 0.05
    ctrl = get_controller("default", {"exit_push": exit_push})
    ctrl.reset(CTX)
    state = plant.step(0.0)
    t_dump = t_exit = math.nan
    forces = []
    for _ in range(3000):
        out = ctrl.update(state, 8.0)
        if math.isnan(t_dump) and ctrl.mode == AdhesionMode.DUMP:  # type: ignore[attr-defined]
            t_dump = plant.t_s
        if math.isnan(t_exit) and plant.t_s >= t_dump + hold_s:
            t_exit = plant.t_s
            plant.mu0 = 0.4
        state = plant.step(out.pressure_cmd_bar)
        forces.append(state.adhesion_force_n)
    k = round(t_exit / 1e-3)
    return dry, float(np.mean(forces[k + 300 : k + 1000])), ctrl.exit_pushes  # type: ignore[attr-defined]


@pytest.mark.parametrize("hold_s", [0.02, 0.06])
@pytest.mark.parametrize("exit_push", [1.5, 0.0])
def test_the_push_that_spins_the_wheel_back_up_after_a_patch_unlearns_the_patch_peak(
    exit_push: float, hold_s: float
) -> None:
    """Issue 12, ninth round (``exit_push``): a patch's peak learned on the first slide capped the dry rail after
    it — on the stack, 1 m patches every 4 m at 80 km/h held 55 N over rail carrying 350 N (2.25 × ideal). The
    dry rail pushes the still-sliding wheel back up with several times the patch's peak: the peak is forgotten
    and the brake climbs to the dry rail's (toy plant: 205–220 of 346 N over the next 0.7 s; 42 N without)."""
    dry, mean_after, pushes = _patch_then_dry(exit_push, hold_s)
    if exit_push > 0.0:
        assert pushes == 1
        assert mean_after > 0.5 * dry
    else:
        assert pushes == 0
        assert mean_after < 0.2 * dry


@pytest.mark.parametrize("mu0", [0.05, 0.1, 0.4])
def test_on_uniform_rail_the_recovering_wheel_is_never_pushed_past_the_peak(mu0: float) -> None:
    """On the rail a slide began on, the sliding wheel is pushed back by less than that rail's peak (stack:
    ≤ 0.84 of the learned peak over 28 slides of nine uniform matrix cells): ``exit_push`` never fires."""
    plant = ToyPlant(mu0=mu0)
    ctrl = get_controller("default")
    run_closed_loop(ctrl, plant, 4.0, 8.0)
    assert ctrl.slides >= 1  # type: ignore[attr-defined]
    assert ctrl.exit_pushes == 0  # type: ignore[attr-defined]


@pytest.mark.parametrize(("offset_on", "drop_seen"), [(True, True), (True, False), (False, True)])
def test_the_creepage_offset_seen_at_zero_force_is_taken_out_of_sigma_at_low_speed_after_a_drop(
    offset_on: bool, drop_seen: bool
) -> None:
    """The stack's creepage carries an offset (~6.5e-5) over what the force implies; at 3–4 m/s and 60–70 N it is
    3–4 × the steep part's true creepage and σ read "the top" on rail whose σ is ~1. Read at zero force before the
    first slide (here 8e-5 at 10 m/s), it is taken out of σ below 4 m/s once a drop has been seen: a steep contact
    (σ = 1) then reads ~1, not 0.44; without a drop (uniform rail) or without the estimate σ is read as before."""
    f11 = 5e5
    ctx = replace(CTX, creep_stiffness_n=f11)
    c = get_controller("default", {} if offset_on else {"creep_offset_force_n": 0.0})
    c.reset(ctx)
    assert isinstance(c, AdhesionSeeker)
    r = ctx.wheel_radius_m
    offset = 8e-5
    t = 0.0
    for _ in range(500):  # the brake just applied: no force yet, the offset's slide only
        t += 1e-3
        c.update(_state(t, 10.0, 10.0 * (1.0 - offset), brake_torque_nm=0.0, adhesion_force_n=0.0), 8.0)
    if offset_on:
        assert c.creep_offset == pytest.approx(offset, rel=0.05)
    else:
        assert c.creep_offset == 0.0
    # later in the stop, after slides: 64 N on the steep part at 3.5 m/s (true creepage 0.5·F/f11)
    c.mode, c.slides, c.drops, c.f_peak_n, c.f_target_n = (
        AdhesionMode.TRACK,
        3,
        1 if drop_seen else 0,
        64.0,
        61.0,
    )
    f_n, v = 64.0, 3.5
    xi = 0.5 * f_n / f11 + offset
    for _ in range(200):
        t += 1e-3
        c.update(_state(t, v, v * (1.0 - xi), brake_torque_nm=f_n * r, adhesion_force_n=f_n), 8.0)
    if offset_on and drop_seen:
        assert c.stiffness == pytest.approx(1.0, abs=0.05)
    else:
        assert c.stiffness == pytest.approx(0.5 * f_n / (f11 * xi), abs=0.03)


@pytest.mark.parametrize(("over_valid_steep", "xi_peak"), [(True, 0.003), (False, 0.003), (True, 0.0005)])
def test_a_contact_too_stiff_to_read_keeps_the_steep_part_climb(
    over_valid_steep: bool, xi_peak: float
) -> None:
    """σ above ``stiffness_max_valid`` (the creepage within the encoders' noise at the force carried) is unknown, but it
    cannot be the top of a curve: there the creepage is large. On the stack that is what a dry rail braked at a
    third of its peak reads after a low segment (σ flickering between 1.5 and 'too stiff' at 8 m/s), and taking it
    for 'not steep' took the climb's lead back at every flicker: F* stood at the low segment's force over the
    better rail. With ``stiffness_over_valid_linear`` it counts as the steep part: F* climbs with the lead — only
    where the learned peak's slide velocity ξ*·V (here 24 mm/s, or 4 mm/s) stands above the encoders' noise
    (``stiffness_over_valid_min_slide_mps``): where the top's creepage is as small as the noise, σ reads 'too stiff'
    at the top too."""
    c = get_controller("default", {"stiffness_over_valid_linear": over_valid_steep})
    ctx = replace(CTX, creep_stiffness_n=5e5)
    c.reset(ctx)
    assert isinstance(c, AdhesionSeeker)
    # rolling at 8 m/s after a slide on a low segment: F* at the 60 N the wheel carries, no peak known
    c.mode, c.f_peak_n, c.f_target_n, c.slides = AdhesionMode.TRACK, math.inf, 60.0, 1
    c.t_since_slide_s, c.v_learned, c.xi_learned = 0.5, 8.0, xi_peak
    _braking(
        c, 1.0, 60, 8.0, 8.0 - 2e-5, 60.0, 1.5
    )  # 0.02 mm/s of slide at 60 N: σ = 30/(5e5·2e-5) = 3 > 2.5
    assert math.isnan(c.stiffness)
    assert c.sigma_over == (xi_peak * 8.0 >= 0.008)
    if over_valid_steep and c.sigma_over:
        assert c.linear
        assert c.f_target_n > 60.0 * 1.5  # the lead on the steep part (80 %)
    else:
        assert not c.linear
        assert c.f_target_n < 60.0 * 1.1


@pytest.mark.parametrize(
    ("drops", "v_mps", "cap_on"),
    [(3, 3.0, True), (2, 3.0, False), (3, 12.0, True), (0, 3.0, False)],
)
def test_after_repeated_drops_the_brake_at_low_speed_stays_under_what_survives_the_next_patch(
    drops: int, v_mps: float, cap_on: bool
) -> None:
    """On a rail of repeated patches (``patch_cap_after_drops`` drops seen in the stop) F* is held under
    f_low + m_w·V/``patch_cap_time_s``: a brake that meets the next patch at more stops the wheel before the vent
    has taken the torque under the patch's force, and at low speed the wheel stays locked (stack, repeated patches
    at 150 km/h: met at 8 bar at 5.3 and 0.9 m/s, locked 0.20 and 0.15 s). The cap grows with the speed: at 12 m/s it
    is over the force asked here and does nothing; with fewer drops (one patch, one drop) it is not used."""
    c = get_controller("default")
    ctx = replace(CTX, creep_stiffness_n=5e5)
    c.reset(ctx)
    assert isinstance(c, AdhesionSeeker)
    p = c.params
    f_ask = 400.0
    c.mode, c.f_peak_n, c.f_target_n, c.slides = AdhesionMode.TRACK, math.inf, f_ask, 5
    c.t_since_slide_s, c.drops = 0.5, drops
    if drops:
        c.f_low_rail_n = 30.0  # the patch's sliding force, as a dump after a drop saw it
    _braking(c, 1.0, 20, v_mps, v_mps * (1.0 - 2e-4), f_ask, 7.0)
    cap = 30.0 + c.m_w_kg * v_mps / p.patch_cap_time_s
    if cap_on and drops >= p.patch_cap_after_drops:
        assert c.f_target_n <= cap + 1e-9
        assert (c.f_target_n < 0.8 * f_ask) == (cap < 0.8 * f_ask)
    else:
        assert c.f_target_n >= 0.99 * f_ask
    if cap_on and v_mps < 5.0:
        assert cap < 0.8 * f_ask  # the case the test is about: the cap bites at low speed


@pytest.mark.parametrize(
    ("v_mps", "min_speed", "probes"), [(2.5, 2.0, True), (1.5, 2.0, False), (1.5, 0.0, True)]
)
def test_no_periodic_probe_starts_below_probe_min_speed(v_mps: float, min_speed: float, probes: bool) -> None:
    """Below ``probe_min_speed_mps`` a slide at a dry rail's force stops the wheel within the valve's reaction and
    locks it until the caliper is nearly vented (stack, random 50 km/h: a probe begun at 1.57 m/s, its climb slid the
    wheel at 0.89 m/s and locked it 0.114 s): no probe starts there. Above it, and with the field at 0, the same
    state at the learned peak with a creepage far under the peak's starts one."""
    c = get_controller("default", {"probe_min_speed_mps": min_speed})
    ctx = replace(CTX, creep_stiffness_n=5e5)
    c.reset(ctx)
    assert isinstance(c, AdhesionSeeker)
    f = 190.0
    c.mode, c.f_peak_n, c.f_target_n, c.slides = AdhesionMode.TRACK, f / 0.95, f, 2
    c.t_since_slide_s, c.t_since_probe_s = 2.0, 2.0
    _braking(
        c, 1.0, 300, v_mps, v_mps, f, 4.0
    )  # no slide: the creepage (filtered) stays far under the peak's
    assert (c.probes > 0) == probes


def _steady(c: AdhesionSeeker, t0: float, n: int, v_mps: float, f_n: float, sigma: float) -> float:
    """``n`` cycles at ``v_mps`` with the force ``f_n`` on both wheels and the creepage at which the stiffness test
    reads ``sigma`` (no roller acceleration: no age bias; above 4 m/s: no creepage offset taken out)."""
    xi = 0.5 * f_n / (c.ctx.creep_stiffness_n * sigma)
    return _braking(c, t0, n, v_mps, v_mps * (1.0 - xi), f_n, 1.5)


@pytest.mark.parametrize("after_refill", [True, False])
def test_after_over_braking_the_curve_has_changed_test_waits_for_the_refill(after_refill: bool) -> None:
    """After an over-braking slide the "curve has changed" test waits ``stiffer_after_overbraking_s`` (0.3 s), the
    refill's transient reading σ steep. With a ×2 slow valve the refill was still at 85–90 % of F* by then, σ read
    steep there, the true peak was forgotten and the climb slid the wheel again (stack, ``valve-slow drop 0.4-0.07
    200km/h 16t``: every 0.45 s for the stop's last 10 s). Since issue 12's thirteenth round the wait also asks the
    refill to be over (the force has reached ``stiffer_refilled`` of F* since the slide, ``stiffer_after_refill``): at
    89 % of F* the peak is kept; once the force has reached F* a contact still steep there forgets it."""
    c = get_controller("default", {"stiffer_after_refill": after_refill})
    ctx = replace(CTX, creep_stiffness_n=5e5)
    c.reset(ctx)
    assert isinstance(c, AdhesionSeeker)
    c.mode, c.f_peak_n, c.slides, c.slide_was_drop = AdhesionMode.TRACK, 86.0, 1, False
    c.f_target_n = c.params.backoff * 86.0
    c.t_since_slide_s, c.v_learned = 0.35, 10.0
    t = _steady(c, 1.0, 80, 10.0, 73.0, 1.0)  # the refill at 89 % of F*, the contact reading steep
    assert math.isfinite(c.f_peak_n) == after_refill
    if after_refill:
        _steady(c, t, 80, 10.0, 81.0, 1.0)  # the refill is over, the contact still steep at F*: better rail
        assert not math.isfinite(c.f_peak_n)


def _dip_after_changing_rail(
    c: AdhesionSeeker, drops: int, carried_n: float, v_mps: float = 10.0, peak_n: float = math.inf
) -> tuple[float, float]:
    """A wheel rolling on a better segment after low ones (``drops`` drops seen, ``carried_n`` carried 0.5 s before): the
    steep part reads σ 0.9 at 60 N (F* climbs with a lead), then σ dips to 0.65. F* before and after the dip."""
    c.mode, c.f_peak_n, c.f_target_n, c.slides, c.drops = AdhesionMode.TRACK, peak_n, 60.0, 1, drops
    c.t_since_slide_s, c.v_learned = 0.5, v_mps
    c.carried_buckets.append((0.0, carried_n))  # the force the rail was last seen to carry, 0.5 s before
    c.f_carried_n = carried_n  # (_carry keeps the buckets' max running)
    t = _steady(c, 0.5, 80, v_mps, 60.0, 0.9)  # on the steep part at 60 N: F* climbs with a lead
    assert c.linear
    led = c.f_target_n
    _steady(c, t, 60, v_mps, 60.0, 0.65)  # σ dips under 0.7, not under 0.6
    assert not c.linear
    return led, c.f_target_n


@pytest.mark.parametrize(
    ("params", "drops", "carried_n", "v_mps", "peak_n", "kept"),
    [
        (
            {},
            1,
            300.0,
            10.0,
            math.inf,
            True,
        ),  # rail seen changing, F* far under what it carried: the lead stays
        (
            {"stiffness_lead_exit": 0.7},
            1,
            300.0,
            10.0,
            math.inf,
            False,
        ),  # the old rule: the dip takes the lead back
        ({}, 0, 300.0, 10.0, math.inf, False),  # no drop seen (uniform rail): as before
        ({}, 1, 75.0, 10.0, math.inf, False),  # F* over the force carried: as before
        ({}, 1, 300.0, 6.0, math.inf, False),  # under 8 m/s: as before
        ({}, 1, 300.0, 10.0, 95.0, False),  # F* near a known peak (over 0.9 of its cap): as before
        ({"lead_keep_below_peak": 0.0}, 1, 300.0, 10.0, 95.0, True),  # …without that gate: kept
    ],
)
def test_on_rail_seen_changing_the_steep_part_climb_keeps_its_lead_through_a_dip_of_sigma(
    params: dict[str, float], drops: int, carried_n: float, v_mps: float, peak_n: float, kept: bool
) -> None:
    """On the stack a dry rail braked at a third of its peak at 10–12 m/s reads σ 0.62–0.74 (the creepage offset),
    around the steep part's 0.7: each dip under 0.7 took the climb's lead back and F* crept up behind the force over
    rail carrying three times as much (issue 12, thirteenth round). Since the fifteenth round the lead goes on a dip
    only once σ is under ``stiffness_lead_exit`` (0.6) where the rail has been seen changing (``lead_keep_after_drops``
    drops), F* is under the largest force of the last ``lead_carried_window_s`` (``lead_keep_carried``) and under
    ``lead_keep_below_peak`` of a known peak, at or above 8 m/s; elsewhere the dip takes it back to the force / 0.97."""
    c = get_controller("default", params)
    ctx = replace(CTX, creep_stiffness_n=5e5)
    c.reset(ctx)
    assert isinstance(c, AdhesionSeeker)
    led, after = _dip_after_changing_rail(c, drops, carried_n, v_mps, peak_n)
    assert led > 60.0 * 1.3
    if kept:
        assert after >= 0.99 * led
    else:
        assert after < 60.0 / 0.97 * 1.01


def test_the_force_carried_is_the_max_of_the_window_s_buckets() -> None:
    """``_carry`` keeps the largest force of the last ``lead_carried_window_s`` as a running max, taken afresh only
    when a bucket leaves the window: held equal to the plain max over the buckets on every call of a random series
    (forces rising and falling, gaps longer than the window, a NaN)."""
    c = get_controller("default")
    c.reset(CTX)
    assert isinstance(c, AdhesionSeeker)
    rng = np.random.default_rng(7)
    t = 0.0
    for i in range(5000):
        t += float(rng.choice([0.001, 0.001, 0.01, 0.3, 2.5]))
        f = float(rng.uniform(-5.0, 400.0)) if i != 1234 else math.nan
        c._carry(t, f)
        want = max(v for _, v in c.carried_buckets)
        assert c.f_carried_n == want or (math.isnan(want) and math.isnan(c.f_carried_n)), i
