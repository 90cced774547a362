"""The bench's per-run figures beyond distance: adhesion utilisation, brake release, air use.

One set of functions on plain arrays (one sample per control cycle from brake application to stop), fed by
the fast harness (the model's true contact force) and by the full stack (the loop's ``/rig/state`` columns,
the observer's adhesion force), so both plants report the same figures the same way.

* **Adhesion utilisation** (%): ∫ F_used dt / ∫ F_available dt, F_available = min(the peak the rail offers at
  this speed and distance, 2·F_peak(V, μ0(s)); what the demanded pressure could give through the valve at
  this instant). The second term keeps the demand's ramp from counting as a waste of adhesion: the figure
  says how much of what was on offer was used.
* **Longest continuous brake release** (s): the longest run of samples with the caliper below
  ``RELEASE_BAR`` while the demand is in the valve's regulating range (≥ 1 bar). EN 15595 limits a WSP's
  continuous release to 4.5 s at full scale: 4.5/√5 ≈ 2.0 s on the 1:5 rig (time scales by 1/√5).
* **Air use**: ``dumps`` (pressure drops of at least ``DUMP_BAR`` from a local maximum, counted with that
  hysteresis so that neither sensor noise nor the 1-bar pulse modulation's ripple counts); ``fill_travel_bar``
  (Σ of the pressure's rises, with a ``TRAVEL_DEADBAND_BAR`` dead band against the sensor's noise);
  ``free_air_l``: the free air (1.013 bar abs) those fills take, isothermally, from the caliper volume:
  V_c · Σ Δp⁺ / p_atm.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from rigctl.model.adhesion import AdhesionTable
from rigctl.model.caliper import torque_for_pressure_nm
from rigctl.model.friction import make_law
from rigctl.model.params import PlantParams
from rigctl.model.plant import rig_constants
from rigctl.model.valve import Valve

if TYPE_CHECKING:
    from rigctl.campaign.harness import BrakeCase

Array = npt.NDArray[np.float64]

RELEASE_LIMIT_S = 4.5 / math.sqrt(5.0)
"""EN 15595's 4.5 s limit on continuous brake release at full scale, on the 1:5 rig (≈ 2.01 s)."""
RELEASE_BAR = 0.15
"""Caliper pressure under which the brake counts as released (the pads barely touch: ~0.7 Nm)."""
RELEASE_DEMAND_BAR = 1.0
"""Release only counts while the demand is regulated (the demand's own ramp below 1 bar vents)."""
DUMP_BAR = 0.5
"""A fall of the caliper pressure by at least this from a local maximum is one dump."""
TRAVEL_DEADBAND_BAR = 0.05
"""Pressure moves smaller than this are the sensor's noise, not air."""
CALIPER_VOLUME_M3 = 20e-6
"""Pressurised volume behind the valve: two P32G calipers (~5 cm³ each with their swept volume) and the
hose and valve outlet (~10 cm³). An estimate (the rig's drawings give no figure): free air scales with it."""
P_ATM_PA = 101_325.0


def mu0_along(case: BrakeCase, distance_m: Array) -> Array:
    """μ0 at each distance (the last adhesion change covering it wins, as ``BrakeCase.mu0_at``)."""
    mu = np.full(distance_m.shape, case.mu0, dtype=float)
    for step in case.adhesion:
        inside = distance_m >= step.from_m  # (a negative distance, before the brake, never is)
        if step.to_m is not None:
            inside &= distance_m < step.to_m
        mu[inside] = step.mu0
    return mu


def adhesion_peak_force_n(case: BrakeCase, params: PlantParams, speed_mps: Array, distance_m: Array) -> Array:
    """2·F_peak(V, μ0(s)): the largest force the rail carries at each sample (both wheels)."""
    k = rig_constants(params, case.mass_kg)
    mu = mu0_along(case, distance_m)
    out = np.empty(speed_mps.shape, dtype=float)
    for m0 in np.unique(mu):
        table = AdhesionTable(make_law(case.law, float(m0)), k.f11_n, k.normal_force_n, k.saturation_exponent)
        sel = np.flatnonzero(mu == m0)
        out[sel] = [2.0 * table.peak_force(float(v)) for v in speed_mps[sel]]
    return out


