"""The control loop: read → estimate → watchdogs → phases → anti-skid → interlocks → write, at a fixed rate.

One :class:`ControlLoop` runs one manoeuvre. It owns no bus and no clock: it is handed a
:class:`~rigctl.drivers.hardware.RigHardware` (the rig or the simulated plant — the same thing, a bus) and a
:class:`~rigctl.base.clock.Clock` (lockstep or realtime — they differ only in how ``sleep_until`` waits).

A cycle is a chain of named stages with a typed value between each (``read`` → :class:`RigReadings`,
``estimate`` → :class:`RigState`, ``supervise`` → a :class:`Trip` or None, ``sequence`` →
:class:`PhaseOutput`, ``control`` → :class:`Demand`, ``interlock`` → :class:`Demand`, ``write`` → the
valve set-point actually framed, ``record``). The command that went on the bus is the one truth the
watchdog, the estimator and the log see.

Safe state (docs/safety.md): entered in the very cycle a cause is detected, so its first command frame leaves
in that cycle's write; :class:`~rigctl.control.safestate.SafeStop` alone decides what it commands and when
the rig is at rest. An exception anywhere in a cycle trips it and the safe command is written in the same
cycle.
"""

from __future__ import annotations

import contextlib
import math
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from rigctl.antiskid.base import AntiskidController, ControllerContext
from rigctl.base.clock import Clock
from rigctl.base.rows import RowStore
from rigctl.base.state import RigState
from rigctl.base.trips import Trip, TripError, TripKind, heartbeat_bits
from rigctl.config import RigConfig
from rigctl.control.estimator import Estimator, EstimatorParams
from rigctl.control.interlocks import Demand, InterlockCounters, apply_interlocks
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.phases import (  # the members as globals: see phases.py
    _BRAKE,
    _DONE,
    _PREFLIGHT,
    _SAFE,
    Phase,
    PhaseInputs,
    PhaseOutput,
    Sequencer,
)
from rigctl.control.safestate import SafeStop, SafeStopParams
from rigctl.control.timing import DeadlineScheduler
from rigctl.control.watchdog import Watchdog, WatchdogParams, physical_limits
from rigctl.drivers.hardware import RigCommand, RigHardware, RigReadings
from rigctl.drivers.safety import ControllerState
from rigctl.model.plant import rig_constants

_NO_SKIP: frozenset[str] = frozenset()
"""No source distrusted (the watchdog's ``skip`` outside the safe state)."""
_PHASE_VALUE: dict[Phase, str] = {ph: ph.value for ph in Phase}
"""``phase.value`` by a dict lookup (an enum's ``value`` is a Python-level descriptor: two calls, every cycle)."""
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
    trip: Trip | None
    trip_t_s: float | None
    trip_cycle: int | None
    brake_start_s: float | None
    stop_s: float | None
    columns: dict[str, list[Any]]
    stats: dict[str, float]
    interlocks: InterlockCounters
    events: list[LoopEvent] = field(default_factory=list)
    safe: dict[str, Any] = field(default_factory=dict)
    """How the safe state went: mode, escalation, rest confirmed, later trips (empty if none)."""


def controller_context(rig: RigConfig, mass_kg: float) -> ControllerContext:
    return ControllerContext.from_plant(rig.plant, mass_kg, rig.loop.rate_hz)


_DEVICE_OF_NODE = {
    "WHEEL_ENC": "wheel_encoder",
    "ROLLER_ENC": "roller_encoder",
    "FORCE_BEAM": "force_beam",
    "VALVE": "valve",
    "DRIVE": "drive",
    "SAFETY": "safety",
}


@dataclass(slots=True)
class ControlOutput:
    """The control stage's value: what goes to the interlocks, and what the controller did."""

    demand: Demand
    active: bool = False
    estop_request: bool = False


