"""Physical parameters of the rig (the ``plant:`` section of ``configs/rig.yaml``), validated on load.

Every default is sourced in docs/model.md (paper equation/table, or a derivation stated there). Values that
depend on the run (the braked mass, hence the flywheel inertia of eq. 1 and the wheel load) are not here:
they are arguments of the model functions, so one config serves every axle load.
"""

from __future__ import annotations

from pydantic import Field, model_validator

from rigctl.base.yamlio import StrictModel
from rigctl.model.contact import HERTZ_MAX_CURVATURE_RATIO, curvature_ratio


class GeometryParams(StrictModel):
    """Rolling radii of wheel and roller (both at the contact)."""

    wheel_radius_m: float = Field(0.092, ge=0.02, le=0.5, description="1:5 of a 920 mm wheel")
    roller_radius_m: float = Field(
        0.18, ge=0.05, le=2.0, description="R_R of eq. 1 (paper, 6.48 kg m² at 200 kg)"
    )


class InertiaParams(StrictModel):
    """Rotating parts. The flywheel stands for the braked mass (eq. 1); the others are fixed hardware."""

    wheelset_inertia_kgm2: float = Field(
        0.0314,
        ge=1e-4,
        le=10.0,
        description="wheelset incl. both brake disks, about its axle (from the 0.0955 m lever)",
    )
    roller_inertia_kgm2: float = Field(
        0.052, ge=0.0, le=100.0, description="both rollers and their rigid joint, about the roller axis"
    )
    gearbox_inertia_kgm2: float = Field(
        0.00012,
        ge=0.0,
        le=1.0,
        description="gearbox referred to its fast (flywheel) shaft; times ratio² on the roller",
    )
    drive_inertia_kgm2: float = Field(
        0.012, ge=0.0, le=10.0, description="motor rotor and coupling on the left roller"
    )
    gear_ratio: float = Field(
        10.0, ge=0.1, le=100.0, description="flywheel speed / roller speed (paper section 1)"
    )
    flywheel_inertia_kgm2: float | None = Field(
        None,
        gt=0.0,
        le=100.0,
        description="added flywheel on its own shaft; null = sized by eq. 1 for the run's mass: M R² / ratio²",
    )


class ContactParams(StrictModel):
    """Wheel–roller contact: Hertz geometry and material for Kalker's f11, and the creep-force law (eq. 5)."""

    young_modulus_pa: float = Field(2.1e11, ge=1e10, le=1e12, description="steel")
    poisson_ratio: float = Field(0.3, ge=0.0, le=0.5, description="steel")
    wheel_transverse_radius_m: float | None = Field(
        None,
        ge=0.01,
        le=1000.0,
        description="wheel profile radius across the rolling direction; null = conical (flat)",
    )
    roller_crown_radius_m: float = Field(
        18.0,
        ge=0.01,
        le=10_000.0,
        description="roller head radius across the rolling direction: near-cylindrical (fit to Table 4, see docs)",
    )
    saturation_exponent: float = Field(
        2.0, ge=1.0, le=20.0, description="n of eq. 5 (root 1/n, so F saturates at μN; 2 = eq. 5 as printed)"
    )
    f11_override_n: float | None = Field(
        None,
        ge=1e3,
        le=1e8,
        description="fix Kalker f11 per wheel instead of computing it from Hertz contact",
    )
    gravity_mps2: float = Field(9.81, ge=9.7, le=9.9, description="wheel load per wheel = mass · g / 2")
    creepage_speed_floor_mps: float = Field(
        0.01,
        gt=0.0,
        le=1.0,
        description="creepage denominator sqrt(V² + floor²): finite creepage and force at standstill",
    )


