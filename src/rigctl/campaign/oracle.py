"""The ideal stop: what a perfect anti-skid would achieve, the yardstick of the bench's distance ratio.

The oracle brakes the roller with the largest force the contact can carry at every instant — the peak of the
creep-force curve, 2·F_peak(V, μ0(s)) for the two wheels, from the model's own contact law at the current
rolling speed and at the μ0 the scenario has at the current distance — but never with more than the brake can
give at that instant: the demanded pressure, as the valve really delivers it (vent below 1 bar, dead time,
first-order lag; the model's own valve), turned into torque at the caliper's torque per bar, minus what
spinning the wheelset down with the roller takes (T = F·r + J_w·a/r, the model's ``lever_m``). So the ramp of the demand costs the oracle what it costs every
controller, and only the adhesion limit is ideal. The roller then decelerates as M_eq·dV/dt = −F.

Known limits: it ignores the pad clearance and the caliper's own dynamics (the real stepper has them), so a
controller can at best equal it, not beat it; and the peak is the steady-rolling peak (creepage transients
are not free in reality).
"""

from __future__ import annotations

from dataclasses import dataclass

from rigctl.campaign.harness import BrakeCase
from rigctl.config import load_rig_config
from rigctl.model.adhesion import AdhesionTable
from rigctl.model.caliper import torque_for_pressure_nm
from rigctl.model.friction import make_law
from rigctl.model.params import PlantParams
from rigctl.model.plant import rig_constants
from rigctl.model.valve import Valve


@dataclass(frozen=True)
class IdealStop:
    t_stop_s: float
    s_stop_m: float
    mean_decel_mps2: float


def ideal_stop(case: BrakeCase, params: PlantParams | None = None, frame_s: float = 1e-3) -> IdealStop:
    """Integrate the ideal stop of ``case`` (see the module docstring) with a 1 ms step to V = 0."""
    params = params or load_rig_config().plant
    k = rig_constants(params, case.mass_kg)
    tables = {
        mu0: AdhesionTable(make_law(case.law, mu0), k.f11_n, k.normal_force_n, k.saturation_exponent)
        for mu0 in {case.mu0, *(s.mu0 for s in case.adhesion)}
    }
    m_eq = k.effective_mass_kg
    lever_m = k.lever_m  # T = F_total·(r + J_w/(M_eq·r)) while the wheel rolls with the roller
    valve = Valve(case.plant_params(params).valve, frame_s)  # the valve the plant really has
    v = case.v0_mps
    s = 0.0
    t = 0.0
    s_origin: float | None = None
    for _ in range(round(case.max_brake_s / frame_s)):
        demand = case.demand_at(t)
        if s_origin is None and demand >= params.valve.min_regulated_bar:
            s_origin = s  # adhesion changes count from the first non-vent valve command, as in the plant
        p_bar = valve.step(demand)
        f_brake = torque_for_pressure_nm(p_bar, params.caliper) / lever_m
        mu0 = case.mu0 if s_origin is None else case.mu0_at(s - s_origin)
        f = min(2.0 * tables[mu0].peak_force(v), f_brake)
        dv = f / m_eq * frame_s
        if dv >= v:
            dt = v / (f / m_eq)  # stops within this step
            s += 0.5 * v * dt
            t += dt
            v = 0.0
            break
        s += (v - 0.5 * dv) * frame_s
        v -= dv
        t += frame_s
    return IdealStop(t_stop_s=t, s_stop_m=s, mean_decel_mps2=case.v0_mps / t if t > 0 else 0.0)