def brake_available_force_n(
    params: PlantParams, mass_kg: float, demand_bar: Array, frame_s: float = 1e-3
) -> Array:
    """The contact force the demand could give through the valve (vent below 1 bar, dead time, lag) with
    the wheelset rolling: torque at the caliper's torque per bar over the model's lever."""
    k = rig_constants(params, mass_kg)
    valve = Valve(params.valve, frame_s)
    p = np.array([valve.step(float(d)) for d in demand_bar])
    return torque_for_pressure_nm(1.0, params.caliper) * p / k.lever_m


def available_force_n(
    case: BrakeCase,
    params: PlantParams,
    t_s: Array,
    speed_mps: Array,
    distance_m: Array,
    demand_bar: Array | None = None,
) -> Array:
    """min(adhesion peak, what the demand could give): the force on offer at each sample (see module doc)."""
    if demand_bar is None:
        demand_bar = np.array([case.demand_at(float(t)) for t in t_s])
    # adhesion changes count from the first non-vent valve command (the plant's convention)
    started = np.flatnonzero(demand_bar >= params.valve.min_regulated_bar)
    origin = float(distance_m[started[0]]) if started.size else math.inf
    adhesion = adhesion_peak_force_n(case, params, speed_mps, distance_m - origin)
    brake = brake_available_force_n(case.plant_params(params), case.mass_kg, demand_bar)
    return np.minimum(adhesion, brake)


def longest_release_s(t_s: Array, pressure_bar: Array, demand_bar: Array) -> float:
    """Longest continuous time with the caliper below ``RELEASE_BAR`` while ≥ 1 bar is demanded."""
    released = (pressure_bar < RELEASE_BAR) & (demand_bar >= RELEASE_DEMAND_BAR)
    if t_s.size < 2 or not released.any():
        return 0.0
    dt = np.append(np.diff(t_s), np.median(np.diff(t_s)))
    best = run = 0.0
    for r, d in zip(released.tolist(), dt.tolist(), strict=True):
        run = run + d if r else 0.0
        best = max(best, run)
    return float(best)


def dump_count(pressure_bar: Array, drop_bar: float = DUMP_BAR) -> int:
    """Falls of at least ``drop_bar`` from a local maximum (hysteresis counting)."""
    n = 0
    peak = -math.inf
    falling = False
    for p in pressure_bar.tolist():
        if not falling:
            peak = max(peak, p)
            if p <= peak - drop_bar:
                n += 1
                falling = True
                trough = p
        else:
            trough = min(trough, p)
            if p >= trough + drop_bar:
                falling = False
                peak = p
    return n


def fill_travel_bar(pressure_bar: Array, deadband_bar: float = TRAVEL_DEADBAND_BAR) -> float:
    """Σ of the pressure's rises, each counted once it has moved ``deadband_bar`` from the last anchor."""
    if pressure_bar.size == 0:
        return 0.0
    anchor = float(pressure_bar[0])
    up = 0.0
    for p in pressure_bar.tolist():
        if p >= anchor + deadband_bar:
            up += p - anchor
            anchor = p
        elif p <= anchor - deadband_bar:
            anchor = p
    return up


def free_air_l(fill_bar: float, volume_m3: float = CALIPER_VOLUME_M3) -> float:
    """Free air (litres at 1 atm) that ``fill_bar`` of pressure rises take from the caliper volume."""
    return 1000.0 * volume_m3 * fill_bar * 1e5 / P_ATM_PA


def brake_figures(
    t_s: Array, pressure_bar: Array, demand_bar: Array, force_used_n: Array, force_available_n: Array
) -> dict[str, float]:
    """``adhesion_utilisation_pct``, ``longest_release_s``, ``dumps``, ``fill_travel_bar``, ``free_air_l``."""
    if t_s.size < 2:
        nan = math.nan
        return {
            "adhesion_utilisation_pct": nan,
            "longest_release_s": nan,
            "dumps": nan,
            "fill_travel_bar": nan,
            "free_air_l": nan,
        }
    dt = np.append(np.diff(t_s), np.median(np.diff(t_s)))
    den = float(np.sum(force_available_n * dt))
    used = float(np.sum(np.clip(force_used_n, 0.0, None) * dt))
    fill = fill_travel_bar(pressure_bar)
    return {
        "adhesion_utilisation_pct": 100.0 * used / den if den > 0 else math.nan,
        "longest_release_s": longest_release_s(t_s, pressure_bar, demand_bar),
        "dumps": float(dump_count(pressure_bar)),
        "fill_travel_bar": fill,
        "free_air_l": free_air_l(fill),
    }