class CaliperParams(StrictModel):
    """Pneumatic caliper (eq. 3), pad contact (eq. 2) and regularised pad–disk friction (eq. 4)."""

    count: int = Field(2, ge=1, le=4, description="one caliper per disk, two disks on the wheelset")
    piston_area_m2: float = Field(
        8.04e-4, ge=1e-5, le=1e-2, description="A_p of eq. 3: one 32 mm piston per side (Brembo P32G)"
    )
    pad_mu: float = Field(0.4, gt=0.0, le=1.0, description="pad–disk friction coefficient (paper, eq. 4)")
    braking_radius_m: float = Field(0.0725, ge=0.01, le=0.5, description="r_b of eq. 4 (paper)")
    chi_n_per_mps: float = Field(1.0e6, ge=1e3, le=1e9, description="χ of eq. 4 (paper)")
    clearance_m: float = Field(1.0e-4, ge=0.0, le=5e-3, description="x0 of eq. 2: pad–disk gap at rest")
    pad_stiffness_n_per_m: float = Field(2.0e7, ge=1e5, le=1e10, description="K of eq. 2")
    pad_damping_n_s_per_m: float = Field(4.0e4, ge=0.0, le=1e7, description="C of eq. 2")
    piston_drag_n_s_per_m: float = Field(
        4.0e3, ge=1.0, le=1e7, description="seal/air drag of the massless piston: sets the free-travel speed"
    )
    return_stiffness_n_per_m: float = Field(
        0.0,
        ge=0.0,
        le=1e8,
        description="seal roll-back spring; 0 = neglected, as the paper neglects seal effects",
    )


class ValveParams(StrictModel):
    """Proportional pressure valve: first-order lag plus dead time; vented, or regulated in 1–8 bar."""

    time_constant_s: float = Field(0.05, ge=0.0, le=5.0, description="first-order lag of caliper pressure")
    dead_time_s: float = Field(0.015, ge=0.0, le=1.0, description="transport delay of the command")
    min_regulated_bar: float = Field(
        1.0, ge=0.0, le=10.0, description="below this the valve vents (paper section 4)"
    )
    max_regulated_bar: float = Field(
        8.0, gt=0.0, le=10.0, description="upper end of linear regulation (paper section 4)"
    )

    @model_validator(mode="after")
    def _range_ordered(self) -> ValveParams:
        if self.max_regulated_bar <= self.min_regulated_bar:
            raise ValueError("max_regulated_bar must be greater than min_regulated_bar")
        return self


class CountingParams(StrictModel):
    """How the paper counts a braking manoeuvre (Tables 2, 3, 6): ramp, origins, stop and slide criteria."""

    ramp_s: float = Field(
        1.0, ge=0.0, le=10.0, description="brake force reaches its final value after this ramp"
    )
    time_origin_before_ramp_s: float = Field(
        0.76,
        ge=0.0,
        le=10.0,
        description="t_stop is counted from this long before the ramp starts (fit to Table 3)",
    )
    distance_origin_before_ramp_s: float = Field(
        1.20,
        ge=0.0,
        le=10.0,
        description="s_stop is counted from this long before the ramp starts (fit to Table 3)",
    )
    stop_speed_mps: float = Field(
        1.0e-3, gt=0.0, le=0.5, description="the roller counts as stopped below this speed"
    )
    slide_creepage: float = Field(0.05, gt=0.0, lt=1.0, description="creepage above which the wheel has slid")


class PlantParams(StrictModel):
    """The rig's physics: geometry, inertias, contact, caliper, valve, and the paper's counting convention."""

    geometry: GeometryParams = Field(default_factory=GeometryParams)
    inertia: InertiaParams = Field(default_factory=InertiaParams)
    contact: ContactParams = Field(default_factory=ContactParams)
    caliper: CaliperParams = Field(default_factory=CaliperParams)
    valve: ValveParams = Field(default_factory=ValveParams)
    counting: CountingParams = Field(default_factory=CountingParams)

    @model_validator(mode="after")
    def _hertz_solvable(self) -> PlantParams:
        g, c = self.geometry, self.contact
        ratio = curvature_ratio(
            g.wheel_radius_m, g.roller_radius_m, c.wheel_transverse_radius_m, c.roller_crown_radius_m
        )
        if ratio > HERTZ_MAX_CURVATURE_RATIO:
            raise ValueError(
                f"contact: the radii give a curvature ratio of {ratio:.3g}, beyond the Hertz solution's range "
                f"({HERTZ_MAX_CURVATURE_RATIO:g}; roller_crown_radius_m or wheel_transverse_radius_m too large "
                "or too small)"
            )
        return self
