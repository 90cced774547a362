"""The causal reference: a controller that knows the true adhesion, limited by the same valve and sensors.

Why it exists. The oracle (``oracle.py``) brakes at the adhesion optimum at every instant, as if the caliper
could follow a change of μ0 at once. On rail that changes every few metres (repeated or short patches,
random fluctuation) no controller can do that through a valve with 15 ms of dead time and 50 ms of lag: a
cell can be out of reach for *any* controller. This reference shows where: it is told the cell's true
adhesion profile (what no real controller knows) and brakes at ``margin`` × the true peak force at the speed
and distance it measures now — but it knows nothing of the future (causal), commands through the same
valve (vent or 1–8 bar, pulse-density modulation below 1 bar), sees the same sensors, and when the wheel
slides anyway (the valve was too slow for a drop) it vents until the wheel has recovered. ``default`` is
held within 1.05 × this reference on cells where the oracle is out of reach.

It is a controller like any other (``rigctl.antiskid``'s import-path spec), configured through its
``Params`` (the cell's profile), so the bench runs it on both plants. Distances follow the simulated plant's
convention: the adhesion changes count from the first non-vent valve command.
"""

from __future__ import annotations

from pydantic import Field

from rigctl.antiskid.base import ControllerContext, ControllerOutput
from rigctl.antiskid.common import LowPass, ValveShaper, effective_wheel_mass_kg
from rigctl.base.state import RigState
from rigctl.base.yamlio import StrictModel
from rigctl.config import load_rig_config
from rigctl.model.adhesion import AdhesionTable
from rigctl.model.friction import make_law
from rigctl.model.plant import rig_constants

SPEC = "rigctl.campaign.reference:CausalReference"
"""How the bench names it to ``rigctl.antiskid.get_controller``."""


class ReferenceParams(StrictModel):
    mu0: float = Field(gt=0.0, le=1.0)
    law: str = "fingberg"
    adhesion: list[tuple[float, float | None, float]] = Field(default_factory=list)
    """(from_m, to_m or None, μ0) along the roller distance since the first non-vent valve command."""
    margin: float = Field(0.97, gt=0.0, le=1.0)
    """Fraction of the true peak force aimed at (the top is flat: 0.97 keeps the wheel off the cliff)."""


class CausalReference:
    """Brakes at ``margin`` × the true peak force of the rail it is on now (see the module docstring)."""

    Params = ReferenceParams

    def __init__(self, params: ReferenceParams | None = None) -> None:
        if params is None:
            raise ValueError("CausalReference needs the cell's adhesion profile (Params)")
        self.params = params
        self.name = "reference"

    def mu0_at(self, s_m: float) -> float:
        mu0 = self.params.mu0
        for a, b, m in self.params.adhesion:
            if s_m >= a and (b is None or s_m < b):
                mu0 = m
        return mu0

    def reset(self, ctx: ControllerContext) -> None:
        plant = load_rig_config().plant
        k = rig_constants(plant, ctx.mass_kg)
        self.ctx = ctx
        self.m_w_kg = effective_wheel_mass_kg(ctx)
        self.tables = {
            m: AdhesionTable(make_law(self.params.law, m), k.f11_n, k.normal_force_n, k.saturation_exponent)
            for m in {self.params.mu0, *(x[2] for x in self.params.adhesion)}
        }
        self.valve = ValveShaper(
            min_bar=ctx.valve_min_bar, max_bar=ctx.valve_max_bar, tau_s=ctx.valve_time_constant_s
        )
        self.s_origin_m: float | None = None
        self.sliding = False
        self.slide = LowPass(0.003)
        self.last_cmd_bar = 0.0

    def update(self, state: RigState, demand_bar: float) -> ControllerOutput:
        if not state.valid:
            return ControllerOutput(self.last_cmd_bar, True, {})
        dt = state.dt_s
        if self.s_origin_m is None and state.pressure_cmd_bar >= self.ctx.valve_min_bar:
            self.s_origin_m = state.distance_m
        s = state.distance_m - (self.s_origin_m if self.s_origin_m is not None else state.distance_m)
        v = state.roller_speed_mps
        f_peak = 2.0 * self.tables[self.mu0_at(s)].peak_force(v)
        slide = self.slide.update(v - state.wheel_speed_mps, dt)
        trip = max(0.015, 0.006 * v)
        if slide > trip:
            self.sliding = True
        elif slide < 0.4 * trip:
            self.sliding = False
        f_target = 0.0 if self.sliding else self.params.margin * f_peak  # a slide: vent until it has gone
        r = self.ctx.wheel_radius_m
        torque = f_target * r - self.m_w_kg * state.roller_accel_mps2 * r
        wanted = min(demand_bar, max(torque / self.ctx.brake_torque_per_bar_nm, 0.0))
        if demand_bar <= 0.0:
            wanted = demand_bar
        cmd = self.valve.command(wanted, dt)
        self.last_cmd_bar = cmd
        return ControllerOutput(
            cmd, wanted < demand_bar - 1e-9, {"f_target_n": f_target, "sliding": float(self.sliding)}
        )


def reference_params(
    mu0: float, law: str, adhesion: list[tuple[float, float | None, float]]
) -> dict[str, object]:
    """The ``params`` mapping of one cell (what a manoeuvre's ``antiskid.params`` would hold)."""
    return {"mu0": mu0, "law": law, "adhesion": [list(a) for a in adhesion]}
