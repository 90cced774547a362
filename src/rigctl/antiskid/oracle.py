"""The ideal stop: what a perfect anti-skid would achieve, the yardstick of the bench's distance ratio.

The oracle brakes the roller with the largest force the contact can carry at every instant — the peak of the
creep-force curve, 2·F_peak(V, μ0(s)) for the two wheels, from the model's own contact law at the current
rolling speed and at the μ0 the scenario has at the current distance — but never with more than the brake can
give at that instant: the demanded pressure, as the valve really delivers it (vent below 1 bar, dead time,
first-order lag), turned into torque at the caliper's torque per bar, minus what spinning the wheelset down
with the roller takes (T = F·r + J_w·a/r). So the ramp of the demand costs the oracle what it costs every
controller, and only the adhesion limit is ideal. The roller then decelerates as M_eq·dV/dt = −F.

Known limits: it ignores the pad clearance and the caliper's own dynamics (the real stepper has them), so a
controller can at best equal it, not beat it; and the peak is the steady-rolling peak (creepage transients
are not free in reality).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from rigctl.antiskid.harness import (
    BrakeCase,
    brake_torque_per_bar_nm,
    roller_equivalent_mass_kg,
    wheel_f11_n,
)
from rigctl.control.interlocks import limit_pressure_bar
from rigctl.model.contact import creep_peak
from rigctl.model.friction import make_law
from rigctl.model.params import PlantParams


@dataclass(frozen=True)
class IdealStop:
    t_stop_s: float
    s_stop_m: float
    mean_decel_mps2: float


class PeakForceTable:
    """2·F_peak(V) of one μ0 on a speed grid (the creep-peak search is too slow to call every step)."""

    def __init__(self, params: PlantParams, mass_kg: float, law_name: str, mu0: float, v_max_mps: float) -> None:
        law = make_law(law_name, mu0)
        normal_n = mass_kg * params.contact.gravity_mps2 / 2.0
        f11 = wheel_f11_n(params, mass_kg)
        n = params.contact.saturation_exponent
        self.v_grid = np.concatenate([np.linspace(0.0, 1.0, 11)[1:], np.linspace(1.0, v_max_mps * 1.05 + 1, 40)[1:]])
        self.v_grid = np.concatenate([[0.02], self.v_grid])
        self.f_grid = np.array([2.0 * creep_peak(float(v), f11, normal_n, law, n).force_n for v in self.v_grid])

    def __call__(self, v_mps: float) -> float:
        return float(np.interp(v_mps, self.v_grid, self.f_grid))


def ideal_stop(case: BrakeCase, params: PlantParams | None = None, frame_s: float = 1e-3) -> IdealStop:
    """Integrate the ideal stop of ``case`` (see the module docstring) with a 1 ms step to V = 0."""
    params = params or PlantParams()
    mu0s = {case.mu0, *(s.mu0 for s in case.adhesion)}
    tables = {mu0: PeakForceTable(params, case.mass_kg, case.law, mu0, case.v0_mps) for mu0 in mu0s}
    m_eq = roller_equivalent_mass_kg(params, case.mass_kg)
    r_w = params.geometry.wheel_radius_m
    m_w = params.inertia.wheelset_inertia_kgm2 / r_w**2
    k_t = brake_torque_per_bar_nm(params)
    tau = params.valve.time_constant_s
    dead = deque([0.0] * max(round(params.valve.dead_time_s / frame_s), 0))
    a_lag = 1.0 - math.exp(-frame_s / tau) if tau > 0 else 1.0
    p_bar = 0.0
    v = case.v0_mps
    s = 0.0
    t = 0.0
    n_max = round(case.max_brake_s / frame_s)
    for _ in range(n_max):
        dead.append(limit_pressure_bar(case.demand_at(t)))
        p_bar += a_lag * (dead.popleft() - p_bar)
        # Brake-limited force with the wheel rolling: T = F·r + m_w·r·a and a = F/M_eq.
        f_brake = k_t * p_bar / (r_w * (1.0 + m_w / m_eq))
        f = min(tables[case.mu0_at(s)](v), f_brake)
        dv = f / m_eq * frame_s
        if dv >= v:
            # Stops within this step: finish with constant deceleration.
            dt = v / (f / m_eq)
            s += 0.5 * v * dt
            t += dt
            v = 0.0
            break
        s += (v - 0.5 * dv) * frame_s
        v -= dv
        t += frame_s
    return IdealStop(t_stop_s=t, s_stop_m=s, mean_decel_mps2=case.v0_mps / t if t > 0 else 0.0)
