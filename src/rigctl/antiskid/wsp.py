"""``wsp``: wheel slide protection of the kind fitted in service (EN 15595 / UIC 541-05 style).

A service WSP knows a reference speed, the axle's speed and its deceleration, and drives a dump/hold valve
pair: *apply* (the demand passes), *hold* (the caliper pressure is kept), *dump* (vented). It does not know
the adhesion curve; it reacts to slip and deceleration crossing thresholds, with hysteresis and timers so the
valves do not chatter, and with a safety timer so it can never keep the brake off for long.

Thresholds (rig scale; the similitude keeps accelerations and creepage, divides speeds and times by √5):

* slip Δv = v_ref − v_wheel; *hold* above max(``hold_dv_min_mps``, ``hold_slip``·v_ref), *dump* above
  max(``dump_dv_min_mps``, ``dump_slip``·v_ref). Service units use ~5–15 % slip and 1–3 km/h minimums; the
  rig's creep-force peak is at 0.1–0.3 % creepage, so the defaults here are tighter (1.5 % / 3 %) while
  keeping the minimums above the encoder's speed noise.
* deceleration: the wheel decelerating faster than the reference by ``hold_decel_mps2`` holds, by
  ``dump_decel_mps2`` (with slip above half the hold threshold) dumps — the early warning of a slide.
* hysteresis: dump ends only when slip is back below the hold threshold *and* the wheel re-accelerates
  (a > ``reaccel_mps2`` or slip under ``release_fraction`` of the hold threshold); hold ends when slip has been
  below ``release_fraction``·hold threshold for ``hold_min_s``.
* re-application: stepwise like a service valve, at ``reapply_rate_bar_s`` from the held pressure back to the
  demand (a slide during re-application is caught by the thresholds again).
* timers: each dump lasts at least ``dump_min_s``; dump+hold in a row never exceed ``max_release_s``
  (EN 15595's release-time limit; then the demand is applied whatever the slip).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

from rigctl.antiskid.base import ControllerContext, ControllerOutput
from rigctl.antiskid.common import LowPass, ReferenceSpeed, ValveShaper, observed_adhesion_force_n
from rigctl.base.state import RigState


class WspMode(IntEnum):
    APPLY = 0
    HOLD = 1
    DUMP = 2


@dataclass(frozen=True)
class WspParams:
    reference: str = "roller"
    hold_slip: float = 0.015
    dump_slip: float = 0.03
    hold_dv_min_mps: float = 0.04
    dump_dv_min_mps: float = 0.08
    hold_decel_mps2: float = 2.0
    dump_decel_mps2: float = 4.0
    reaccel_mps2: float = 0.5
    release_fraction: float = 0.5
    dump_min_s: float = 0.02
    hold_min_s: float = 0.05
    max_release_s: float = 2.0
    reapply_rate_bar_s: float = 6.0
    accel_tau_s: float = 0.005
    min_speed_mps: float = 0.5
    """Below this reference speed the WSP stops acting (creepage has no meaning near standstill)."""


@dataclass
class WheelSlideProtection:
    params: WspParams = field(default_factory=WspParams)
    name: str = "wsp"

    def reset(self, ctx: ControllerContext) -> None:
        self.ctx = ctx
        self.mode = WspMode.APPLY
        self.t_mode_s = 0.0
        self.t_release_s = 0.0
        self.t_calm_s = 0.0
        self.hold_bar = 0.0
        self.apply_limit_bar = math.inf
        self.valve = ValveShaper(
            min_bar=ctx.valve_min_bar, max_bar=ctx.valve_max_bar, tau_s=ctx.valve_time_constant_s
        )
        self.ref = ReferenceSpeed(source=self.params.reference, mass_kg=ctx.mass_kg)
        self.rel_accel = LowPass(self.params.accel_tau_s)
        self.last_cmd_bar = 0.0

    def _enter(self, mode: WspMode) -> None:
        if mode != self.mode:
            self.mode = mode
            self.t_mode_s = 0.0

    def update(self, state: RigState, demand_bar: float) -> ControllerOutput:
        p = self.params
        dt = state.dt_s
        f_n = observed_adhesion_force_n(self.ctx, state)
        v_ref = self.ref.update(state, f_n)
        if demand_bar <= 0.0 or not state.valid or v_ref < p.min_speed_mps:
            self._enter(WspMode.APPLY)
            self.apply_limit_bar = math.inf
            self.t_release_s = 0.0
            cmd = demand_bar if state.valid or demand_bar <= 0.0 else self.last_cmd_bar
            self.last_cmd_bar = self.valve.command(cmd, dt) if cmd > 0 else 0.0
            return ControllerOutput(self.last_cmd_bar, False, {"mode": float(self.mode), "v_ref_mps": v_ref})

        slip_mps = v_ref - state.wheel_speed_mps
        hold_th = max(p.hold_dv_min_mps, p.hold_slip * v_ref)
        dump_th = max(p.dump_dv_min_mps, p.dump_slip * v_ref)
        # Wheel acceleration relative to the reference (roller) — negative while the wheel falls away.
        a_rel = self.rel_accel.update(state.wheel_accel_mps2 - state.roller_accel_mps2, dt)
        self.t_mode_s += dt
        calm = slip_mps < p.release_fraction * hold_th
        self.t_calm_s = self.t_calm_s + dt if calm else 0.0

        dump_now = slip_mps > dump_th or (a_rel < -p.dump_decel_mps2 and slip_mps > 0.5 * hold_th)
        hold_now = slip_mps > hold_th or a_rel < -p.hold_decel_mps2

        if self.mode == WspMode.APPLY:
            if dump_now:
                self._enter(WspMode.DUMP)
            elif hold_now:
                self.hold_bar = state.pressure_bar
                self._enter(WspMode.HOLD)
        elif self.mode == WspMode.DUMP:
            recovering = a_rel > p.reaccel_mps2 or calm
            if self.t_mode_s >= p.dump_min_s and slip_mps < hold_th and recovering:
                self.hold_bar = state.pressure_bar
                self._enter(WspMode.HOLD)
        elif self.mode == WspMode.HOLD:
            if dump_now:
                self._enter(WspMode.DUMP)
            elif self.t_calm_s >= p.hold_min_s:
                self.apply_limit_bar = self.hold_bar
                self._enter(WspMode.APPLY)

        if self.mode == WspMode.APPLY:
            self.t_release_s = 0.0
        else:
            self.t_release_s += dt
            if self.t_release_s > p.max_release_s:
                # Release-time limit: brake again whatever the slip says.
                self.apply_limit_bar = max(self.hold_bar, self.ctx.valve_min_bar)
                self._enter(WspMode.APPLY)
                self.t_release_s = 0.0

        if self.mode == WspMode.DUMP:
            wanted = 0.0
        elif self.mode == WspMode.HOLD:
            wanted = min(self.hold_bar, demand_bar)
        else:
            self.apply_limit_bar += p.reapply_rate_bar_s * dt
            wanted = min(demand_bar, self.apply_limit_bar)
        cmd = self.valve.command(wanted, dt)
        self.last_cmd_bar = cmd
        active = self.mode != WspMode.APPLY or (math.isfinite(self.apply_limit_bar) and wanted < demand_bar)
        return ControllerOutput(
            cmd,
            bool(active),
            {
                "mode": float(self.mode),
                "v_ref_mps": v_ref,
                "slip_mps": slip_mps,
                "hold_threshold_mps": hold_th,
                "dump_threshold_mps": dump_th,
                "rel_accel_mps2": a_rel,
                "wanted_bar": wanted,
            },
        )
