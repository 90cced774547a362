"""The plant's shared pieces: constants derived for one braked mass, the published state, and the forces.

Longitudinal dynamics of one wheelset on a pair of rigidly joined rollers (paper figure 1)::

    J_w · dω_w/dt = 2·F·r − T_brake(ω_w, F_N)            (two wheels, two disks)
    J_R · dω_R/dt = −2·F·R + T_drive                       (J_R: rollers + drive + gearbox + flywheel)

with F the creep force per wheel (eq. 5), T_brake from eq. 4, and J_R = M·R² (flywheel through the 1:10
gearbox, eq. 1) plus the fixed inertia of rollers, drive and gearbox. Both integrators (``offline`` and
``stepper``) call :func:`wheel_roller_forces` so they integrate the same physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rigctl.model.contact import hertz_contact
from rigctl.model.friction import FrictionLaw
from rigctl.model.params import PlantParams


@dataclass
class PlantInputs:
    """What drives the plant during one frame."""

    pressure_cmd_bar: float = 0.0
    """Valve set-point; < 1 bar means vent, clamped to <= 8 bar (the valve's range)."""
    roller_drive_torque_nm: float = 0.0
    """Motor torque on the (left) roller shaft; 0 = coast."""
    brake_torque_cmd_nm: float | None = None
    """Model-validation hook (the paper's torque input): when set, valve and piston are bypassed and the pad
    force is the one whose sliding brake torque is this value. None on the simulated rig."""


@dataclass
class PlantTruth:
    """Everything the simulator publishes or logs as ground truth at one instant (SI units).

    ``creepage`` is eq. 6's (V_roller − V_wheel)/V_roller (denominator regularised near standstill),
    positive when braking; ``slide_velocity_mps`` = V_roller − V_wheel; forces per wheel unless noted.
    """

    t_s: float
    wheel_omega_radps: float
    roller_omega_radps: float
    wheel_angle_rad: float
    roller_angle_rad: float
    wheel_speed_mps: float
    roller_speed_mps: float
    creepage: float
    slide_velocity_mps: float
    mu: float
    mu0: float
    creep_force_n: float
    normal_force_n: float
    adhesion_limit_n: float
    caliper_pressure_bar: float
    pad_normal_force_n: float
    brake_force_n: float
    brake_torque_nm: float
    wheel_locked: bool


@dataclass(frozen=True)
class RigConstants:
    """Parameters resolved for one braked mass: what the equations actually use."""

    mass_kg: float
    wheel_radius_m: float
    roller_radius_m: float
    wheelset_inertia_kgm2: float
    flywheel_inertia_kgm2: float
    """Flywheel inertia referred to the roller shaft (times ratio²)."""
    fixed_roller_inertia_kgm2: float
    """Rollers + drive + gearbox (referred), independent of the mass simulated."""
    roller_inertia_kgm2: float
    normal_force_n: float
    f11_n: float
    contact_a_m: float
    contact_b_m: float
    c11: float
    saturation_exponent: float
    speed_floor_mps: float

    @property
    def effective_mass_kg(self) -> float:
        """The translating mass the roller's inertia represents: J_R / R²."""
        return self.roller_inertia_kgm2 / self.roller_radius_m**2

    @property
    def lever_m(self) -> float:
        """Brake torque over the total creep force in steady braking: r + J_w / (M_eff · r)."""
        return self.wheel_radius_m + self.wheelset_inertia_kgm2 / (
            self.effective_mass_kg * self.wheel_radius_m
        )


def rig_constants(params: PlantParams, mass_kg: float) -> RigConstants:
    """Resolve the config for braked mass ``mass_kg`` (rig scale: also the axle load on the rollers)."""
    if not (mass_kg > 0.0 and math.isfinite(mass_kg)):
        from rigctl.base.errors import ConfigError

        raise ConfigError(f"mass_kg: must be a finite number > 0 (got {mass_kg})")
    g, inert, c = params.geometry, params.inertia, params.contact
    big_r = g.roller_radius_m
    ratio2 = inert.gear_ratio**2
    fly = (
        inert.flywheel_inertia_kgm2 * ratio2
        if inert.flywheel_inertia_kgm2 is not None
        else mass_kg * big_r**2
    )
    fixed = inert.roller_inertia_kgm2 + inert.drive_inertia_kgm2 + inert.gearbox_inertia_kgm2 * ratio2
    normal = mass_kg * c.gravity_mps2 / 2.0
    hz = hertz_contact(
        normal,
        g.wheel_radius_m,
        big_r,
        c.wheel_transverse_radius_m,
        c.roller_crown_radius_m,
        c.young_modulus_pa,
        c.poisson_ratio,
    )
    f11 = c.f11_override_n if c.f11_override_n is not None else float(hz.f11_n)
    return RigConstants(
        mass_kg=mass_kg,
        wheel_radius_m=g.wheel_radius_m,
        roller_radius_m=big_r,
        wheelset_inertia_kgm2=inert.wheelset_inertia_kgm2,
        flywheel_inertia_kgm2=fly,
        fixed_roller_inertia_kgm2=fixed,
        roller_inertia_kgm2=fly + fixed,
        normal_force_n=normal,
        f11_n=f11,
        contact_a_m=float(hz.a_m),
        contact_b_m=float(hz.b_m),
        c11=hz.c11,
        saturation_exponent=c.saturation_exponent,
        speed_floor_mps=c.creepage_speed_floor_mps,
    )


@dataclass
class ContactForces:
    """Creep force per wheel and its partial derivatives with respect to wheel and roller surface speed."""

    creepage: float
    slide_mps: float
    mu: float
    force_n: float
    dF_dvw: float
    dF_dvr: float


def wheel_roller_forces(vw: float, vr: float, k: RigConstants, law: FrictionLaw) -> ContactForces:
    """Creep force per wheel (eq. 5) at wheel/roller surface speeds, with its Jacobian (plain math)."""
    s = vr - vw
    d2 = vr * vr + k.speed_floor_mps * k.speed_floor_mps
    d = math.sqrt(d2)
    xi = s / d
    mu = law.mu_scalar(s)
    w = mu * k.normal_force_n
    n = k.saturation_exponent
    u = k.f11_n * xi
    if w <= 0.0:
        return ContactForces(xi, s, mu, 0.0, 0.0, 0.0)
    dmu = law.dmu_dv_scalar(s) * k.normal_force_n
    if abs(u / w) >= 1e8:  # fully saturated: F = ±μN
        sign = 1.0 if u > 0.0 else -1.0
        return ContactForces(xi, s, mu, sign * w, -sign * dmu, sign * dmu)
    q = abs(u / w) ** n
    base = 1.0 + q
    f = u / base ** (1.0 / n)
    g1 = base ** (-1.0 / n - 1.0)
    dfdw = g1 * u * q / w
    dxi_dvr = 1.0 / d - s * vr / (d2 * d)
    dF_dvw = -g1 * k.f11_n / d - dfdw * dmu
    dF_dvr = g1 * k.f11_n * dxi_dvr + dfdw * dmu
    return ContactForces(xi, s, mu, f, dF_dvw, dF_dvr)
