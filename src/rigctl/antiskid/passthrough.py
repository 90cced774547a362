"""``none``: no anti-skid. The demand goes to the valve unchanged (the interlocks still apply).

It is the baseline of the bench: with 8 bar demanded at low adhesion the wheel locks and slides.
"""

from __future__ import annotations

from rigctl.antiskid.base import ControllerContext, ControllerOutput
from rigctl.base.state import RigState


class PassThrough:
    name = "none"

    def reset(self, ctx: ControllerContext) -> None:
        self.ctx = ctx

    def update(self, state: RigState, demand_bar: float) -> ControllerOutput:
        return ControllerOutput(pressure_cmd_bar=demand_bar, active=False)
