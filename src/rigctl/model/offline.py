"""Offline reference integrator: one braking manoeuvre with a stiff scipy solver, events for stop and slide.

The manoeuvre is the paper's: the rig runs at V0, the brake is applied by a linear ramp of ``ramp_s`` to its
final value, and held until the roller stops. The brake input is either

* a torque (``torque_nm``, the paper's Tables 2–6): the pad force is the one whose sliding brake torque
  follows the ramp — the caliper's pressure, piston and valve are bypassed; or
* a pressure (``pressure_bar``): the valve command ramps to it; the caliper pressure follows the valve's lag
  and dead time (vented below its regulated range), the piston and pad contact follow eqs. 2–3.

Stop time and distance are reported twice: from the start of the ramp (``*_from_ramp``), and counted the
way the paper's Tables 3 and 6 count them (``t_stop_s``, ``s_stop_m``: origins ``time_origin_before_ramp_s``
and ``distance_origin_before_ramp_s`` before the ramp starts, the rig running at V0 in between; see
docs/model.md for why the two origins differ).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

from rigctl.model.caliper import (
    BAR_PA,
    pad_force_for_torque,
    pad_friction_force,
    pad_friction_slope,
    piston_rate,
)
from rigctl.model.friction import FrictionLaw
from rigctl.model.params import PlantParams
from rigctl.model.plant import RigConstants, rig_constants, wheel_roller_forces
from rigctl.model.valve import regulated_target_bar

FloatArray = npt.NDArray[np.float64]


@dataclass
class BrakeResult:
    """Outcome of one braking manoeuvre (rig scale, SI) and its time series."""

    t_stop_s: float
    s_stop_m: float
    decel_mps2: float
    """Mean roller deceleration once the brake is fully applied: V(ramp end) / (t_stop − ramp end)."""
    slid: bool
    t_stop_from_ramp_s: float
    s_stop_from_ramp_m: float
    slide_time_s: float | None
    """Time from the ramp start at which the creepage first exceeded ``slide_creepage`` (None if never)."""
    max_creepage: float
    max_creep_force_n: float
    stopped: bool
    """False when ``t_max_s`` elapsed first (then the stop figures are those at ``t_max_s``)."""
    t_s: FloatArray = field(repr=False)
    wheel_speed_mps: FloatArray = field(repr=False)
    roller_speed_mps: FloatArray = field(repr=False)
    distance_m: FloatArray = field(repr=False)
    creepage: FloatArray = field(repr=False)
    creep_force_n: FloatArray = field(repr=False)
    brake_torque_nm: FloatArray = field(repr=False)

    def as_json(self) -> dict[str, float | bool]:
        """The contract keys of ``rigctl model brake --json``."""
        return {
            "t_stop_s": self.t_stop_s,
            "s_stop_m": self.s_stop_m,
            "decel_mps2": self.decel_mps2,
            "slid": self.slid,
        }


def _ramp(t: float, ramp_s: float) -> float:
    if t <= 0.0:
        return 0.0
    if ramp_s <= 0.0 or t >= ramp_s:
        return 1.0
    return t / ramp_s


def simulate_brake(
    params: PlantParams,
    mass_kg: float,
    law: FrictionLaw,
    v0_mps: float,
    torque_nm: float | None = None,
    pressure_bar: float | None = None,
    t_max_s: float = 120.0,
    method: str = "LSODA",
    rtol: float = 1e-7,
    atol: float | None = None,
    dense: bool = False,
) -> BrakeResult:
    """Brake from ``v0_mps`` with the paper's ramp to ``torque_nm`` (or ``pressure_bar``) until stop."""
    if (torque_nm is None) == (pressure_bar is None):
        raise ValueError("give exactly one of torque_nm, pressure_bar")
    k = rig_constants(params, mass_kg)
    cp, vp, cnt = params.caliper, params.valve, params.counting
    ramp_s = cnt.ramp_s
    r, big_r = k.wheel_radius_m, k.roller_radius_m
    jw, jr = k.wheelset_inertia_kgm2, k.roller_inertia_kgm2
    rb, n_cal = cp.braking_radius_m, cp.count
    pressure_mode = pressure_bar is not None
    fn_final = 0.0 if torque_nm is None else pad_force_for_torque(torque_nm, cp)
    p_final = 0.0 if pressure_bar is None else float(pressure_bar)
    tau = vp.time_constant_s

    def pad_force(t: float, y: FloatArray) -> float:
        if not pressure_mode:
            return fn_final * _ramp(t, ramp_s)
        return piston_rate(float(y[5]), float(y[4]), cp)[1]

    def rhs(t: float, y: FloatArray) -> FloatArray:
        ww, wr = float(y[0]), float(y[1])
        c = wheel_roller_forces(ww * r, wr * big_r, k, law)
        out = np.zeros_like(y)
        if pressure_mode:
            target = regulated_target_bar(
                p_final * _ramp(t - vp.dead_time_s, ramp_s), vp.min_regulated_bar, vp.max_regulated_bar
            )
            p = float(y[4])
            if t < vp.dead_time_s:
                target = 0.0
            out[4] = (target - p) / tau if tau > 0.0 else 0.0
            xdot, fn = piston_rate(float(y[5]), p, cp)
            out[5] = xdot
        else:
            fn = fn_final * _ramp(t, ramp_s)
        tb = n_cal * rb * pad_friction_force(ww * rb, fn, cp.pad_mu, cp.chi_n_per_mps)
        out[0] = (2.0 * c.force_n * r - tb) / jw
        out[1] = -2.0 * c.force_n * big_r / jr
        out[2] = ww
        out[3] = wr
        return out

    def jac(t: float, y: FloatArray) -> FloatArray:
        ww, wr = float(y[0]), float(y[1])
        c = wheel_roller_forces(ww * r, wr * big_r, k, law)
        fn = pad_force(t, y)
        db = n_cal * rb * rb * pad_friction_slope(ww * rb, fn, cp.pad_mu, cp.chi_n_per_mps)
        m = len(y)
        j = np.zeros((m, m))
        j[0, 0] = (2.0 * r * r * c.dF_dvw - db) / jw
        j[0, 1] = 2.0 * r * big_r * c.dF_dvr / jw
        j[1, 0] = -2.0 * big_r * r * c.dF_dvw / jr
        j[1, 1] = -2.0 * big_r * big_r * c.dF_dvr / jr
        j[2, 0] = 1.0
        j[3, 1] = 1.0
        if pressure_mode:
            j[4, 4] = -1.0 / tau if tau > 0.0 else 0.0
            x = float(y[5])
            pen = x - cp.clearance_m
            if pen > 0.0:
                denom = cp.piston_drag_n_s_per_m + cp.pad_damping_n_s_per_m
                j[5, 5] = -(cp.pad_stiffness_n_per_m + cp.return_stiffness_n_per_m) / denom
                j[5, 4] = cp.piston_area_m2 * BAR_PA / denom
            else:
                j[5, 5] = -cp.return_stiffness_n_per_m / cp.piston_drag_n_s_per_m
                j[5, 4] = cp.piston_area_m2 * BAR_PA / cp.piston_drag_n_s_per_m
        return j

    stop_speed = cnt.stop_speed_mps

    def ev_stop(t: float, y: FloatArray) -> float:
        return float(y[1]) * big_r - stop_speed

    ev_stop.terminal = True  # type: ignore[attr-defined]
    ev_stop.direction = -1  # type: ignore[attr-defined]

    def ev_slide(t: float, y: FloatArray) -> float:
        vr = float(y[1]) * big_r
        vw = float(y[0]) * r
        return (vr - vw) / math.sqrt(vr * vr + k.speed_floor_mps**2) - cnt.slide_creepage

    ev_slide.terminal = False  # type: ignore[attr-defined]
    ev_slide.direction = 1  # type: ignore[attr-defined]

    y0 = [v0_mps / r, v0_mps / big_r, 0.0, 0.0]
    if pressure_mode:
        y0 += [0.0, 0.0]
    # integrate the ramp and the hold separately so the solver never steps over the ramp's corners
    corners = sorted({0.0, ramp_s, *([vp.dead_time_s, vp.dead_time_s + ramp_s] if pressure_mode else [])})
    corners = [c for c in corners if c < t_max_s] + [t_max_s]
    at = atol if atol is not None else 1e-9
    ts: list[FloatArray] = []
    ys: list[FloatArray] = []
    slide_time: float | None = None
    stopped = False
    y = np.asarray(y0, dtype=float)
    for a, b in itertools.pairwise(corners):
        if b <= a:
            continue
        sol = solve_ivp(
            rhs,
            (a, b),
            y,
            method=method,
            jac=jac,
            events=(ev_stop, ev_slide),
            rtol=rtol,
            atol=at,
            dense_output=False,
            max_step=0.05 if dense else np.inf,
        )
        if not sol.success:  # pragma: no cover - the solvers are robust on this problem
            raise RuntimeError(f"offline solver failed: {sol.message}")
        ts.append(sol.t)
        ys.append(sol.y)
        if slide_time is None and len(sol.t_events[1]):
            slide_time = float(sol.t_events[1][0])
        y = sol.y[:, -1].copy()
        if len(sol.t_events[0]):
            stopped = True
            break
    t_arr = np.concatenate(ts)
    y_arr = np.concatenate(ys, axis=1)
    t_end = float(t_arr[-1])
    s_end = float(y_arr[3, -1]) * big_r
    vw = y_arr[0] * r
    vr = y_arr[1] * big_r
    cr = (vr - vw) / np.sqrt(vr * vr + k.speed_floor_mps**2)
    fx = np.array([wheel_roller_forces(a_, b_, k, law).force_n for a_, b_ in zip(vw, vr, strict=True)])
    fns = np.array([pad_force(float(tt), y_arr[:, i]) for i, tt in enumerate(t_arr)])
    tbs = np.array(
        [
            n_cal * rb * pad_friction_force(w * rb, f, cp.pad_mu, cp.chi_n_per_mps)
            for w, f in zip(y_arr[0], fns, strict=True)
        ]
    )
    v_ramp_end = float(np.interp(ramp_s, t_arr, vr)) if t_end > ramp_s else float(vr[0])
    hold = t_end - ramp_s
    decel = v_ramp_end / hold if hold > 1e-9 else (v0_mps / t_end if t_end > 0 else 0.0)
    slid = slide_time is not None
    return BrakeResult(
        t_stop_s=t_end + cnt.time_origin_before_ramp_s,
        s_stop_m=s_end + v0_mps * cnt.distance_origin_before_ramp_s,
        decel_mps2=decel,
        slid=slid,
        t_stop_from_ramp_s=t_end,
        s_stop_from_ramp_m=s_end,
        slide_time_s=slide_time,
        max_creepage=float(np.max(cr)),
        max_creep_force_n=float(np.max(fx)),
        stopped=stopped,
        t_s=t_arr,
        wheel_speed_mps=vw,
        roller_speed_mps=vr,
        distance_m=y_arr[3] * big_r,
        creepage=cr,
        creep_force_n=fx,
        brake_torque_nm=tbs,
    )


