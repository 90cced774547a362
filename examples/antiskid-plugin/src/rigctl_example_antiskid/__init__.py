"""A creepage-band limiter: the pressure follows the demand while the creepage stays under a target band,
and is taken back in proportion to the excess above it.

It only uses what every rigctl controller gets (``RigState``, the demand, the ``ControllerContext``), so it
shows the whole contract of an external controller:

* a class with ``name``, ``reset(ctx)`` and ``update(state, demand_bar) -> ControllerOutput``;
* a ``Params`` schema (here a pydantic model) that rigctl validates ``antiskid.params`` against and passes
  to the constructor;
* registered by the entry point ``example-creep-band`` in the group ``rigctl.antiskid`` (pyproject.toml).
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from rigctl.antiskid.base import ControllerContext, ControllerOutput
from rigctl.base.state import RigState


class CreepBandParams(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    target_creepage: float = Field(0.01, gt=0.0, le=0.2, description="creepage the pressure is limited to")
    release_gain_bar_per_s: float = Field(
        30.0, gt=0.0, description="pressure taken back per second per unit creepage over the band, ×1000"
    )
    reapply_rate_bar_s: float = Field(16.0, gt=0.0, description="how fast the pressure returns to the demand")
    min_speed_mps: float = Field(0.5, ge=0.0, description="below this roller speed the demand passes")


class CreepBand:
    Params = CreepBandParams
    name = "example-creep-band"

    def __init__(self, params: CreepBandParams | None = None) -> None:
        self.params = params or CreepBandParams()
        self.p_bar = 0.0

    def reset(self, ctx: ControllerContext) -> None:
        self.ctx = ctx
        self.p_bar = 0.0

    def update(self, state: RigState, demand_bar: float) -> ControllerOutput:
        p = self.params
        dt = max(state.dt_s, 0.0)
        if state.roller_speed_mps < p.min_speed_mps or not state.valid:
            self.p_bar = demand_bar
            return ControllerOutput(pressure_cmd_bar=demand_bar, active=False)
        excess = state.creepage - p.target_creepage
        if excess > 0.0:
            self.p_bar -= p.release_gain_bar_per_s * 1000.0 * excess * dt
        else:
            self.p_bar += p.reapply_rate_bar_s * dt
        self.p_bar = min(max(self.p_bar, 0.0), demand_bar)
        cmd = self.p_bar
        if 0.0 < cmd < self.ctx.valve_min_bar:  # the valve regulates 1–8 bar, or vents
            cmd = 0.0
        active = cmd < demand_bar - 1e-9
        return ControllerOutput(
            pressure_cmd_bar=cmd, active=active, internals={"excess_creepage": excess, "p_bar": self.p_bar}
        )
