"""The one small interface every anti-skid controller implements: state and dt in, pressure command out.

Controllers never see the bus or the drivers; the loop hands them a :class:`RigState` (which carries the
measured ``dt_s``) and the pressure the manoeuvre's law demands now. Interlocks run after the controller, so
a controller cannot command what the rig must not do, but a good controller respects the valve's range
itself (vented, or 1–8 bar) so that it knows what is really applied.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from rigctl.base.state import RigState
from rigctl.can.limits import VALVE_MAX_BAR, VALVE_MIN_BAR
from rigctl.model.params import PlantParams


@dataclass(frozen=True)
class ControllerContext:
    """Rig constants a controller may rely on (from the rig config), fixed for one run."""

    wheel_radius_m: float
    wheel_inertia_kgm2: float
    braking_radius_m: float
    pad_mu: float
    mass_kg: float
    valve_min_bar: float = VALVE_MIN_BAR
    valve_max_bar: float = VALVE_MAX_BAR
    valve_time_constant_s: float = 0.05
    valve_dead_time_s: float = 0.01
    rate_hz: float = 1000.0
    brake_torque_per_bar_nm: float = 4.66
    """Brake torque per bar of caliper pressure (both calipers, sliding pads): the model's caliper law."""
    creep_stiffness_n: float = 0.0
    """Kalker f11 per wheel (N per unit creepage): the slope of the creep-force curve at zero creepage."""
    normal_force_n: float = 0.0
    """Wheel–roller normal load per wheel."""

    @classmethod
    def from_plant(cls, params: PlantParams, mass_kg: float, rate_hz: float = 1000.0) -> ControllerContext:
        """What the loop hands ``reset``: the constants of the rig config for this braked mass."""
        from rigctl.model.caliper import torque_for_pressure_nm
        from rigctl.model.plant import rig_constants

        k = rig_constants(params, mass_kg)
        return cls(
            wheel_radius_m=params.geometry.wheel_radius_m,
            wheel_inertia_kgm2=params.inertia.wheelset_inertia_kgm2,
            braking_radius_m=params.caliper.braking_radius_m,
            pad_mu=params.caliper.pad_mu,
            mass_kg=mass_kg,
            valve_min_bar=params.valve.min_regulated_bar,
            valve_max_bar=params.valve.max_regulated_bar,
            valve_time_constant_s=params.valve.time_constant_s,
            valve_dead_time_s=params.valve.dead_time_s,
            rate_hz=rate_hz,
            brake_torque_per_bar_nm=torque_for_pressure_nm(1.0, params.caliper),
            creep_stiffness_n=k.f11_n,
            normal_force_n=k.normal_force_n,
        )


@dataclass
class ControllerOutput:
    pressure_cmd_bar: float
    """0 = vent; otherwise the regulated range 1–8 bar (interlocks enforce it anyway)."""
    active: bool
    """True while the controller is modifying the demand (dumping, holding, regulating)."""
    internals: dict[str, float] = field(default_factory=dict)
    """Numbers worth logging under /control/<name> (thresholds, mode, estimates)."""


class AntiskidController(Protocol):
    name: str

    def reset(self, ctx: ControllerContext) -> None:
        """Start of a brake application."""
        ...

    def update(self, state: RigState, demand_bar: float) -> ControllerOutput: ...