def constants(params: PlantParams, mass_kg: float) -> RigConstants:
    """Re-export for callers that want the resolved constants next to a result."""
    return rig_constants(params, mass_kg)


@dataclass(frozen=True)
class Optimum:
    """The optimal adhesion condition of a braking from V0 (paper Tables 2, 4, 5, 6)."""

    torque_nm: float
    """Largest brake torque (after the paper's ramp) that does not make the wheel slide."""
    creepage_pct: float
    """Creepage at the creep-force peak, in %."""
    creep_force_n: float
    """Peak creep force per wheel (N)."""
    force_ratio: float
    """F / (μ N) at the peak, μ at the peak's sliding velocity."""
    speed_mps: float
    """Rolling speed at which the optimum is reached: the end of the ramp, where the demand first peaks."""

    def as_json(self) -> dict[str, float]:
        """The contract keys of ``rigctl model optimum --json``."""
        return {
            "torque_nm": self.torque_nm,
            "creepage_pct": self.creepage_pct,
            "creep_force_n": self.creep_force_n,
            "force_ratio": self.force_ratio,
        }


def optimum(params: PlantParams, mass_kg: float, law: FrictionLaw, v0_mps: float) -> Optimum:
    """Optimal adhesion for a braking from ``v0_mps`` with the paper's torque ramp (quasi-static).

    In steady braking the wheelset and roller decelerate together, so the brake torque C and the creep
    force per wheel F satisfy C = 2·F·(r + J_w/(M_eff·r)) (the "lever"). The creep-force demand is largest,
    and the peak available F_peak(V) (falling with speed) smallest, at the end of the ramp, at speed
    V1 = V0 − a·ramp/2 with a = C/(lever·M_eff). The optimum torque solves C = 2·lever·F_peak(V1(C)) (a
    fixed point, contracting fast since F_peak varies slowly with V); tests check it against the dynamic
    sliding threshold of :func:`simulate_brake`.
    """
    from rigctl.model.contact import creep_peak

    k = rig_constants(params, mass_kg)
    lever, m_eff = k.lever_m, k.effective_mass_kg
    ramp = params.counting.ramp_s
    v1 = v0_mps
    pk = creep_peak(v1, k.f11_n, k.normal_force_n, law, k.saturation_exponent)
    for _ in range(30):
        c = 2.0 * lever * pk.force_n
        v1_new = max(v0_mps - 0.5 * ramp * c / (lever * m_eff), 0.0)
        converged = abs(v1_new - v1) < 1e-9
        v1 = v1_new
        pk = creep_peak(v1, k.f11_n, k.normal_force_n, law, k.saturation_exponent)
        if converged:
            break
    return Optimum(
        torque_nm=2.0 * lever * pk.force_n,
        creepage_pct=100.0 * pk.creepage,
        creep_force_n=pk.force_n,
        force_ratio=pk.force_ratio,
        speed_mps=v1,
    )


def sliding_threshold_nm(
    params: PlantParams,
    mass_kg: float,
    law: FrictionLaw,
    v0_mps: float,
    lo_nm: float | None = None,
    hi_nm: float | None = None,
    rel_tol: float = 1e-4,
) -> float:
    """The dynamic sliding threshold: bisection on ``simulate_brake(...).slid`` over the brake torque."""
    guess = optimum(params, mass_kg, law, v0_mps).torque_nm
    lo = lo_nm if lo_nm is not None else 0.9 * guess
    hi = hi_nm if hi_nm is not None else 1.1 * guess
    if simulate_brake(params, mass_kg, law, v0_mps, torque_nm=lo).slid:
        lo = 0.0
    while not simulate_brake(params, mass_kg, law, v0_mps, torque_nm=hi).slid:
        lo, hi = hi, hi * 1.5
        if hi > 1e4:
            return math.inf
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if simulate_brake(params, mass_kg, law, v0_mps, torque_nm=mid).slid:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)
