"""The control loop: read → estimate → watchdogs → phases → anti-skid → interlocks → write, at a fixed rate.

One :class:`ControlLoop` runs one manoeuvre. It owns no bus and no clock: it is handed a
:class:`~rigctl.drivers.hardware.RigHardware` (the rig or the simulated plant — the same thing, a bus) and a
:class:`~rigctl.base.clock.Clock` (lockstep or realtime — they differ only in how ``sleep_until`` waits).

Safe state (docs/safety.md): entered in the very cycle a cause is detected, so its first command frame leaves
in that cycle's write. Motor torque off; the brake per ``safety.fail_safe_brake`` (apply a fixed pressure,
vent, or hold the last command); rigctl's heartbeat reports SAFE with error bits; no controller runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from rigctl.antiskid.base import AntiskidController, ControllerContext
from rigctl.base.clock import Clock
from rigctl.base.state import RigState
from rigctl.config import RigConfig
from rigctl.control.estimator import Estimator, EstimatorParams
from rigctl.control.interlocks import Demand, InterlockCounters, apply_interlocks, limit_pressure_bar
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.phases import Phase, PhaseInputs, Sequencer
from rigctl.control.timing import DeadlineScheduler
from rigctl.control.watchdog import Watchdog, WatchdogParams
from rigctl.drivers.hardware import RigCommand, RigHardware, RigReadings
from rigctl.drivers.safety import ControllerError, ControllerState

_HB_STATE: dict[Phase, int] = {
    Phase.PREFLIGHT: int(ControllerState.PREFLIGHT),
    Phase.SPINUP: int(ControllerState.SPINUP),
    Phase.SETTLE: int(ControllerState.SETTLE),
    Phase.COAST: int(ControllerState.SETTLE),
    Phase.BRAKE: int(ControllerState.BRAKING),
    Phase.RELEASE: int(ControllerState.RELEASE),
    Phase.DONE: int(ControllerState.DONE),
    Phase.SAFE: int(ControllerState.SAFE),
}
"""rigctl's heartbeat state per phase (the DBC's VAL_ table has no COAST: it reports SETTLE)."""

STATE_FIELDS = (
    "t_s",
    "phase",
    "roller_speed_mps",
    "wheel_speed_mps",
    "creepage",
    "distance_m",
    "brake_force_n",
    "pressure_cmd_bar",
    "pressure_bar",
    "antiskid_active",
    "brake_demand_bar",
    "wheel_accel_mps2",
    "roller_accel_mps2",
    "slide_velocity_mps",
    "adhesion_force_n",
    "brake_torque_nm",
    "valid",
    "drive_speed_mps",
    "drive_torque_nm",
)
"""Fields of one ``/rig/state`` record (the first ten are the issue's contract)."""

Sink = Callable[[int, dict[str, Any]], None]


@dataclass
class LoopEvent:
    t_s: float
    level: str
    text: str


@dataclass
class LoopResult:
    phase: Phase
    cause: str | None
    trip_t_s: float | None
    trip_cycle: int | None
    brake_start_s: float | None
    stop_s: float | None
    columns: dict[str, list[Any]]
    stats: dict[str, float]
    interlocks: InterlockCounters
    events: list[LoopEvent] = field(default_factory=list)


def _error_bits(cause: str) -> int:
    """RIGCTL_HEARTBEAT.Errors bits for a trip cause (the nodes and the log see why rigctl is SAFE)."""
    if "stale" in cause or "heartbeat" in cause:
        return int(ControllerError.INPUT_STALE)
    if "bus" in cause:
        return int(ControllerError.BUS_FAULT)
    if "loop" in cause:
        return int(ControllerError.LOOP_OVERRUN)
    if "implausible" in cause or "frozen" in cause or "tracking" in cause:
        return int(ControllerError.IMPLAUSIBLE_INPUT)
    return 0


def controller_context(rig: RigConfig, mass_kg: float) -> ControllerContext:
    return ControllerContext.from_plant(rig.plant, mass_kg, rig.loop.rate_hz)


class ControlLoop:
    def __init__(
        self,
        rig: RigConfig,
        manoeuvre: Manoeuvre,
        hw: RigHardware,
        clock: Clock,
        *,
        v0_mps: float,
        mass_kg: float,
        controller: AntiskidController | None,
        stop_speed_mps: float,
        on_state: Sink | None = None,
        on_row: Callable[[int, tuple[Any, ...]], None] | None = None,
        on_control: Callable[[int, str, dict[str, float]], None] | None = None,
        on_event: Callable[[int, str, str], None] | None = None,
        safe_max_s: float = 10.0,
    ) -> None:
        self.rig = rig
        self.m = manoeuvre
        self.hw = hw
        self.clock = clock
        self.v0_mps = v0_mps
        self.mass_kg = mass_kg
        self.controller = controller
        self.ctx = controller_context(rig, mass_kg)
        self.on_state = on_state
        self.on_row = on_row
        """Like ``on_state`` with the row tuple in ``STATE_FIELDS`` order (the run log's lean path: no dict)."""
        self.on_control = on_control
        self.on_event = on_event
        self.safe_max_s = safe_max_s
        s = rig.safety
        g = rig.plant.geometry
        self.period_s = 1.0 / rig.loop.rate_hz
        self.seq = Sequencer(
            manoeuvre,
            v0_mps=v0_mps,
            stop_speed_mps=stop_speed_mps,
            stop_hold_s=s.stop_hold_s,
            preflight_timeout_s=s.preflight_timeout_s,
        )
        self.stop_speed_mps = stop_speed_mps
        self.est = Estimator(
            EstimatorParams(
                wheel_radius_m=g.wheel_radius_m,
                roller_radius_m=g.roller_radius_m,
                wheel_inertia_kgm2=rig.plant.inertia.wheelset_inertia_kgm2,
                braking_radius_m=rig.plant.caliper.braking_radius_m,
            )
        )
        self.wd = Watchdog(
            WatchdogParams(
                overspeed_mps=(1.0 + s.overspeed_margin) * v0_mps,
                roller_radius_m=g.roller_radius_m,
                wheel_radius_m=g.wheel_radius_m,
                overrun_trip_s=rig.loop.overrun_trip_s,
                valve_time_constant_s=rig.plant.valve.time_constant_s,
                valve_dead_time_s=rig.plant.valve.dead_time_s,
                stuck_force_frames=s.stuck_force_frames,
            )
        )
        self.interlocks = InterlockCounters()
        self.cause: str | None = None
        self.trip_t_s: float | None = None
        self.trip_cycle: int | None = None
        self._abort: str | None = None
        self._hb_errors = 0
        self._tare_since: float | None = None
        self._tared = False
        self._torque_off_since: float | None = None
        self._last_pressure_cmd = 0.0
        self._safe_stopped_since: float | None = None
        self.rows: list[tuple[Any, ...]] = []
        """One row per cycle, in STATE_FIELDS order (a tuple append is the cheapest record there is)."""
        self.events: list[LoopEvent] = []
        self.last_state: RigState | None = None
        self.last_readings: RigReadings | None = None
        self.cycle_index = 0
        self.preflight_problem = "waiting for first readings"
        self.on_cycle: Callable[[ControlLoop], None] | None = None
        """Called after each cycle (the console's snapshot hook; must be cheap)."""

    # ------------------------------------------------------------------ external requests
    def request_abort(self, reason: str) -> None:
        """Operator abort (Ctrl-C, SIGTERM, a UI button); safe state at the next cycle. Signal-safe."""
        if self._abort is None:
            self._abort = reason

    @property
    def aborted(self) -> bool:
        return self._abort is not None and self.cause == self._abort

    # ------------------------------------------------------------------ helpers
    def _event(self, t_s: float, level: str, text: str) -> None:
        self.events.append(LoopEvent(t_s, level, text))
        if self.on_event is not None:
            self.on_event(self.clock.wall_ns(t_s), level, text)

    def _trip(self, t_s: float, cause: str) -> None:
        if self.seq.phase is Phase.SAFE:
            return
        self.cause = cause
        self._hb_errors = _error_bits(cause)
        self.trip_t_s = t_s
        self.trip_cycle = self.cycle_index
        self.seq.trip(t_s)
        self._event(t_s, "error", f"safe state: {cause}")

    def _preflight(self, r: RigReadings, t_s: float) -> bool:
        """All nodes there, inputs plausible, valve vented, rig still; then tare the force beam at zero pressure."""
        s = self.rig.safety
        problem = None
        for name, rd in r.devices():
            if rd.stale or not rd.valid:
                problem = f"{name} {'stale' if rd.stale else 'invalid'}"
                break
        if problem is None:
            dead = [n for n, ok in r.safety.heartbeats.items() if not ok]
            if dead:
                problem = f"no heartbeat from {', '.join(sorted(dead))}"
            elif (
                abs(r.roller.omega_radps) * self.rig.plant.geometry.roller_radius_m
                > s.preflight_max_speed_mps
            ):
                problem = "roller not at standstill"
            elif (
                abs(r.wheel.omega_radps) * self.rig.plant.geometry.wheel_radius_m > s.preflight_max_speed_mps
            ):
                problem = "wheel not at standstill"
            elif r.valve.pressure_bar > s.preflight_max_pressure_bar:
                problem = f"valve not vented ({r.valve.pressure_bar:.2f} bar)"
            elif r.drive.fault or r.valve.fault:
                problem = "drive or valve reports a fault"
        if problem is not None:
            if self._tare_since is not None:
                self.hw.force.end_tare()
            self._tare_since = None
            self.preflight_problem = problem
            return False
        if self._tared:
            return True
        if self._tare_since is None:
            self._tare_since = t_s
            self.hw.force.begin_tare()
            self.preflight_problem = "taring force beam"
            return False
        if t_s - self._tare_since >= s.tare_s:
            tare = self.hw.force.end_tare()
            self._tared = True
            self._event(
                t_s, "info", f"pre-flight ok; force beam tared at {tare if tare is not None else 0.0:.1f} N"
            )
            self.preflight_problem = ""
            return True
        return False

    def _safe_demand(self) -> Demand:
        s = self.rig.safety
        if s.fail_safe_brake == "apply":
            p = s.fail_safe_pressure_bar
        elif s.fail_safe_brake == "hold":
            p = self._last_pressure_cmd
        else:
            p = 0.0
        return Demand(pressure_bar=p, drive_enable=False, drive_speed_setpoint_mps=0.0, drive_torque_off=True)

    # ------------------------------------------------------------------ one cycle
    def cycle(self, t_s: float, lateness_s: float) -> bool:
        """Run one cycle at ``t_s``; returns False when the run is over."""
        hw = self.hw
        # Freshness is judged at the cycle's deadline, not at its (late) start: a stall of this process (which
        # on the simulated plant stalls the plant thread too) must not make every input look stale at once.
        # The loop watchdog judges the lateness itself.
        r = hw.read(t_s - lateness_s)
        self.last_readings = r
        inputs_valid = r.wheel.valid and r.roller.valid and r.force.valid and r.valve.valid
        w_om = r.wheel.omega_radps if math.isfinite(r.wheel.omega_radps) else 0.0
        r_om = r.roller.omega_radps if math.isfinite(r.roller.omega_radps) else 0.0
        st = self.est.update(
            t_s,
            wheel_omega_radps=w_om,
            roller_omega_radps=r_om,
            roller_angle_rad=r.roller.angle_rad,
            brake_force_n=r.force.force_n if math.isfinite(r.force.force_n) else 0.0,
            pressure_bar=r.valve.pressure_bar if math.isfinite(r.valve.pressure_bar) else 0.0,
            valid=inputs_valid,
        )
        self.last_state = st
        phase = self.seq.phase

        # watchdogs: the first cause trips the safe state in this very cycle
        if phase is not Phase.SAFE:
            cause = self._abort or self.wd.always(r, t_s)
            if cause is None and phase not in (Phase.PREFLIGHT, Phase.DONE):
                cause = self.wd.loop_late(lateness_s) or self.wd.armed(r, t_s)
            if cause is None and self.seq.fault is not None:
                cause = self.seq.fault
            if cause is not None:
                self._trip(t_s, cause)

        preflight_ok = self._preflight(r, t_s) if self.seq.phase is Phase.PREFLIGHT else True
        drive_torque_on = self._drive_torque_on(r, t_s)
        po = self.seq.step(
            PhaseInputs(t_s, st.roller_speed_mps, drive_torque_on, preflight_ok, st.pressure_bar)
        )
        if self.seq.fault is not None and self.seq.phase is not Phase.SAFE:
            self._trip(t_s, self.seq.fault)
            po = replace(po, demand=self._safe_demand())
        if po.transition:
            self._event(t_s, "info", po.transition)
            if self.seq.phase is Phase.BRAKE:
                self.est.mark_brake_start(r.roller.angle_rad)
                if self.controller is not None:
                    self.controller.reset(self.ctx)
        if self.seq.phase is Phase.PREFLIGHT and self.seq.fault is None and self.cycle_index % 500 == 499:
            self._event(t_s, "warning", f"pre-flight: {self.preflight_problem}")

        demand = po.demand
        active = False
        if self.seq.phase is Phase.SAFE:
            demand = self._safe_demand()
        elif self.seq.phase is Phase.BRAKE and self.controller is not None:
            try:
                out = self.controller.update(st, po.brake_demand_bar)
            except Exception as exc:  # a controller bug must not take the loop down: safe state instead
                self._trip(t_s, f"anti-skid controller {self.controller.name!r} failed: {exc!r}")
                out = None
            if out is None:
                demand = self._safe_demand()
            else:
                demand = Demand(
                    out.pressure_cmd_bar,
                    demand.drive_enable,
                    demand.drive_speed_setpoint_mps,
                    demand.drive_torque_off,
                )
                active = out.active
            if out is not None and self.on_control is not None:
                self.on_control(
                    self.clock.wall_ns(t_s),
                    self.controller.name,
                    {
                        "t_s": t_s,
                        "demand_bar": po.brake_demand_bar,
                        "command_bar": out.pressure_cmd_bar,
                        "active": float(active),
                        **out.internals,
                    },
                )

        safe = self.seq.phase is Phase.SAFE
        cmd = apply_interlocks(
            demand, drive_reports_torque=drive_torque_on, safe_state=safe, counters=self.interlocks
        )
        if cmd.drive_torque_off and self._torque_off_since is None:
            self._torque_off_since = t_s
        elif not cmd.drive_torque_off:
            self._torque_off_since = None
        errors = self._hb_errors if safe else 0
        hw.write(
            RigCommand(
                cmd.pressure_bar,
                cmd.drive_enable,
                cmd.drive_speed_setpoint_mps,
                cmd.drive_torque_off,
                _HB_STATE[self.seq.phase],
                False,
                errors,
            ),
            t_s,
        )
        p_cmd = limit_pressure_bar(cmd.pressure_bar)
        self._last_pressure_cmd = p_cmd if not safe else self._last_pressure_cmd
        self.wd.note_command(t_s, p_cmd)
        self.est.pressure_cmd_bar = p_cmd

        row = (
            t_s,
            self.seq.phase.value,
            st.roller_speed_mps,
            st.wheel_speed_mps,
            st.creepage,
            st.distance_m,
            st.brake_force_n,
            p_cmd,
            st.pressure_bar,
            active,
            po.brake_demand_bar,
            st.wheel_accel_mps2,
            st.roller_accel_mps2,
            st.slide_velocity_mps,
            st.adhesion_force_n,
            st.brake_torque_nm,
            st.valid,
            r.drive.speed_mps if math.isfinite(r.drive.speed_mps) else 0.0,
            r.drive.torque_nm if math.isfinite(r.drive.torque_nm) else 0.0,
        )
        self.rows.append(row)
        if self.on_row is not None:
            self.on_row(self.clock.wall_ns(t_s), row)
        if self.on_state is not None:
            self.on_state(self.clock.wall_ns(t_s), dict(zip(STATE_FIELDS, row, strict=True)))
        self.cycle_index += 1
        return not self._finished(t_s, st)

    def columns(self) -> dict[str, list[Any]]:
        """The per-cycle records as columns (for the summary metrics)."""
        if not self.rows:
            return {k: [] for k in STATE_FIELDS}
        return {k: list(col) for k, col in zip(STATE_FIELDS, zip(*self.rows, strict=True), strict=True)}

    def _drive_torque_on(self, r: RigReadings, t_s: float) -> bool:
        """Does the drive (still) drive? Its own status when fresh; when its status is missing, assume it does
        until torque off has been commanded for 20 ms (its command watchdog drops torque by then)."""
        d = r.drive
        if not d.stale and d.frames > 0:
            return d.enabled and not d.torque_off
        return self._torque_off_since is None or t_s - self._torque_off_since < 0.02

    def _finished(self, t_s: float, st: RigState) -> bool:
        if self.seq.finished:
            return True
        if self.seq.phase is Phase.SAFE:
            if abs(st.roller_speed_mps) < self.stop_speed_mps:
                if self._safe_stopped_since is None:
                    self._safe_stopped_since = t_s
                return t_s - self._safe_stopped_since >= 0.2
            self._safe_stopped_since = None
            return self.trip_t_s is not None and t_s - self.trip_t_s >= self.safe_max_s
        return False

    # ------------------------------------------------------------------ the loop
    def run(self, *, max_cycles: int | None = None) -> LoopResult:
        clock = self.clock
        t0 = clock.now_s()
        sched = DeadlineScheduler(self.period_s, t0)
        n = 0
        while True:
            now = clock.now_s()
            late = sched.start_cycle(now)
            keep_going = self.cycle(now, late)
            if self.on_cycle is not None:
                self.on_cycle(self)
            n += 1
            nxt = sched.end_cycle(now, clock.now_s())
            if not keep_going or (max_cycles is not None and n >= max_cycles):
                break
            clock.sleep_until(nxt)
        # Leave the rig commanded safe: vent only if stopped, torque off either way.
        return LoopResult(
            phase=self.seq.phase,
            cause=self.cause,
            trip_t_s=self.trip_t_s,
            trip_cycle=self.trip_cycle,
            brake_start_s=self.seq.brake_start_s,
            stop_s=self.seq.stop_s,
            columns=self.columns(),
            stats=sched.stats.summary(),
            interlocks=self.interlocks,
            events=self.events,
        )