class ControlLoop:
    """One manoeuvre's loop. Lifecycle as ros2_control has it: the manager (``runner.run_manoeuvre``)
    configures it (the constructor: every stage built from its own config section), activates it
    (:meth:`run`) and deactivates it (:meth:`deactivate`: the last command before rigctl stops sending)."""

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
        safe_max_s: float = 180.0,
        overrun_trip_s: float = 0.1,
    ) -> None:
        self.rig = rig
        self.m = manoeuvre
        self.hw = hw
        self.clock = clock
        self.v0_mps = v0_mps
        self.controller = controller
        self.ctx = controller_context(rig, mass_kg)
        self.on_state = on_state
        self.on_row = on_row
        """Like ``on_state`` with the row tuple in ``STATE_FIELDS`` order (the run log's lean path: no dict)."""
        self.on_control = on_control
        self.on_event = on_event
        s = rig.safety
        g = rig.plant.geometry
        self.period_s = 1.0 / rig.loop.rate_hz
        self.stop_speed_mps = stop_speed_mps
        self.seq = Sequencer(
            manoeuvre,
            v0_mps=v0_mps,
            stop_speed_mps=stop_speed_mps,
            stop_hold_s=s.stop_hold_s,
            preflight_timeout_s=s.preflight_timeout_s,
            release_vented_bar=s.preflight_max_pressure_bar,
        )
        self.est = Estimator(
            EstimatorParams(
                wheel_radius_m=g.wheel_radius_m,
                roller_radius_m=g.roller_radius_m,
                wheel_inertia_kgm2=rig.plant.inertia.wheelset_inertia_kgm2,
                braking_radius_m=rig.plant.caliper.braking_radius_m,
            )
        )
        lim = physical_limits(rig.plant, mass_kg, _drive_torque_max_nm(hw), 1.0 / rig.loop.rate_hz)
        self.wd = Watchdog(
            WatchdogParams(
                overspeed_mps=v0_mps + max(s.overspeed_margin * v0_mps, s.overspeed_min_mps),
                overrun_trip_s=overrun_trip_s,
                valve_time_constant_s=rig.plant.valve.time_constant_s,
                valve_dead_time_s=rig.plant.valve.dead_time_s,
                valve_noise_bar=s.valve_noise_bar,
                tracking_error_bar=s.valve_noise_bar,
                stuck_force_frames=s.stuck_force_frames,
                wheel_lock_limit_s=manoeuvre.wheel_lock_limit_s,
                wheel_frame_accel_mps2=lim.wheel_accel_mps2,
                roller_frame_accel_mps2=lim.roller_accel_mps2,
                drive_accel_mps2=lim.roller_accel_mps2,
                valve_max_bar=rig.plant.valve.max_regulated_bar,
                valve_min_bar=rig.plant.valve.min_regulated_bar,
                cycle_s=1.0 / rig.loop.rate_hz,
                brake_force_per_bar_n=lim.brake_force_per_bar_n,
                force_jump_n=lim.force_jump_n,
                valve_frame_s=hw.valve.rx.cycle_s,
                drive_frame_s=hw.drive.rx.cycle_s,
                reading_delay_s=max(
                    0.0,
                    max(ch.stale_after_s - s.stale_factor * ch.cycle_s for ch in (hw.valve.rx, hw.drive.rx)),
                ),
            )
        )
        k = rig_constants(rig.plant, mass_kg)
        k_brake_lever = rig.plant.caliper.braking_radius_m / k.wheel_radius_m
        self.safe = SafeStop(
            SafeStopParams(
                stop_speed_mps=stop_speed_mps,
                vented_bar=s.preflight_max_pressure_bar,
                fail_safe_pressure_bar=s.fail_safe_pressure_bar,
                fail_safe_brake=s.fail_safe_brake,
                min_apply_bar=rig.plant.valve.min_regulated_bar,
                valve_tau_s=rig.plant.valve.time_constant_s,
                slide_floor_mps=self.est.p.creepage_speed_floor_mps,
                roller_mass_kg=k.roller_inertia_kgm2 / k.roller_radius_m**2,
                wheel_mass_kg=k.wheelset_inertia_kgm2 / k.wheel_radius_m**2,
                brake_lever=k_brake_lever,
                rim_force_per_bar_n=self.ctx.brake_torque_per_bar_nm / k.wheel_radius_m,
                max_s=safe_max_s,
            )
        )
        self.interlocks = InterlockCounters()
        self._abort: Trip | None = None
        self._unmask_later_trips = False
        """In the safe state, pass the watchdog the sources already reported (``_distrusted_sources``)."""
        self._tracebacks: set[tuple[str, ...]] = set()
        """Software faults whose traceback is already in the log (type, place)."""
        self._reported: set[Trip] = set()
        self._tare_since: float | None = None
        self._tared = False
        self._estop_seen_clear = False
        """The safety chain has read clear (fresh) in this run's pre-flight: an e-stop latched from before
        is a pre-flight problem that starting the run resets; one pressed after this is a trip, never reset
        by rigctl (it reset any latched chain in pre-flight, so a press there was undone and the rig spun up)."""
        self._torque_off_since: float | None = None
        self.rows = RowStore(STATE_FIELDS)
        """One row per cycle, in STATE_FIELDS order: appended as a tuple (the cheapest record there is), packed
        into per-column arrays every few hundred cycles (``rigctl.base.rows``: ~150 B per cycle, not ~600)."""
        self.events: list[LoopEvent] = []
        self.last_state: RigState | None = None
        self.last_readings: RigReadings | None = None
        self.cycle_index = 0
        self.preflight_problem = "waiting for first readings"
        self.on_cycle: Callable[[ControlLoop], None] | None = None
        """Called after each cycle (the console's snapshot hook; must be cheap)."""
        # The values handed from one stage to the next inside a cycle, one object each, refilled every cycle:
        # none outlives its cycle (the sequencer, the interlocks and ``RigHardware.write`` only read them), and
        # refilling a few fields costs a third of building the object (~2.5k instructions each, every cycle).
        self._phase_in = PhaseInputs(0.0, 0.0, False, False, 0.0)
        self._co = ControlOutput(Demand(0.0, False, 0.0, True))
        self._ctl_demand = Demand(0.0, False, 0.0, True)
        """The controller's demand (every braking cycle); the interlocks and the write only read it."""
        self._cmd = RigCommand()

    # ------------------------------------------------------------------ what others read
    @property
    def trip(self) -> Trip | None:
        return self.safe.trip

    @property
    def cause(self) -> str | None:
        return self.safe.trip.text if self.safe.trip is not None else None

    @property
    def trip_t_s(self) -> float | None:
        return self.safe.trip_t_s

    @property
    def trip_cycle(self) -> int | None:
        return self.safe.trip_cycle

    # ------------------------------------------------------------------ external requests
    def request_abort(self, reason: str) -> None:
        """Operator abort (Ctrl-C, SIGTERM, a UI button); safe state at the next cycle. Signal-safe."""
        if self._abort is None:
            self._abort = Trip(TripKind.OPERATOR, "operator", reason)

    @property
    def aborted(self) -> bool:
        return self._abort is not None and self.safe.trip == self._abort

    # ------------------------------------------------------------------ helpers
    def _event(self, t_s: float, level: str, text: str) -> None:
        self.events.append(LoopEvent(t_s, level, text))
        if self.on_event is not None:
            self.on_event(self.clock.wall_ns(t_s), level, text)

    def _trip(self, t_s: float, trip: Trip) -> None:
        """Every detection goes here; the safe-state owner keeps the first and distrusts each failed source."""
        escalated = self.safe.escalated
        phase_before = self.seq.phase
        if self.safe.enter(trip, t_s, self.cycle_index):
            # the sources were checked fresh and valid only once pre-flight passed: before that (an abort
            # while the nodes still boot) a not-yet-fresh source is no finding, and unmasking every one of them
            # distrusted them all, so rest could never be confirmed (a 180 s hold after a 0.6 s abort)
            self._unmask_later_trips = phase_before is not _PREFLIGHT
            self.seq.trip(t_s)
            self._event(t_s, "error", f"safe state: {trip.text}")
        elif trip not in self._reported:
            self._event(t_s, "warning", f"in the safe state: {trip.text}")
        self._reported.add(trip)
        if self.safe.escalated and not escalated:
            self._event(t_s, "error", f"e-stop requested: {self.safe.escalated}")

    # ------------------------------------------------------------------ stages
    def _read(self, t_s: float, lateness_s: float) -> RigReadings:
        # Freshness is judged at the cycle's deadline, not at its (late) start: a stall of this process (which
        # on the simulated plant stalls the plant thread too) must not make every input look stale at once.
        r = self.hw.read(t_s - lateness_s)
        self.last_readings = r
        return r

    def _estimate(self, r: RigReadings, t_s: float) -> RigState:
        isfinite = math.isfinite  # a non-finite reading counts as 0 (four tests a cycle)
        v_w, v_r, f_n, p_bar = r.wheel.speed_mps, r.roller.speed_mps, r.force.force_n, r.valve.pressure_bar
        st = self.est.update(
            t_s,
            wheel_speed_mps=v_w if isfinite(v_w) else 0.0,
            roller_speed_mps=v_r if isfinite(v_r) else 0.0,
            roller_angle_rad=r.roller.angle_rad,
            brake_force_n=f_n if isfinite(f_n) else 0.0,
            pressure_bar=p_bar if isfinite(p_bar) else 0.0,
            valid=self._inputs_trusted(r),
        )
        self.last_state = st
        return st

    def _inputs_trusted(self, r: RigReadings) -> bool:
        """Every input the state depends on is fresh, valid and not distrusted by the safe state (a frozen
        encoder keeps sending valid-looking frames: once found out, its numbers are not the state's)."""
        if not (
            r.wheel.valid
            and r.roller.valid
            and r.force.valid
            and r.valve.valid
            and not (r.wheel.stale or r.roller.stale or r.force.stale or r.valve.stale)
        ):
            return False
        distrusted = self.safe.distrusted
        return not distrusted or not (distrusted & {"wheel_encoder", "roller_encoder", "force_beam", "valve"})

    def _supervise(self, r: RigReadings, st: RigState, t_s: float, lateness_s: float) -> None:
        """Watchdogs: the first trip puts the rig in the safe state in this very cycle; later ones (a second
        fault while stopping) still reach the safe-state owner, which stops trusting their sources."""
        phase = self.seq.phase
        trip = self._abort if phase is not _SAFE else None
        if phase is _PREFLIGHT and not self._estop_seen_clear:
            sf = r.safety
            self._estop_seen_clear = sf.valid and not sf.stale and not sf.estop
        trip = trip or self.wd.always(r, t_s, estop_is_trip=phase is not _PREFLIGHT or self._estop_seen_clear)
        if trip is None and phase is not _PREFLIGHT and phase is not _DONE:
            if phase is not _SAFE:
                trip = self.wd.loop_late(lateness_s)
            trip = trip or self.wd.armed(
                r,
                t_s,
                braking=phase is _BRAKE,
                roller_accel_mps2=st.roller_accel_mps2,
                skip=self._distrusted_sources() if phase is _SAFE and self._unmask_later_trips else _NO_SKIP,
            )
        if trip is None and self.seq.fault is not None:
            trip = self.seq.fault
        if trip is not None:
            self._trip(t_s, _device_source(trip))

    def _distrusted_sources(self) -> frozenset[str]:
        """Sources whose checks must not mask the others' in the safe state: what it no longer trusts and
        what already tripped, by device and by DBC node name (heartbeats name nodes)."""
        s = self.safe
        d = set(s.blamed)  # a source only in doubt (another's trip's ``also``) keeps its checks
        d.update(t.source for t in s.later_trips)
        if s.trip is not None:
            d.add(s.trip.source)
        return frozenset(d).union(node for node, dev in _DEVICE_OF_NODE.items() if dev in d)

    def _sequence(self, r: RigReadings, st: RigState, t_s: float, drive_torque_on: bool) -> PhaseOutput:
        preflight_ok = self._preflight(r, st, t_s) if self.seq.phase is _PREFLIGHT else True
        roller = r.roller
        trusted = roller.valid and not roller.stale  # its distance, else NaN: the band judged on the speed
        inp = self._phase_in  # refilled (see __init__): every field, as PhaseInputs(...) would set them
        inp.t_s = t_s
        inp.roller_speed_mps = st.roller_speed_mps
        inp.drive_torque_on = drive_torque_on
        inp.preflight_ok = preflight_ok
        inp.pressure_bar = st.pressure_bar
        inp.preflight_problem = self.preflight_problem if not preflight_ok else ""
        inp.roller_distance_m = roller.distance_m if trusted else math.nan
        inp.roller_node_t_s = roller.node_t_s if trusted else math.nan
        po = self.seq.step(inp)
        if self.seq.fault is not None and self.seq.phase is not _SAFE:
            self._trip(t_s, self.seq.fault)
        if po.transition:
            self._event(t_s, "info", po.transition)
            if self.seq.phase is _BRAKE:
                self.est.mark_brake_start(r.roller.angle_rad)
                if self.controller is not None:
                    self.controller.reset(self.ctx)
        if self.seq.phase is _PREFLIGHT and self.seq.fault is None and self.cycle_index % 500 == 499:
            self._event(t_s, "warning", f"pre-flight: {self.preflight_problem}")
        return po

    def _control(self, r: RigReadings, st: RigState, po: PhaseOutput, t_s: float) -> ControlOutput:
        co = self._co  # refilled (see __init__): every field, as ControlOutput(...) would set them
        if self.seq.phase is _SAFE:
            sc = self.safe.command(r, st, t_s)
            co.demand, co.active, co.estop_request = sc.demand, False, sc.estop_request
            return co
        demand = po.demand
        if self.seq.phase is not _BRAKE or self.controller is None:
            co.demand, co.active, co.estop_request = demand, False, False
            return co
        out = self.controller.update(st, po.brake_demand_bar)
        if self.on_control is not None:
            self.on_control(
                self.clock.wall_ns(t_s),
                self.controller.name,
                {
                    "t_s": t_s,
                    "demand_bar": po.brake_demand_bar,
                    "command_bar": out.pressure_cmd_bar,
                    "active": float(out.active),
                    **out.internals,
                },
            )
        cd = self._ctl_demand  # refilled (see __init__): every field, as Demand(...) would set them
        cd.pressure_bar = out.pressure_cmd_bar
        cd.drive_enable = demand.drive_enable
        cd.drive_speed_setpoint_mps = demand.drive_speed_setpoint_mps
        cd.drive_torque_off = demand.drive_torque_off
        co.demand = cd
        co.active, co.estop_request = out.active, False
        return co

    def _interlock(self, co: ControlOutput, drive_torque_on: bool, t_s: float) -> Demand:
        cmd = apply_interlocks(
            co.demand,
            drive_reports_torque=drive_torque_on,
            safe_state=self.seq.phase is _SAFE,
            counters=self.interlocks,
        )
        if cmd.drive_torque_off and self._torque_off_since is None:
            self._torque_off_since = t_s
        elif not cmd.drive_torque_off:
            self._torque_off_since = None
        return cmd

    def _write(self, cmd: Demand, estop_request: bool, t_s: float) -> float:
        """Frame the command; returns the valve set-point actually sent (vent = 0), the one command truth."""
        safe = self.seq.phase is _SAFE
        state = self._heartbeat_state()
        if self.seq.phase is _PREFLIGHT and state == ControllerState.IDLE:
            self.hw.request_estop_reset(
                t_s
            )  # the latch reset request (RIGCTL_ESTOP_RESET, at most every 100 ms)
        rc = self._cmd  # refilled (see __init__): every field, as RigCommand(...) would set them
        rc.pressure_cmd_bar = cmd.pressure_bar
        rc.drive_enable = cmd.drive_enable
        rc.drive_speed_setpoint_mps = cmd.drive_speed_setpoint_mps
        rc.drive_torque_off = cmd.drive_torque_off
        rc.controller_state = state
        rc.estop_request = estop_request
        rc.controller_errors = heartbeat_bits(self.safe.trip) if safe else 0
        sp = self.hw.write(rc, t_s)
        p_cmd = 0.0 if sp.vent else sp.setpoint_bar
        self.wd.note_command(t_s, p_cmd)
        self.est.pressure_cmd_bar = p_cmd
        return p_cmd

    def _heartbeat_state(self) -> int:
        """rigctl's heartbeat state. In pre-flight with the e-stop latched and the rig at rest it reports IDLE:
        the operator starting a run is the confirmation, and IDLE is the safety chain's reset request — for a
        latch left from before only: once the chain has read clear in this pre-flight, a press is a trip."""
        r = self.last_readings
        if (
            self.seq.phase is _PREFLIGHT
            and not self._estop_seen_clear
            and r is not None
            and r.safety.estop
            and self._at_rest_for_reset()
        ):
            return int(ControllerState.IDLE)
        return _HB_STATE[self.seq.phase]

    def _at_rest_for_reset(self) -> bool:
        st = self.last_state
        s = self.rig.safety
        return (
            st is not None
            and abs(st.roller_speed_mps) <= s.preflight_max_speed_mps
            and abs(st.wheel_speed_mps) <= s.preflight_max_speed_mps
        )

    def _record(
        self, r: RigReadings, st: RigState, po: PhaseOutput | None, p_cmd: float, active: bool, t_s: float
    ) -> None:
        d = r.drive
        d_speed, d_torque = d.speed_mps, d.torque_nm
        row = (
            t_s,
            _PHASE_VALUE[self.seq.phase],
            st.roller_speed_mps,
            st.wheel_speed_mps,
            st.creepage,
            st.distance_m,
            st.brake_force_n,
            p_cmd,
            st.pressure_bar,
            active,
            po.brake_demand_bar if po is not None else 0.0,
            st.wheel_accel_mps2,
            st.roller_accel_mps2,
            st.slide_velocity_mps,
            st.adhesion_force_n,
            st.brake_torque_nm,
            st.valid,
            d_speed if math.isfinite(d_speed) else 0.0,  # a non-finite reading is recorded as 0
            d_torque if math.isfinite(d_torque) else 0.0,
        )
        self.rows.append(row)
        if self.on_row is not None:
            self.on_row(self.clock.wall_ns(t_s), row)
        if self.on_state is not None:
            self.on_state(self.clock.wall_ns(t_s), dict(zip(STATE_FIELDS, row, strict=True)))

    # ------------------------------------------------------------------ one cycle
    def cycle(self, t_s: float, lateness_s: float) -> bool:
        """Run one cycle at ``t_s``; returns False when the run is over."""
        r: RigReadings | None = None
        st: RigState | None = None
        po: PhaseOutput | None = None
        try:
            r = self._read(t_s, lateness_s)
            st = self._estimate(r, t_s)
            self._supervise(r, st, t_s, lateness_s)
            # judged once: nothing between here and the interlocks changes what the drive reports
            drive_torque_on = self._drive_torque_on(r, t_s)
            po = self._sequence(r, st, t_s, drive_torque_on)
            controller_bug: Exception | None = None
            try:
                co = self._control(r, st, po, t_s)
            except Exception as exc:  # a controller bug must not take the loop down: safe state instead
                if isinstance(exc, TripError):  # a node judged inside the controller (the WSP ECU): its trip
                    trip = exc.trip
                else:
                    controller_bug = exc
                    who = self.controller.name if self.controller is not None else "safe stop"
                    trip = Trip(
                        TripKind.SOFTWARE, "antiskid", f"anti-skid controller {who!r} failed: {exc!r}"
                    )
                self._trip(t_s, trip)
                co = ControlOutput(
                    self.safe.command(r, st, t_s).demand, estop_request=self.safe.escalated is not None
                )
            cmd = self._interlock(co, drive_torque_on, t_s)
            p_cmd = self._write(cmd, co.estop_request, t_s)
            self._record(r, st, po, p_cmd, co.active, t_s)
            if controller_bug is not None:  # formatted once the safe command is on the bus
                self._traceback(t_s, controller_bug)
        except Exception as exc:  # the catch-all: whatever broke, the safe command leaves in this cycle
            self._trip(t_s, Trip(TripKind.SOFTWARE, "loop", f"control cycle failed: {exc!r}"))
            self._write_safe_fallback(r, st, t_s)
            self._traceback(t_s, exc)
        self.cycle_index += 1
        return not self._finished(t_s)

    def _traceback(self, t_s: float, exc: BaseException) -> None:
        """A software fault's traceback into the log (after the safe command is out): the trip names the
        exception, the engineer who fixes it needs the line. Once per exception type and place, not per cycle."""
        where = traceback.extract_tb(exc.__traceback__)[-1:]
        key = (type(exc).__name__, *(f"{f.filename}:{f.lineno}" for f in where))
        if key in self._tracebacks:
            return
        self._tracebacks.add(key)
        text = "".join(traceback.format_exception(exc)).rstrip()
        self._event(t_s, "error", f"software fault traceback:\n{text}")

    def _write_safe_fallback(self, r: RigReadings | None, st: RigState | None, t_s: float) -> None:
        """After an exception in the cycle: the safe-state owner's command if it can still give one, else
        torque off, brake vented and the e-stop requested (the chain's exhaust and drive stop take over)."""
        demand = Demand(0.0, False, 0.0, True)
        estop = True
        if r is not None and st is not None:
            try:
                sc = self.safe.command(r, st, t_s)
                demand, estop = sc.demand, sc.estop_request
            except Exception:  # the owner itself failed: the hardware e-stop is the last resort
                self.safe.escalate("safe-state decision failed")
        else:
            self.safe.escalate("no readings in a failed cycle")
        try:
            cmd = apply_interlocks(
                demand, drive_reports_torque=True, safe_state=True, counters=self.interlocks
            )
            self._write(cmd, estop, t_s)
        except Exception as exc:
            self._event(t_s, "fatal", f"safe command could not be written: {exc!r}")

    # ------------------------------------------------------------------ pre-flight
    def _preflight(self, r: RigReadings, st: RigState, t_s: float) -> bool:
        """All nodes there, inputs plausible, valve vented, rig still; then tare the force beam at zero pressure."""
        s = self.rig.safety
        problems = [
            f"{name} {'stale' if rd.stale else 'invalid'}"
            for name, rd in r.devices()
            if rd.stale or not rd.valid
        ]
        dead = sorted(n for n, ok in r.safety.heartbeats.items() if not ok)
        if dead:
            problems.append(f"no heartbeat from {', '.join(dead)}")
        if not problems:
            if abs(st.roller_speed_mps) > s.preflight_max_speed_mps:
                problems.append("roller not at standstill")
            if abs(st.wheel_speed_mps) > s.preflight_max_speed_mps:
                problems.append("wheel not at standstill")
            if r.valve.pressure_bar > s.preflight_max_pressure_bar:
                problems.append(f"valve not vented ({r.valve.pressure_bar:.2f} bar)")
            if r.drive.fault or r.valve.fault:
                problems.append("drive or valve reports a fault")
            if r.safety.estop:
                problems.append("e-stop latched")
        if problems:
            if self._tare_since is not None:
                self.hw.force.end_tare()
            self._tare_since = None
            self.preflight_problem = "; ".join(problems)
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
            self.wd.set_force_noise(
                self.hw.force.tare_diff_rms_counts, self.hw.force.calibration.span_n_per_count
            )
            self._tared = True
            self._event(
                t_s, "info", f"pre-flight ok; force beam tared at {tare if tare is not None else 0.0:.1f} N"
            )
            self.preflight_problem = ""
            return True
        return False

    def columns(self) -> dict[str, list[Any]]:
        """The per-cycle records as columns (for the summary metrics)."""
        return self.rows.columns()

    def _drive_torque_on(self, r: RigReadings, t_s: float) -> bool:
        """Does the drive (still) drive? Its own status when fresh; when its status is missing, assume it does
        until torque off has been commanded for 20 ms (its command watchdog drops torque by then)."""
        d = r.drive
        if not d.stale and d.frames > 0:
            return d.enabled and not d.torque_off
        return self._torque_off_since is None or t_s - self._torque_off_since < 0.02

    def _finished(self, t_s: float) -> bool:
        phase = self.seq.phase  # Sequencer.finished is ``phase is DONE`` (a property: a call every cycle)
        return phase is _DONE or (phase is _SAFE and self.safe.finished(t_s))

    def safe_report(self) -> dict[str, Any]:
        s = self.safe
        if s.trip is None:
            return {}
        return {
            "trip": s.trip.as_dict(),
            "mode": s.mode,
            "estop_requested": s.escalated,
            "rest_confirmed": s.rest_confirmed,
            "distrusted": sorted(s.distrusted),
            "later_trips": [t.as_dict() for t in s.later_trips],
        }

    # ------------------------------------------------------------------ lifecycle
    def deactivate(self) -> None:
        """The last command before rigctl stops sending: torque off; vented only where rest was confirmed (a
        normal end, or the safe state's two-source check); otherwise the e-stop stays requested so that the
        chain's exhaust valve and its drive stop hold the rig safe without rigctl. Never raises: the bus may be
        gone, which may be why the run ends."""
        done = self.seq.phase is _DONE
        at_rest = done or self.safe.rest_confirmed
        state = ControllerState.DONE if done else ControllerState.SAFE
        with contextlib.suppress(Exception):
            self.hw.write(
                RigCommand(pressure_cmd_bar=0.0, controller_state=int(state), estop_request=not at_rest),
                self.clock.now_s(),
            )

    # ------------------------------------------------------------------ the loop
    def run(self, *, max_cycles: int | None = None) -> LoopResult:
        """Activate: run cycles at the loop rate until the manoeuvre is done or the safe state lets go."""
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
        return LoopResult(
            phase=self.seq.phase,
            cause=self.cause,
            trip=self.trip,
            trip_t_s=self.trip_t_s,
            trip_cycle=self.trip_cycle,
            brake_start_s=self.seq.brake_start_s,
            stop_s=self.seq.stop_s,
            columns=self.columns(),
            stats=sched.stats.summary(),
            interlocks=self.interlocks,
            events=self.events,
            safe=self.safe_report(),
        )


def _drive_torque_max_nm(hw: RigHardware) -> float:
    """The drive's largest torque as the DBC's DRIVE_STATUS.Torque range says it (300 N·m if it says none)."""
    try:
        sig = hw.db.get_message_by_name("DRIVE_STATUS").get_signal_by_name("Torque")
        lims = [abs(float(x)) for x in (sig.minimum, sig.maximum) if x is not None]
    except (KeyError, AttributeError):
        lims = []
    return max(lims) if lims else 300.0


def _device_source(trip: Trip) -> Trip:
    """Heartbeat trips name the node by its DBC name; the safe state thinks in devices."""
    dev = _DEVICE_OF_NODE.get(trip.source)
    return trip if dev is None else Trip(trip.kind, dev, trip.detail, trip.also)
