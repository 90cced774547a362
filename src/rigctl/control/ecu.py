"""The port between the ``external`` anti-skid controller and a WSP ECU on the bus (the controller adapter).

Every ``WSP_INPUTS`` cycle (2 ms: ``drivers/rig.dbc``; in between the last command holds) the port frames the
controller's inputs, sends them, and waits for the ECU's ``WSP_COMMAND`` whose Counter echoes them:

* lockstep: simulated time stands still while the port waits (up to ``lockstep_wait_s`` of wall time), so the
  answer always lands in the cycle that asked for it — the same run, frame for frame, every time;
* realtime / rig: it waits at most ``realtime_wait_s`` into the cycle; a late answer is used next cycle.

The ECU is judged like every node: its command frames by their ``RxChannel`` (DLC, ranges, rolling counter),
freshness against ``stale_factor`` × 2 ms, its ``HB_WSP_ECU`` heartbeat against ``stale_factor`` × 100 ms and
its FAULT state. A silent, stale or faulty ECU raises :class:`EcuFailed` (a ``rigctl.base.trips.TripError``),
which the loop turns into the safe state with that trip: kind ``stale`` / ``heartbeat`` / ``device_fault``,
source ``wsp_ecu``, the cause naming the ECU; an implausible command (above 8 bar) passes to the interlocks, which
clamp it and count it, and the raw command is in the log (``/control/external``: ``ecu_cmd_bar``).
"""

from __future__ import annotations

import math
import time

from rigctl.antiskid.base import ControllerContext, ControllerOutput
from rigctl.base.clock import Clock
from rigctl.base.state import RigState
from rigctl.base.trips import Trip, TripError, TripKind
from rigctl.drivers.hardware import RigHardware
from rigctl.drivers.safety import ControllerState, NodeState

SOURCE = "wsp_ecu"
"""The trips' source (as ``wheel_encoder``, ``valve``... for the rig's own nodes)."""


class EcuFailed(TripError):
    """The WSP ECU is silent (no valid WSP_COMMAND: ``stale``), its heartbeat is lost (``heartbeat``) or it
    reports FAULT (``device_fault``): judged like every other node, so the loop's safe state follows with that
    kind and source ``wsp_ecu`` — not as a software fault of the controller."""

    def __init__(self, kind: TripKind, detail: str) -> None:
        super().__init__(Trip(kind, SOURCE, detail))


class BusEcuPort:
    def __init__(
        self,
        hw: RigHardware,
        clock: Clock,
        *,
        lockstep_wait_s: float = 1.0,
        realtime_wait_s: float = 0.0003,
    ) -> None:
        self.hw = hw
        self.ecu = hw.ecu
        self.clock = clock
        self.wait_s = lockstep_wait_s if clock.lockstep else realtime_wait_s
        self.started_s = math.nan
        self.sent = 0
        self.answered = 0
        self.late = 0

    def reset(self, ctx: ControllerContext) -> None:
        """Brake application: from now on the ECU is expected (its channels join the rig's)."""
        self.ctx = ctx
        self.ecu.expected = True
        self.started_s = math.nan

    def _await(self, counter: int, commands_before: int) -> float:
        """Poll the bus until the answer to the inputs with ``counter`` is in, or the wait is over; returns the
        wall time waited."""
        ecu = self.ecu
        t0 = time.perf_counter()
        deadline = t0 + self.wait_s
        now_s = self.clock.now_s()
        while True:
            self.hw.poll(now_s)
            if ecu.commands > commands_before and ecu.counter == counter:
                self.answered += 1
                return time.perf_counter() - t0
            t = time.perf_counter()
            if t >= deadline:
                self.late += 1
                return t - t0
            if self.clock.lockstep:
                time.sleep(2e-5)

    def exchange(self, state: RigState, demand_bar: float) -> ControllerOutput:
        ecu = self.ecu
        t = state.t_s
        if math.isnan(self.started_s):
            self.started_s = t
        waited_s = 0.0
        if ecu.tx.due(t):
            counter = ecu.tx.counter
            msg = ecu.inputs_frame(
                wheel_speed_mps=state.wheel_speed_mps,
                ref_speed_mps=state.roller_speed_mps,
                creepage=state.creepage,
                brake_force_n=state.brake_force_n,
                demand_bar=demand_bar,
                phase=int(ControllerState.BRAKING),
                now_s=t,
            )
            before = ecu.commands
            if self.hw.send(msg):
                ecu.tx.mark_sent(t)
                self.sent += 1
                waited_s = self._await(counter, before)
        since = t - self.started_s
        timeout = ecu.cmd.stale_after_s
        if since > timeout and not (t - ecu.last_cmd_s <= timeout):
            last = "never" if math.isnan(ecu.last_cmd_s) else f"{(t - ecu.last_cmd_s) * 1e3:.1f} ms ago"
            raise EcuFailed(
                TripKind.STALE,
                f"WSP_ECU silent: last valid WSP_COMMAND {last} (timeout {timeout * 1e3:.1f} ms; "
                f"{ecu.cmd.stats.counter_errors} counter, {ecu.cmd.stats.range_errors} range errors)",
            )
        hb_timeout = ecu.hb.stale_after_s
        if since > hb_timeout and ecu.hb.is_stale(t):
            raise EcuFailed(
                TripKind.HEARTBEAT, f"WSP_ECU heartbeat lost (HB_WSP_ECU timeout {hb_timeout * 1e3:.0f} ms)"
            )
        if ecu.state == int(NodeState.FAULT):
            raise EcuFailed(TripKind.DEVICE_FAULT, "WSP_ECU reports FAULT in its heartbeat")
        cmd = ecu.pressure_cmd_bar if math.isfinite(ecu.pressure_cmd_bar) else 0.0
        return ControllerOutput(
            pressure_cmd_bar=cmd,
            active=ecu.active,
            internals={
                "ecu_cmd_bar": cmd,
                "ecu_counter": float(ecu.counter),
                "ecu_commands": float(ecu.commands),
                "ecu_wait_us": waited_s * 1e6,
                "ecu_late": float(self.late),
            },
        )
