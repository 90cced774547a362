"""Brake caliper: pneumatic piston (eq. 3), unilateral pad contact (eq. 2), regularised pad–disk friction (eq. 4).

The piston is massless (its inertia is negligible against the pad stiffness); its force balance is
``A_p·p − k_r·x − F_N − c_s·ẋ = 0`` with the pad contact force of eq. 2
``F_N = K·(x − x0) + C·ẋ`` for ``x > x0``, else 0. This is a linear first-order system in each of the two
modes, integrated exactly enough by backward Euler in the real-time stepper and by the stiff solver offline.
In steady contact F_N = A_p·p − k_r·x (eq. 3 when the seal roll-back spring k_r is neglected).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rigctl.model.params import CaliperParams

BAR_PA = 1.0e5


def pad_friction_force(v_disk_mps: float, normal_force_n: float, pad_mu: float, chi: float) -> float:
    """Eq. 4: F_f = vχ / sqrt(1 + (vχ / (μ|F_N|))²), written so that F_N = 0 gives 0 without dividing by it."""
    lim = pad_mu * abs(normal_force_n)
    if lim <= 0.0:
        return 0.0
    z = v_disk_mps * chi
    if z == 0.0:
        return 0.0
    # scaled so that neither square can underflow or overflow: |F| <= μ|F_N| exactly
    if abs(z) <= lim:
        t = z / lim
        return z / math.sqrt(1.0 + t * t)
    t = lim / z
    return math.copysign(lim, z) / math.sqrt(1.0 + t * t)


def pad_friction_slope(v_disk_mps: float, normal_force_n: float, pad_mu: float, chi: float) -> float:
    """dF_f/dv of eq. 4 (χ at v = 0, falling as the friction saturates)."""
    lim = pad_mu * abs(normal_force_n)
    if lim <= 0.0:
        return 0.0
    z = v_disk_mps * chi
    d = lim * lim + z * z
    if d <= 0.0:
        return chi
    return chi * lim**3 / (d * math.sqrt(d))


def brake_torque_nm(wheel_omega_radps: float, normal_force_n: float, p: CaliperParams) -> float:
    """Total brake torque on the wheelset (all calipers), signed like the wheel's rotation."""
    rb = p.braking_radius_m
    return (
        p.count * rb * pad_friction_force(wheel_omega_radps * rb, normal_force_n, p.pad_mu, p.chi_n_per_mps)
    )


def pad_force_for_torque(torque_nm: float, p: CaliperParams) -> float:
    """Pad normal force per caliper that gives ``torque_nm`` once the pads slide (μ_pad·F_N per disk)."""
    return torque_nm / (p.count * p.pad_mu * p.braking_radius_m)


def pressure_for_torque_bar(torque_nm: float, p: CaliperParams) -> float:
    """Steady caliper pressure giving ``torque_nm`` (eq. 3 with k_r neglected)."""
    return pad_force_for_torque(torque_nm, p) / p.piston_area_m2 / BAR_PA


def torque_for_pressure_nm(pressure_bar: float, p: CaliperParams) -> float:
    """Steady sliding brake torque at caliper pressure ``pressure_bar`` (eq. 3 with k_r neglected)."""
    return p.count * p.pad_mu * p.braking_radius_m * max(pressure_bar, 0.0) * BAR_PA * p.piston_area_m2


@dataclass
class PistonState:
    """Piston travel from fully retracted (m) and the pad normal force it produces (N, per caliper)."""

    x_m: float = 0.0
    pad_force_n: float = 0.0


def piston_rate(x_m: float, pressure_bar: float, p: CaliperParams) -> tuple[float, float]:
    """(ẋ, F_N) of the massless piston at travel ``x_m`` and pressure ``pressure_bar`` (offline ODE)."""
    drive = p.piston_area_m2 * max(pressure_bar, 0.0) * BAR_PA - p.return_stiffness_n_per_m * x_m
    pen = x_m - p.clearance_m
    if pen > 0.0:
        k, c = p.pad_stiffness_n_per_m, p.pad_damping_n_s_per_m
        xdot = (drive - k * pen) / (p.piston_drag_n_s_per_m + c)
        fn = k * pen + c * xdot
        return xdot, max(fn, 0.0)
    xdot = drive / p.piston_drag_n_s_per_m
    if x_m <= 0.0 and xdot < 0.0:
        xdot = 0.0
    return xdot, 0.0


def piston_step(state: PistonState, pressure_bar: float, h_s: float, p: CaliperParams) -> PistonState:
    """Backward-Euler step of the piston over ``h_s``; picks the contact mode consistent with the result."""
    drive = p.piston_area_m2 * max(pressure_bar, 0.0) * BAR_PA
    x0, cs, kr = state.x_m, p.piston_drag_n_s_per_m, p.return_stiffness_n_per_m
    gap, k, c = p.clearance_m, p.pad_stiffness_n_per_m, p.pad_damping_n_s_per_m
    # contact mode
    x1 = ((cs + c) / h_s * x0 + drive + k * gap) / ((cs + c) / h_s + kr + k)
    if x1 > gap:
        fn = k * (x1 - gap) + c * (x1 - x0) / h_s
        return PistonState(x1, max(fn, 0.0))
    # free mode
    x1 = (cs / h_s * x0 + drive) / (cs / h_s + kr)
    if x1 > gap:  # the free step would pass the gap but the contact step would not: rests at the pad
        x1 = gap
    return PistonState(max(x1, 0.0), 0.0)
