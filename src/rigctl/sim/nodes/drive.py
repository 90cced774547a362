"""Motor drive on the left roller: a PI speed loop with a torque limit, acting on the roller shaft.

Enable (and not TorqueOff) → the drive ramps its reference to the set-point (``ramp_mps2``) and the PI loop
spins the roller up within ``torque_limit_nm`` (with ``inertia_feedforward`` the ramp's acceleration × the load
inertia is fed forward); a ramp to set-point 0 ends with torque removed at standstill (OFF1); TorqueOff, a lost RIGCTL (heartbeat or DRIVE_CMD older than
the timeout) or an open e-stop chain remove the torque at once and the roller coasts. The current loop is a
first-order lag on the applied torque. Speed is read from the drive's own motor encoder (the true roller
speed here).
"""

from __future__ import annotations

import math
from typing import Any

from rigctl.sim.nodes.base import ERR_FAULT, NodeContext, Signals, SimNode, TxSchedule

_AT_SPEED_TOL_MPS = 0.05
_AT_SPEED_TOL_REL = 0.01


_SS1_STANDSTILL_MPS = 0.005
"""Below this roller speed an e-stop's controlled stop removes torque (STO)."""


class DriveNode(SimNode):
    dbc_name = "DRIVE"
    target = "drive"

    def __init__(self, ctx: NodeContext) -> None:
        super().__init__(ctx)
        real = ctx.sim.drive
        self.torque_limit_nm = real.torque_limit_nm
        self.kp = real.speed_kp_nms
        self.ki = real.speed_ki_nm
        self.tau_s = real.torque_time_constant_s
        self.ramp_mps2 = real.ramp_mps2
        self.radius_m = ctx.roller_radius_m
        self.ff_inertia_kgm2 = ctx.drive_load_inertia_kgm2 if real.inertia_feedforward else 0.0
        """Load inertia for the acceleration feedforward (``DriveRealism.inertia_feedforward``)."""
        self.enable_cmd = False
        self.torque_off_cmd = True
        self.setpoint_mps = 0.0
        self.last_cmd_s: float | None = None
        self.estop = False
        self.enabled = False
        self.cmd_timeout = True
        self.reference_mps = 0.0
        self.integral_nm = 0.0
        self.torque_nm = 0.0
        self.speed_mps = 0.0
        self._lag_dt = self._lag_tau = -1.0
        self._lag = 0.0
        self._ss1 = False
        self._ramp_sign = 1.0
        """Direction of the last non-zero reference: a stop to 0 ends once the speed reaches or passes 0."""

    def on_command(self, name: str, signals: Signals, t_s: float) -> None:
        if t_s < self.boot_t_s:
            return  # rebooting: not listening
        if name == "DRIVE_CMD":
            self.enable_cmd = bool(signals.get("Enable", 0))
            self.torque_off_cmd = bool(signals.get("TorqueOff", 1))
            self.setpoint_mps = float(signals.get("SpeedSetpoint", 0.0))
            self.last_cmd_s = t_s

    def main_signal(self, message_name: str) -> str | None:
        return "Speed" if message_name == "DRIVE_STATUS" else None

    def default_amplitude(self, kind: str) -> float:
        return 0.5 if kind == "noise_burst" else 5.0

    def update(self, t_s: float, roller_omega_radps: float, dt_s: float) -> float:
        """Torque on the roller shaft for the next model frame, N·m."""
        timeout_s = self.hb_timeout_s
        cmd_fresh = self.last_cmd_s is not None and t_s - self.last_cmd_s <= timeout_s
        hb_s = self.rigctl_hb_last_s  # rigctl_alive(t_s), inlined (every frame)
        self.cmd_timeout = not (cmd_fresh and hb_s is not None and t_s - hb_s <= self._hb_limit_s)
        self.speed_mps = roller_omega_radps * self.radius_m
        booting = t_s < self.boot_t_s
        run = (
            self.enable_cmd
            and not self.torque_off_cmd
            and not self.cmd_timeout
            and not self.estop
            and not booting
        )
        # The e-stop is a stop of category 1 (IEC 60204-1; the drive's SS1): a flywheel rig is decelerated
        # under control on the drive's ramp, and torque is removed once it stands (docs/safety.md).
        ss1 = self.estop and not booting and abs(self.speed_mps) > _SS1_STANDSTILL_MPS
        if ss1:
            if not self._ss1:  # the stop starts from where the roller is, with no torque stored in the loop
                self._ss1 = True
                self.integral_nm = 0.0
                self.torque_nm = min(self.torque_nm, 0.0)
                self.reference_mps = self.speed_mps
                self.enabled = True
            self.setpoint_mps = 0.0
            run = True
        else:
            self._ss1 = False
        if self.reference_mps != 0.0:
            self._ramp_sign = 1.0 if self.reference_mps > 0.0 else -1.0
        if (
            run
            and not ss1
            and self.setpoint_mps == 0.0
            and self.reference_mps == 0.0
            and self.speed_mps * self._ramp_sign <= _SS1_STANDSTILL_MPS
        ):
            # A stop to set-point 0 ends as the e-stop's does (the drive's OFF1: ramp down, pulses off at
            # standstill): torque is removed once the roller stands, so the integral — which carried the
            # ramp's decelerating torque — cannot drive the roller on past 0 into reverse. "Stands" is
            # "at or past 0 in the ramp's direction", not |v| within a window: the speed leads the reference
            # by about a frame, and when it had left the ±5 mm/s window by the frame the reference reached 0
            # (100 km/h, 20 t) the integral drove the roller to −0.3 m/s and it was let go at −0.025 m/s.
            run = False
        if not run:
            # Safe torque off: no torque at once (STO), the loop restarts from the actual speed next time.
            self.enabled = False
            self.torque_nm = 0.0
            self.integral_nm = 0.0
            self.reference_mps = self.speed_mps
            return 0.0
        if not self.enabled:
            self.enabled = True
            self.reference_mps = self.speed_mps
        step = self.ramp_mps2 * dt_s
        err_ref = self.setpoint_mps - self.reference_mps
        d_ref = max(-step, min(step, err_ref))
        self.reference_mps += d_ref
        err_radps = (self.reference_mps - self.speed_mps) / self.radius_m
        # the reference's acceleration × the load inertia, fed forward: the integral holds the load torque
        # only, so nothing carries the ramp's torque past its end (no overshoot into reverse after a stop)
        ff = self.ff_inertia_kgm2 * d_ref / (dt_s * self.radius_m) if dt_s > 0.0 else 0.0
        demand = self.kp * err_radps + self.integral_nm + ff
        limit = self.torque_limit_nm
        # Integrate only while not saturated in the direction of the error (anti-windup by clamping).
        if not ((demand >= limit and err_radps > 0) or (demand <= -limit and err_radps < 0)):
            self.integral_nm += self.ki * err_radps * dt_s
            self.integral_nm = max(-limit, min(limit, self.integral_nm))
        demand = max(-limit, min(limit, self.kp * err_radps + self.integral_nm + ff))
        if self.tau_s > 0.0:
            if dt_s != self._lag_dt or self.tau_s != self._lag_tau:  # the same every frame: computed once
                self._lag_dt, self._lag_tau = dt_s, self.tau_s
                self._lag = 1.0 - math.exp(-dt_s / self.tau_s)
            self.torque_nm += (demand - self.torque_nm) * self._lag
        else:
            self.torque_nm = demand
        return self.torque_nm

    def on_reboot(self, t_s: float) -> None:
        # A rebooted drive is disabled until the next DRIVE_CMD enables it.
        self.enable_cmd = False
        self.torque_off_cmd = True
        self.last_cmd_s = None

    def signals(self, tx: TxSchedule, t_s: float, truth: Any) -> Signals:
        speed = float(truth.roller_speed_mps)
        at_speed = self.enabled and abs(speed - self.setpoint_mps) <= max(
            _AT_SPEED_TOL_MPS, _AT_SPEED_TOL_REL * abs(self.setpoint_mps)
        )
        return {
            "Speed": speed,
            "Torque": self.torque_nm,
            "Enabled": 1 if self.enabled else 0,
            "TorqueOffActive": 0 if self.enabled else 1,
            "AtSpeed": 1 if at_speed else 0,
            "FaultOvercurrent": 0,
            "FaultOvertemp": 0,
            "FaultEncoder": 0,
            "FaultDcLink": 0,
            "CmdTimeout": 1 if self.cmd_timeout else 0,
        }

    def state_and_errors(self, t_s: float) -> tuple[int, int]:
        state, errors = super().state_and_errors(t_s)
        if self.estop:
            errors |= ERR_FAULT
        return state, errors
