"""Proportional pressure valve controller of the caliper: set-point in, measured caliper pressure out.

The pressure dynamics (first-order lag, dead time, the 1–8 bar regulation range, venting below 1 bar) are the
model's valve (``RealtimeStepper.valve``); this node is its controller board: it decodes VALVE_CMD, applies
the fail-safe when RIGCTL (its heartbeat or its command) is lost or the e-stop chain is open, reports the
pressure from its own sensor (with noise) and the status bits, including a tracking fault when the pressure
does not follow the set-point (a stuck or slow valve).

The tracking diagnosis compares the pressure with what this valve, healthy, would make of the set-points
(its own lag and dead time lumped into one first-order response), not with the raw set-point: against the
raw set-point a healthy valve twice as slow as nominal (100 ms lag, 30 ms dead time) stands more than 1 bar
behind a 1 s ramp to 8 bar for most of the ramp and reported FaultTracking on an ordinary brake.
"""

from __future__ import annotations

import math
from typing import Any

from rigctl.can.limits import VALVE
from rigctl.sim.nodes.base import ERR_FAULT, NodeContext, Signals, SimNode, TxSchedule


class ValveNode(SimNode):
    dbc_name = "VALVE"
    target = "valve"

    def __init__(self, ctx: NodeContext) -> None:
        super().__init__(ctx)
        real = ctx.sim.valve
        self.noise_bar = real.pressure_noise_bar
        self.failsafe = real.failsafe
        self.tracking_error_bar = real.tracking_error_bar
        self.tracking_timeout_s = real.tracking_timeout_s
        self.setpoint_bar = 0.0
        self.vent_cmd = True
        self.last_cmd_s: float | None = None
        self.estop = False
        self.applied_bar = 0.0
        """The set-point the valve regulates to now (0 = vented), after fail-safe and e-stop."""
        self._tracking_since_s: float | None = None
        self.tracking_fault = False
        self.cmd_timeout = True
        self._tau_regulate_s = ctx.valve_time_constant_s + ctx.valve_dead_time_s
        self._tau_exhaust_s = ctx.valve_exhaust_time_constant_s + ctx.valve_dead_time_s
        self.expected_bar = 0.0
        """Where this valve, healthy, would be now (the tracking diagnosis's reference)."""
        self._expected_t_s: float | None = None

    def on_command(self, name: str, signals: Signals, t_s: float) -> None:
        if t_s < self.boot_t_s:
            return  # rebooting: not listening
        if name == "VALVE_CMD":
            self.setpoint_bar = float(signals.get("PressureSetpoint", 0.0))
            self.vent_cmd = bool(signals.get("Vent", 1))
            self.last_cmd_s = t_s

    def main_signal(self, message_name: str) -> str | None:
        return "Pressure" if message_name == "VALVE_STATUS" else None

    def default_amplitude(self, kind: str) -> float:
        return 0.5 if kind == "noise_burst" else 3.0

    def update(self, t_s: float, caliper_pressure_bar: float) -> float:
        """The valve's effective set-point for the next model frame (0 = vent); also tracks its own faults."""
        timeout_s = self.hb_timeout_s
        cmd_fresh = self.last_cmd_s is not None and t_s - self.last_cmd_s <= timeout_s
        hb_s = self.rigctl_hb_last_s  # rigctl_alive(t_s), inlined (every frame)
        self.cmd_timeout = not (cmd_fresh and hb_s is not None and t_s - hb_s <= self._hb_limit_s)
        if self.estop or t_s < self.boot_t_s:
            target = 0.0  # the chain vents it, or the controller is rebooting (no output while it boots)
        elif self.cmd_timeout:
            target = self.applied_bar if self.failsafe == "hold" else 0.0
        elif self.vent_cmd:
            target = 0.0
        else:
            target = VALVE.limit(self.setpoint_bar)  # the contract's 1–8 bar: below 1 bar it vents
        self.applied_bar = target
        dt = 0.0 if self._expected_t_s is None else t_s - self._expected_t_s
        self._expected_t_s = t_s
        tau = self._tau_regulate_s if target > 0.0 else self._tau_exhaust_s
        if tau > 0.0 and dt > 0.0:
            self.expected_bar += (target - self.expected_bar) * (1.0 - math.exp(-dt / tau))
        elif tau <= 0.0:
            self.expected_bar = target
        if abs(caliper_pressure_bar - self.expected_bar) > self.tracking_error_bar:
            if self._tracking_since_s is None:
                self._tracking_since_s = t_s
            elif t_s - self._tracking_since_s > self.tracking_timeout_s:
                self.tracking_fault = True
        else:
            self._tracking_since_s = None
            self.tracking_fault = False
        return target

    def signals(self, tx: TxSchedule, t_s: float, truth: Any) -> Signals:
        pressure = float(truth.caliper_pressure_bar)
        if self.noise_bar > 0.0:
            pressure += self.gauss(self.noise_bar)
        return {
            "Pressure": pressure,
            "SupplyOk": 1,
            "Vented": 1 if self.applied_bar <= 0.0 else 0,
            "FaultCoil": 0,
            "FaultSensor": 0,
            "FaultTracking": 1 if self.tracking_fault else 0,
            "CmdTimeout": 1 if self.cmd_timeout else 0,
        }

    def on_reboot(self, t_s: float) -> None:
        # A rebooted controller has no set-point: vented until the next VALVE_CMD.
        self.setpoint_bar = 0.0
        self.vent_cmd = True
        self.last_cmd_s = None
        self._tracking_since_s = None
        self.tracking_fault = False
        self.expected_bar = 0.0
        self._expected_t_s = None

    def state_and_errors(self, t_s: float) -> tuple[int, int]:
        state, errors = super().state_and_errors(t_s)
        if self.tracking_fault:
            errors |= ERR_FAULT
        return state, errors
