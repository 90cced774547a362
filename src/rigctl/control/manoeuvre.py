"""The manoeuvre file an operator runs (``configs/manoeuvres/*.yaml``): schema, validation, loading.

Speeds and loads are given at FULL scale (what the test stands for); the runner converts them to the rig's
1:5 similitude values. Limits are the rig's design limits (400 km/h, 25 t/axle full scale), enforced here at
load time and again by the interlocks at run time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import Field, field_validator

from rigctl.base.yamlio import StrictModel, read_yaml, validate_data
from rigctl.can.limits import VALVE_MAX_BAR, VALVE_MIN_BAR

MAX_SPEED_KMH = 400.0
MAX_AXLE_LOAD_T = 25.0
MIN_SPEED_KMH = 5.0
"""Below walking speed the 1 % spin-up band is finer than the encoders resolve in a cycle."""
MIN_AXLE_LOAD_T = 1.0
"""Below 1 t/axle (40 kg on the rig) the creep force cannot stop the roller within any brake time."""


class BrakeLaw(StrictModel):
    """Demanded caliper pressure: a linear ramp from vent to ``pressure_bar`` over ``ramp_s``, then held.

    The valve cannot regulate between 0 and 1 bar, so the first ``ramp_s / pressure_bar`` seconds of the ramp
    are commanded as vent by the interlocks (documented in docs/safety.md).
    """

    pressure_bar: float = Field(VALVE_MAX_BAR, description="demanded caliper pressure, 1–8 bar")
    ramp_s: float = Field(1.0, ge=0.0, le=10.0, description="time from vent to the demanded pressure")
    hold_after_stop_s: float = Field(0.5, ge=0.0, le=10.0, description="brake held after stop, then released")

    @field_validator("pressure_bar")
    @classmethod
    def _valve_range(cls, v: float) -> float:
        if not VALVE_MIN_BAR <= v <= VALVE_MAX_BAR:
            raise ValueError(
                f"must be within the valve's regulated range {VALVE_MIN_BAR}–{VALVE_MAX_BAR} bar"
            )
        return v


class AntiskidSpec(StrictModel):
    """On unless a manoeuvre says ``enabled: false``: a manoeuvre without the section is protected too."""

    enabled: bool = True
    controller: str = Field(
        "default",
        min_length=1,
        description="built-in name, entry point (group rigctl.antiskid), package.module:Class, or controller YAML",
    )
    params: dict[str, Any] = Field(
        default_factory=dict, description="the controller's parameters, validated by its own Params schema"
    )


class SpinUp(StrictModel):
    """Getting the rig to speed with the motor drive, then letting it settle before the drive lets go."""

    timeout_s: float = Field(60.0, gt=0, le=600, description="spin-up must reach V0 within this time")
    tolerance: float = Field(
        0.01, ge=0.001, le=0.1, description="relative speed band around V0 that counts as reached"
    )
    settle_s: float = Field(0.5, ge=0, le=30, description="time held within the band before torque off")
    coast_s: float = Field(0.1, ge=0, le=10, description="coast after torque off before the brake is applied")


class Manoeuvre(StrictModel):
    """One braking test. Required: v0_kmh, axle_load_t; the rest has documented defaults."""

    name: str = Field("manoeuvre", pattern=r"^[A-Za-z0-9_.-]+$", description="used in the log file name")
    description: str = ""
    v0_kmh: float = Field(ge=MIN_SPEED_KMH, le=MAX_SPEED_KMH, description="full-scale initial speed")
    axle_load_t: float = Field(ge=MIN_AXLE_LOAD_T, le=MAX_AXLE_LOAD_T, description="full-scale axle load")
    brake: BrakeLaw = Field(default_factory=BrakeLaw)
    antiskid: AntiskidSpec = Field(default_factory=AntiskidSpec)
    spinup: SpinUp = Field(default_factory=SpinUp)
    max_brake_s: float = Field(120.0, gt=0, le=1200, description="brake phase longer than this is a fault")
    wheel_lock_limit_s: float = Field(
        1.0,
        gt=0,
        le=600,
        description="wheel locked on a moving roller this long trips the safe state (anti-skid on or off); "
        "raise it for deliberate sliding tests",
    )


def load_manoeuvre(path: str | Path) -> Manoeuvre:
    """Load and validate; a file without ``name`` takes its file stem."""
    p = Path(path)
    data = read_yaml(p)
    if isinstance(data, dict) and "name" not in data:
        data = {**data, "name": p.stem}
    m = validate_data(Manoeuvre, data, str(p))
    if m.antiskid.enabled and m.antiskid.controller != "none":
        from rigctl.antiskid import check_controller

        # an external controller and its parameters fail here, naming the file, not mid-run
        check_controller(m.antiskid.controller, m.antiskid.params, source=f"{p}: antiskid")
    return m
