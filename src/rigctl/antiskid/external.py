"""``external``: the anti-skid controller is a WSP ECU on the bus, not Python in rigctl.

Controllers never see the bus, and this one does not either: it forwards each ``reset``/``update`` to a
*port* (:class:`EcuPort`) that the runner attaches once the bus is open (``rigctl.control.ecu``). The port
publishes the inputs, waits for the ECU's answer within the cycle and judges it; a silent or faulty ECU
raises, and the loop trips the safe state with the cause (a failing controller always does).
"""

from __future__ import annotations

from typing import Protocol

from rigctl.antiskid.base import ControllerContext, ControllerOutput
from rigctl.base.state import RigState


class EcuPort(Protocol):
    def reset(self, ctx: ControllerContext) -> None: ...

    def exchange(self, state: RigState, demand_bar: float) -> ControllerOutput: ...


class ExternalEcu:
    name = "external"

    def __init__(self) -> None:
        self.port: EcuPort | None = None

    def attach(self, port: EcuPort) -> None:
        self.port = port

    def reset(self, ctx: ControllerContext) -> None:
        if self.port is None:
            raise RuntimeError(
                "the 'external' controller has no ECU port: run it with rigctl run (sim or rig)"
            )
        self.port.reset(ctx)

    def update(self, state: RigState, demand_bar: float) -> ControllerOutput:
        if self.port is None:
            raise RuntimeError("the 'external' controller has no ECU port")
        return self.port.exchange(state, demand_bar)
