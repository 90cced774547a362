"""The one owner of the safe state: what is commanded after a trip, from which signals, until when.

The safe state is not a constant. What is safe depends on what still works, so every cycle it looks at which
signals it may still trust and picks the strongest safe action they allow (the table is docs/safety.md,
"Safe stop by failure class"):

==============================  ===========================================================================
still valid                      command
==============================  ===========================================================================
drive (fresh, no fault)          drive decelerates the roller to rest (speed set-point 0 on its own ramp);
                                 brake vented, so the wheel is driven by the roller and cannot lock
no drive; wheel + roller speed   torque off; protected brake: ``fail_safe_pressure_bar`` with slide
                                 protection (vent while the wheel slides, re-apply once it rolls)
no drive; a speed missing        torque off; pulsed brake (short applications at low pressure, vented in
                                 between): no application lasts long enough to hold a lock
==============================  ===========================================================================

Escalation to the hardware e-stop (whose own exhaust valve dumps the caliper, and whose drive stop is
category 1: decelerate, then remove torque) when the valve does not follow (the trip itself, or pressure
with vent commanded), when the wheel stays locked with the brake vented, or when the stop does not
progress. Rest is confirmed by two independent speed sources (roller encoder, the drive's own speed, the
wheel encoder while the brake is vented), then once more with everything vented; only then does rigctl let
go. Without two sources it never claims rest: it holds, escalated, until ``max_s``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from rigctl.antiskid.common import ValveShaper
from rigctl.base.state import RigState
from rigctl.base.trips import Trip, TripKind
from rigctl.control.interlocks import Demand
from rigctl.drivers.hardware import RigReadings

SPEED_SOURCES = ("roller_encoder", "drive", "wheel_encoder")
"""Independent measurements of the roller's motion (the wheel only while the brake is vented)."""


def _valve_does_not_follow(trip: Trip) -> bool:
    return trip.kind is TripKind.VALVE or (trip.kind is TripKind.DEVICE_FAULT and trip.source == "valve")


@dataclass(frozen=True, slots=True)
class SafeStopParams:
    stop_speed_mps: float
    vented_bar: float
    fail_safe_pressure_bar: float = 3.0
    fail_safe_brake: str = "apply"
    stop_hold_s: float = 0.2
    vent_confirm_s: float = 0.3
    """Last check before letting go: everything vented, and the sources must stay at rest this long."""
    slide_on: float = 0.10
    """Protected brake: creepage above which the brake is vented …"""
    slide_off: float = 0.03
    """… and below which it is applied again."""
    slide_backoff: float = 0.7
    """Protected brake: after every slide the next application is this fraction of the last (not below
    ``min_apply_bar``), so that the brake settles at what the adhesion holds: at μ0 0.07 the wheel locks
    during the valve's reaction time at 3 bar (at low speed, where the wheel stops within ms), not at
    1.5 bar."""
    min_apply_bar: float = 1.0
    """The valve's lowest regulated pressure."""
    pulsed_below_min: bool = True
    """Protected brake: once the back-off has reached ``min_apply_bar`` and the wheel slides again, the next
    applications go on backing off below it, as a mean pressure made by pulse-density modulation between
    vent and ``min_apply_bar`` (:class:`~rigctl.antiskid.common.ValveShaper`). At μ0 0.02 the rail carries
    less than 1 bar: every 1 bar application slid the wheel (every ~0.5 s through the whole stop) and, below
    ~0.26 m/s where the wheel stops within the valve's reaction time, locked it for 40–60 ms each. False =
    as before (never below ``min_apply_bar``)."""
    min_mean_bar: float = 0.25
    """… the back-off's lowest mean pressure there (the stop must still progress: the slide protection vents
    whatever the mean if even this slides)."""
    climb_after_s: float = 0.5
    """… and there, once the wheel has rolled this long since the last slide, the mean climbs again …"""
    climb_bar_per_s: float = 0.1
    """… at this rate, up to ``slide_backoff`` × ``min_apply_bar`` (the first pulsed level): what the rail
    carries grows as the stop slows (at 100 km/h, 20 t, μ0 0.02 the back-off reached 0.25 bar at speed and,
    kept there, made the stop 17 % longer than the 1 bar slides had). While the roller turns above
    ``climb_min_speed_mps`` (and ``climb_high_bar_per_s`` is on) it climbs on to ``min_apply_bar`` and from
    there above it: the rail behind a patch below what 1 bar carries is braked as the rail it is."""
    climb_high_bar_per_s: float = 0.25
    """Protected brake at or above the valve's minimum: once the wheel has rolled ``climb_after_s`` since the
    last slide, the application climbs back at this rate, up to ``fail_safe_pressure_bar``, while the roller
    turns above ``climb_min_speed_mps`` (a slide there is seen and vented long before the wheel could stop).
    The back-off only ever went down: after a low-adhesion patch of 15 m (μ0 0.038 on 0.355, 150 km/h, 22.5 t,
    the drive's reading spiking 2.3 s into the brake) the brake stayed at the 1.03 bar it had backed off to on
    the patch for the whole stop on the dry rail after it: 43.3 s, 18.5 s without the patch; now 22.4 s. On
    rail that stays low the climb finds the slide again: at 0.5 bar/s the drive's drop-out in coast at
    150 km/h, 22.5 t, μ0 0.07 took 37.0 s instead of 33.2 s, at this rate 35.4 s. 0 = as before (never above
    the minimum again)."""
    climb_min_speed_mps: float = 3.0
    """… and below this roller speed the level holds (where a slide locks the wheel within the valve's reaction
    time the brake must not look for more than the rail has shown it carries)."""
    valve_tau_s: float = 0.05
    """The valve's time constant (the pulse shaper's model of the caliper): the loop passes the rig config's
    ``plant.valve.time_constant_s``, as it does to the anti-skid's and the watchdog's valve models."""
    slide_floor_mps: float = 0.3
    """Protected brake: the slide is judged as ``slide / max(v_roller, this)``. The estimator reports creepage
    0 below its speed floor (the ratio means nothing there), but a wheel that stops while the roller still
    turns at 0.28 m/s is a slide all the same: at μ0 0.02 the minimum 1 bar locked the wheel for the last
    0.7 s of a safe stop, unseen. The loop passes the estimator's floor, so both agree where creepage ends."""
    pulse_bar: float = 1.5
    pulse_on_s: float = 0.12
    pulse_off_s: float = 0.20
    pulsed_escalates: bool = True
    """The pulsed brake with one trusted speed source (no drive, and the wheel's or the roller's speed gone:
    always so unless an escalation passed over a working drive) requests the e-stop at once — rest cannot be
    confirmed there, so it would be requested at rest anyway, and its drive stop is faster than any brake on
    low rail (``sensor_dropout:wheel_encoder + counter_reset:drive @coast mu0.027 120km/h 12t``: 92.6 s with
    the pulses backed off to what the rail carries). False = escalate only at rest, as before."""
    pulse_backoff: bool = True
    """Pulsed brake with the slide observer: every pulse the observer ends on a slide backs the next pulses'
    level off as the protected brake's application (× ``slide_backoff``; below the valve's minimum a mean of
    1-bar pulses, not below ``min_mean_bar``), climbing back only where the observer can see a slide. Below
    ~0.5 m/s the observer's noise floor is above any slide it could end a pulse on before the wheel stops, and
    at μ0 0.027 every 1.5 bar pulse there locked the wheel for 30–60 ms (0.306 s in
    ``sensor_dropout:wheel_encoder + counter_reset:drive @spinup mu0.027 120km/h 12t``). False = plain
    ``pulse_bar`` pulses, as before."""
    roller_mass_kg: float = 0.0
    """Pulsed brake's slide observer: the roller side's inertia at the roller's surface (J / r²), …"""
    wheel_mass_kg: float = 0.0
    """… the wheelset's at the wheel's (I / r²; both 0 = no observer, plain pulses) …"""
    brake_lever: float = 0.0
    """… the force beam's brake force × this = the braking force at the wheel's rim (braking / wheel radius) …"""
    rim_force_per_bar_n: float = 0.0
    """… or, without a trusted force beam, the valve's pressure × this (the caliper law at the rim)."""
    observer_window: int = 16
    """The observer runs on moving averages of this many readings of the roller speed and the force: one
    roller reading's noise (~2–3 mm/s) × (M + m_w) / m_w (27–50 on this rig) is ~0.1 m/s of slide."""
    observer_floor_mps: float = 0.15
    """Slides the observer can tell from its noise: below this it neither ends a pulse nor holds one back (at
    low speed the pulses are the plain ones)."""
    lock_ratio: float = 0.2
    """Wheel speed below this fraction of the roller's (roller above 1 m/s) = the wheel is locked."""
    lock_limit_s: float = 0.25
    """Locked this long while the brake is vented → the valve is not venting: e-stop."""
    vented_slide_ratio: float = 0.8
    vented_slide_limit_s: float = 0.02
    """Where no valve reading says the brake is vented (valve distrusted: stale, frozen, blamed), a wheel below
    ``vented_slide_ratio`` × the roller (roller above 1 m/s) for this long, its slide beginning after vent had
    been commanded for ``vent_timeout_s``, is held by the brake → e-stop. A slide the safe state's own brake
    made has its vent begin with it and keeps ``lock_limit_s``. A valve stuck at 6 bar after its drop-out,
    the drive stopping the roller: 1.19 s locked, 0.114 s with a lock test of 0.03 s here."""
    vented_force_s: float = 0.005
    """Where no valve reading vouches for the vent, a force beam reading above ``vented_bar``'s force this long
    with vent commanded for ``vent_timeout_s`` → e-stop (a valve stuck at 6 bar 25 ms into the safe stop of its
    own drop-out, 200 km/h, μ0 0.05: 2.57 s locked — the wheel's slide showed only after it had slowed by
    half, and on high slip speed the rail could not spin it back up)."""
    vent_timeout_s: float = 0.25
    """Measured pressure above ``vented_bar`` this long after vent was commanded → e-stop."""
    exhaust_vent_s: float = 0.25
    """The rest check counts the brake as vented once the e-stop chain (fresh, valid, trusted) has reported its
    exhaust open this long (12 × the exhaust's 20 ms: 8 bar → 0), whatever the valve's reading says: the exhaust
    dumps the caliper independently of the proportional valve. A valve trip (its reading against its physics)
    leaves that reading trusted and the watchdog passes over the valve's later checks, so a reading frozen at
    6.8 bar while the caliper vented kept the rest check waiting for a vent it could not see: 180 s at rest
    (``frozen_value:valve @release``), and at 150 km/h, 22.5 t, μ0 0.03, where the release comes 76 s into the
    run, past the campaign's 240 s cap (hung). The wheel's encoder still counts as a speed source only where
    the valve (or the vent command, the valve distrusted) says vented."""
    progress_window_s: float = 1.5
    progress_min_mps: float = 0.1
    """The stop must lose this much speed per window (while above stop speed), else escalate."""
    single_source_wait_s: float = 2.0
    """With one trusted source only, rest is never "confirmed": after escalating, rigctl waits this long
    more at rest (vented, e-stop requested) before it lets go."""
    max_s: float = 180.0
    """Hard limit of the safe state (then rigctl lets go and reports rest not confirmed) — unless a trusted
    source still reads the rig moving: rigctl never lets go of a moving rig, it holds, escalated."""
    stop_reserve_s: float = 30.0
    """A safe stop not at rest this long before ``max_s`` escalates to the e-stop, whose drive stop (SS1, the
    drive's own ramp) ends it within the reserve (48 m/s, the rig's full scale, in 16 s at 3 m/s²). The
    protected brake on rail that carries less than the valve's 1 bar progresses, but slowly: from 200 km/h at
    μ0 0.02 it had 6.3 m/s left when the 180 s ran out, and rigctl let go of the turning roller."""


@dataclass(slots=True)
class SafeCommand:
    demand: Demand
    estop_request: bool
    mode: str


@dataclass
class SafeStop:
    """Decides the safe command every cycle after a trip and whether rest is confirmed."""

    p: SafeStopParams
    trip: Trip | None = None
    trip_t_s: float | None = None
    trip_cycle: int | None = None
    distrusted: set[str] = field(default_factory=set)
    blamed: set[str] = field(default_factory=set)
    """The part of ``distrusted`` blamed on its own evidence (or the safe state's own judgement); the rest is
    only in doubt (``doubted``: another source's trip's ``also``, two measurements that contradict each
    other). Neither's numbers are the safe stop's, but a doubted source's own checks keep running: a force
    beam blamed for a jump that a valve stuck high caused must not hide the valve's own trip, which is what
    escalates to the exhaust."""
    later_trips: list[Trip] = field(default_factory=list)
    escalated: str | None = None
    """Why the hardware e-stop was requested (None: not requested)."""
    rest_confirmed: bool = False
    single_source_rest: bool = False
    mode: str = ""
    last_pressure_cmd_bar: float = 0.0
    _rest_since: float | None = None
    _vent_since: float | None = None
    _vent_cmd_since: float | None = None
    _locked_since: float | None = None
    _slid_since: float | None = None
    _beam_on_since: float | None = None
    _exhaust_since: float | None = None
    _entered: bool = False
    _sliding: bool = False
    _apply_bar: float | None = None
    _shaper: ValveShaper | None = None
    _shaper_t: float | None = None
    _rolling_since: float | None = None
    _progress_t: float | None = None
    _progress_v: float = math.inf
    _pulse_t0: float | None = None
    _pulse_on_until: float = -math.inf
    _pulse_off_until: float = -math.inf
    _pulse_level: float | None = None
    """The watched pulses' level (bar): ``pulse_bar``, backed off after every slide the observer sees."""
    _pulse_slid_t: float | None = None
    _pulse_slid: bool = False
    """The current pulse has slid (and backed the level off) already."""
    _pulse_shaper: ValveShaper | None = None
    _pulse_shaper_t: float | None = None
    _obs_v0: float = math.nan
    _obs_impulse: float = 0.0
    _obs_t: float | None = None
    _obs_win: deque[tuple[float, float]] = field(default_factory=deque)
    _obs_sum_v: float = 0.0
    _obs_sum_f: float = 0.0
    slide_est_mps: float = math.nan
    """The pulsed brake's estimate of the wheel's slide (roller minus wheel surface speed), from the roller's
    speed and the brake force alone (NaN: not observed)."""
    _done: bool = False
    _moving: bool = False
    """The last cycle's verdict: a trusted source read the rig above the stop speed."""

    @property
    def active(self) -> bool:
        return self.trip is not None

    def enter(self, trip: Trip, t_s: float, cycle: int) -> bool:
        """Record ``trip``; True if it is the first (the one that put the rig in the safe state)."""
        self._distrust(trip)
        if self.trip is not None:
            # one entry per (kind, source): a check that keeps failing (its text counting up) is one finding
            key = (trip.kind, trip.source, trip.also)
            if key != (self.trip.kind, self.trip.source, self.trip.also) and all(
                key != (t.kind, t.source, t.also) for t in self.later_trips
            ):
                self.later_trips.append(trip)
            if _valve_does_not_follow(trip):  # a second fault: the valve stuck while the safe state stops
                self.escalate("valve does not follow its command")
            return False
        self.trip, self.trip_t_s, self.trip_cycle = trip, t_s, cycle
        if _valve_does_not_follow(trip):
            self.escalate("valve does not follow its command")
        if trip.kind is TripKind.MASQUERADE:
            # someone else commands the rig's actuators: only the hardware chain still answers to rigctl alone
            self.escalate("another sender on rigctl's own command IDs")
        return True

    def _distrust(self, trip: Trip) -> None:
        if trip.kind in (
            TripKind.STALE,
            TripKind.HEARTBEAT,
            TripKind.INVALID,
            TripKind.IMPLAUSIBLE,
            TripKind.COUNTER,
            TripKind.DEVICE_FAULT,
            TripKind.MASQUERADE,
        ):
            self.distrusted.add(trip.source)
            self.blamed.add(trip.source)
        self.distrusted.update(trip.also)

    @property
    def doubted(self) -> set[str]:
        """Sources distrusted only because another source's trip put them in doubt (see ``blamed``)."""
        return self.distrusted - self.blamed

    def escalate(self, why: str) -> None:
        if self.escalated is None:
            self.escalated = why

    # ------------------------------------------------------------------ what may still be trusted
    def _ok(self, name: str, stale: bool, valid: bool) -> bool:
        return name not in self.distrusted and not stale and valid

    def speeds(self, r: RigReadings, vented: bool) -> dict[str, float]:
        """Speed of the roller by every source still trusted (m/s, surface speed)."""
        out: dict[str, float] = {}
        if self._ok("roller_encoder", r.roller.stale, r.roller.valid) and math.isfinite(r.roller.speed_mps):
            out["roller_encoder"] = abs(r.roller.speed_mps)
        d = r.drive
        if self._ok("drive", d.stale, d.valid) and d.frames > 0 and math.isfinite(d.speed_mps):
            out["drive"] = abs(d.speed_mps)
        if (
            vented
            and self._ok("wheel_encoder", r.wheel.stale, r.wheel.valid)
            and math.isfinite(r.wheel.speed_mps)
        ):
            out["wheel_encoder"] = abs(r.wheel.speed_mps)
        return out

    def _drive_ok(self, r: RigReadings) -> bool:
        d = r.drive
        return self._ok("drive", d.stale, d.valid) and d.frames > 0 and not d.fault

    # ------------------------------------------------------------------ one cycle
    def command(self, r: RigReadings, st: RigState, t_s: float) -> SafeCommand:
        p = self.p
        valve_ok = self._ok("valve", r.valve.stale, r.valve.valid) and math.isfinite(r.valve.pressure_bar)
        pressure = r.valve.pressure_bar if valve_ok else math.nan
        f = r.force
        beam = f.force_n if not f.stale and f.valid and math.isfinite(f.force_n) else math.nan
        beam_bar = beam * p.brake_lever / p.rim_force_per_bar_n if p.rim_force_per_bar_n > 0.0 else math.nan
        # the valve's own reading, trusted or not (``pressure`` is the trusted one): see its two uses below
        reading = r.valve.pressure_bar if not r.valve.stale and r.valve.valid else math.nan
        if not self._entered:
            # the brake released before the trip (vent commanded, no pressure or force read): the vent began
            # before the safe state, which must not wait its own vent_timeout_s to see a brake that applies
            self._entered = True
            # (the valve's pressure says so, else the force beam's force: a beam that reads force against a
            # valve that reads none is what the escalation below judges, not a brake still venting)
            off = reading < p.vented_bar if math.isfinite(reading) else beam_bar < p.vented_bar
            if st.pressure_cmd_bar <= 0.0 and off:
                self._vent_cmd_since = t_s - p.vent_timeout_s
        vented_cmd_long = self._vent_cmd_since is not None and t_s - self._vent_cmd_since >= p.vent_timeout_s
        vented = (valve_ok and pressure < p.vented_bar) or (not valve_ok and vented_cmd_long)
        speeds = self.speeds(r, vented)
        sf = r.safety
        if self._ok("safety", sf.stale, sf.valid) and sf.exhaust_open:
            if self._exhaust_since is None:
                self._exhaust_since = t_s
        else:
            self._exhaust_since = None
        # the chain's exhaust dumps the caliper whatever the valve reads: enough for the rest check's vent
        exhausted = self._exhaust_since is not None and t_s - self._exhaust_since >= p.exhaust_vent_s
        v_best = max(speeds.values()) if speeds else math.nan

        # escalation checks (latched). The valve's reading counts here even where the valve is distrusted: its
        # numbers never relax the safe stop, but pressure where vent was commanded is a brake that may be on,
        # whichever of spool and sensor is wrong (a reboot's trip blames the valve; a spool stuck at 6 bar
        # after it locked the wheel 0.32 s, until the wheel's lock escalated)
        if vented_cmd_long and reading > p.vented_bar:
            self.escalate(f"pressure {reading:.2f} bar with the brake vented for {p.vent_timeout_s:g} s")
        # … and where no valve reading vouches for the vent, the force beam's (distrusted or not) likewise
        if not valve_ok and vented_cmd_long and beam_bar > p.vented_bar:
            if self._beam_on_since is None:
                self._beam_on_since = t_s
            if t_s - self._beam_on_since >= p.vented_force_s:
                self.escalate(f"brake force {beam:.0f} N with the brake vented and no valve reading")
        else:
            self._beam_on_since = None
        wheel_ok = self._ok("wheel_encoder", r.wheel.stale, r.wheel.valid) and math.isfinite(
            r.wheel.speed_mps
        )
        # the wheel as a witness of the brake: where no valve reading says the brake is vented, a wheel reading
        # counts even from a distrusted encoder (the watchdog blames the encoder of a wheel that stands while
        # the roller turns unbraked — a valve stuck after its drop-out locked the wheel 1.2 s, unseen)
        wheel_seen = wheel_ok or (
            not valve_ok and not r.wheel.stale and r.wheel.valid and math.isfinite(r.wheel.speed_mps)
        )
        v_roller = speeds.get("roller_encoder", speeds.get("drive", math.nan))
        if wheel_seen and math.isfinite(v_roller) and v_roller > 1.0 and self._vent_cmd_since is not None:
            v_wheel = abs(r.wheel.speed_mps)
            if v_wheel < p.lock_ratio * v_roller:
                if self._locked_since is None:
                    self._locked_since = t_s
                if t_s - self._locked_since >= p.lock_limit_s:
                    self.escalate("wheel locked with the brake vented")
            else:
                self._locked_since = None
            # no valve reading vouches for the vent, and a wheel that rolled vented slides: the brake holds it
            if not valve_ok and v_wheel < p.vented_slide_ratio * v_roller:
                if self._slid_since is None:
                    self._slid_since = t_s
                if (
                    self._slid_since - self._vent_cmd_since >= p.vent_timeout_s
                    and t_s - self._slid_since >= p.vented_slide_limit_s
                ):
                    self.escalate("wheel slides with the brake vented and no valve reading")
            else:
                self._slid_since = None
        else:
            self._locked_since = None
            self._slid_since = None
        if not speeds:
            self.escalate("no trusted speed measurement left")
        elif v_best > p.stop_speed_mps:
            if self._progress_t is None or v_best < self._progress_v - p.progress_min_mps:
                self._progress_t, self._progress_v = t_s, v_best
            elif t_s - self._progress_t >= p.progress_window_s:
                if self._drive_ok(r) and "drive" not in self.distrusted:
                    # the drive does not bring the roller down: stop relying on it, brake instead
                    self.distrusted.add("drive")
                    self.blamed.add("drive")
                    self._progress_t, self._progress_v = t_s, v_best
                else:
                    self.escalate("the safe stop does not progress")

        # rest: every trusted source at rest → vent everything (so the wheel becomes a source too) → two
        # independent sources must stay at rest through the vented check
        at_rest = bool(speeds) and all(v < p.stop_speed_mps for v in speeds.values())
        self._moving = bool(speeds) and not at_rest
        if self._moving and self.trip_t_s is not None and t_s - self.trip_t_s >= p.max_s - p.stop_reserve_s:
            self.escalate(f"the safe stop has not ended in {p.max_s - p.stop_reserve_s:g} s")
        if at_rest:
            if self._rest_since is None:
                self._rest_since = t_s
        else:
            self._rest_since = None
            self._vent_since = None
        if self._rest_since is not None and t_s - self._rest_since >= p.stop_hold_s:
            if self._vent_since is None:
                self._vent_since = t_s
            checked = t_s - self._vent_since
            if (vented or exhausted) and checked >= p.vent_confirm_s:
                if len(speeds) >= 2:
                    self.rest_confirmed = True
                else:
                    self.escalate("rest seen by one trusted source only")
                    self.single_source_rest = checked >= p.vent_confirm_s + p.single_source_wait_s
            return self._out(0.0, drive=False, t_s=t_s, mode="rest check")
        if self._drive_ok(r) and not self.escalated:
            return self._out(0.0, drive=True, t_s=t_s, mode="drive stop")
        if p.fail_safe_brake == "vent":
            return self._out(0.0, drive=False, t_s=t_s, mode="vent")
        if wheel_ok and "roller_encoder" in speeds and math.isfinite(st.slide_velocity_mps):
            creep = st.slide_velocity_mps / max(abs(st.roller_speed_mps), p.slide_floor_mps)
            if self._apply_bar is None:
                self._apply_bar = p.fail_safe_pressure_bar
            if self._sliding and creep < p.slide_off:
                self._sliding = False
            elif not self._sliding and creep > p.slide_on:
                self._sliding = True
                self._apply_bar = self._backed_off(self._apply_bar)
            return self._out(
                self._protected_bar(t_s, speeds["roller_encoder"]), False, t_s, "protected brake"
            )
        if p.pulsed_escalates and len(speeds) < 2:
            # one speed source left: rest will never be confirmed, so the e-stop comes at the end anyway; asked
            # for now, its exhaust vents the brake and its drive stop (SS1, 3 m/s²) brings the roller down at
            # any adhesion, where the pulses below what the rail carries took up to 90 s (the pulses go on, for
            # a chain that does not answer)
            self.escalate("pulsed brake with one speed source: the e-stop's drive stop")
        slide = self._observe_slide(r, t_s, valve_ok, pressure, vented)
        if math.isnan(slide):
            if self._pulse_t0 is None:
                self._pulse_t0 = t_s
            phase = (t_s - self._pulse_t0) % (p.pulse_on_s + p.pulse_off_s)
            return self._out(p.pulse_bar if phase < p.pulse_on_s else 0.0, False, t_s, "pulsed brake")
        # with the roller's response watched: a pulse ends early once the wheel slides, and the next waits
        # until the rail has spun the wheel back up (below what 1 bar carries that takes several off-times);
        # each slide backs the pulses' level off as the protected brake's application (below the valve's
        # minimum as a mean of 1-bar pulses), so the level the rail carries is found while the observer can
        # still see a slide, and kept where it cannot (low speed: there a level above what the rail carries
        # locks the wheel within the valve's reaction time, before any slide is seen)
        v_ref = max(speeds.get("roller_encoder", 0.0), p.slide_floor_mps)
        if self._pulse_level is None:
            self._pulse_level = p.pulse_bar
        sliding = slide > max(p.slide_on * v_ref, p.observer_floor_mps)
        if sliding and p.pulse_backoff and not self._pulse_slid:
            # once per pulse, during it or after it (the observer's average shows a slide half a window late,
            # and one that grows from a pulse's end shows after it)
            self._pulse_slid = True
            self._pulse_level = self._backed_off(self._pulse_level)
            self._pulse_slid_t = t_s
        if t_s < self._pulse_on_until:
            if sliding:
                self._pulse_on_until = t_s
                self._pulse_off_until = t_s + p.pulse_off_s
            else:
                return self._out(self._pulse_bar(t_s, v_ref), False, t_s, "pulsed brake")
        elif t_s >= self._pulse_off_until and slide < max(p.slide_off * v_ref, p.observer_floor_mps):
            self._pulse_on_until = t_s + p.pulse_on_s
            self._pulse_off_until = self._pulse_on_until + p.pulse_off_s
            self._pulse_slid = False
            return self._out(self._pulse_bar(t_s, v_ref), False, t_s, "pulsed brake")
        self._pulse_bar(t_s, v_ref, on=False)
        return self._out(0.0, False, t_s, "pulsed brake")

    def _backed_off(self, last: float) -> float:
        """The next application after a slide at ``last``: 0.7 × it, not below the valve's minimum — and once
        the minimum itself slid, below it as a mean of pulses, not below ``min_mean_bar``."""
        p = self.p
        if p.pulsed_below_min and last <= p.min_apply_bar:
            return max(p.min_mean_bar, p.slide_backoff * last)
        return max(p.min_apply_bar, p.slide_backoff * last)

    def _pulse_bar(self, t_s: float, v_ref: float, on: bool = True) -> float:
        """The watched pulses' command this cycle: their level (below the valve's minimum as pulse-density
        modulation); vent between them. The level climbs back at ``climb_bar_per_s`` (to ``pulse_bar``) once no
        pulse has slid for ``climb_after_s`` — only where the observer sees a slide of ``slide_on`` (above
        ``observer_floor_mps / slide_on``, 1.5 m/s), never where it cannot."""
        p = self.p
        dt = 0.0 if self._pulse_shaper_t is None else max(0.0, t_s - self._pulse_shaper_t)
        self._pulse_shaper_t = t_s
        level = self._pulse_level if self._pulse_level is not None else p.pulse_bar
        if (
            on
            and level < p.pulse_bar
            and p.slide_on * v_ref >= p.observer_floor_mps
            and (self._pulse_slid_t is None or t_s - self._pulse_slid_t >= p.climb_after_s)
        ):
            level = self._pulse_level = min(p.pulse_bar, level + p.climb_bar_per_s * dt)
        if level >= p.min_apply_bar:
            if self._pulse_shaper is not None:
                self._pulse_shaper.reset()
            return level if on else 0.0
        if self._pulse_shaper is None:
            self._pulse_shaper = self._new_shaper()
        return self._pulse_shaper.command(level if on else 0.0, dt)

    def _new_shaper(self) -> ValveShaper:
        """Pulses between vent and the valve's minimum whose mean is a level below it (the anti-skid's
        shaper: its mean tracks the level through the rig's valve lag), for the protected and the pulsed brake."""
        p = self.p
        return ValveShaper(
            min_bar=p.min_apply_bar,
            low_bar=p.min_apply_bar,
            tau_s=p.valve_tau_s,
            integral_band_bar=0.1,
        )

    def _protected_bar(self, t_s: float, v_roller: float) -> float:
        """The protected brake's command: vent while the wheel slides, else the application — below the
        valve's minimum as pulses between vent and that minimum whose mean is the application. Once the wheel
        has rolled ``climb_after_s``, the application climbs back: below the minimum at ``climb_bar_per_s``, to the
        minimum while the roller is fast and to 0.7 bar where it is not; at or above the minimum toward the
        fail-safe pressure at ``climb_high_bar_per_s`` while the roller is fast."""
        p = self.p
        dt = 0.0 if self._shaper_t is None else max(0.0, t_s - self._shaper_t)
        self._shaper_t = t_s
        apply_bar = self._apply_bar
        if self._sliding or apply_bar is None:
            if self._shaper is not None:
                self._shaper.reset()
            self._rolling_since = None
            return 0.0
        if self._rolling_since is None:
            self._rolling_since = t_s
        if apply_bar >= p.min_apply_bar:
            if (
                p.climb_high_bar_per_s > 0.0
                and apply_bar < p.fail_safe_pressure_bar
                and v_roller >= p.climb_min_speed_mps
                and t_s - self._rolling_since >= p.climb_after_s
            ):
                apply_bar = self._apply_bar = min(
                    p.fail_safe_pressure_bar, apply_bar + p.climb_high_bar_per_s * dt
                )
            return apply_bar
        # while the roller is fast the mean climbs on to the valve's minimum (and from there, above, toward the
        # fail-safe pressure): a patch below what 1 bar carries (μ0 0.02 for 80 m at 150 km/h, 22.5 t) left the
        # dry rail behind it braked at 0.7 bar, 63 s to rest against 23 s; slower, only to the first pulsed level
        fast = p.climb_high_bar_per_s > 0.0 and v_roller >= p.climb_min_speed_mps
        top = p.min_apply_bar if fast else p.slide_backoff * p.min_apply_bar
        if t_s - self._rolling_since >= p.climb_after_s and apply_bar < top:
            apply_bar = self._apply_bar = min(top, apply_bar + p.climb_bar_per_s * dt)
        if self._shaper is None:
            self._shaper = self._new_shaper()
        return self._shaper.command(apply_bar, dt)

    def _observe_slide(
        self, r: RigReadings, t_s: float, valve_ok: bool, pressure: float, vented: bool
    ) -> float:
        """The wheel's slide from the roller alone: wheel m_w·dv_w/dt = F_c − F_b, roller M·dv_r/dt = −F_c, so
        m_w·(v_r − v_w) = ∫F_b dt − (M + m_w)·(v_r0 − v_r) from a moment the wheel rolled (v_w = v_r0). That
        moment is taken again whenever the brake is vented and the estimate is at or below 0 (a rolling
        wheel), so errors of the force or the masses build up over one pulse only. NaN where it cannot be
        seen: no observer configured, no trusted roller speed, no trusted brake force."""
        p = self.p
        roller = r.roller
        if (
            p.wheel_mass_kg <= 0.0
            or not self._ok("roller_encoder", roller.stale, roller.valid)
            or not math.isfinite(roller.speed_mps)
        ):
            self.slide_est_mps = math.nan
            return math.nan
        f = r.force
        if self._ok("force_beam", f.stale, f.valid) and math.isfinite(f.force_n):
            rim_n = max(0.0, f.force_n) * p.brake_lever
        elif valve_ok:
            rim_n = max(0.0, pressure) * p.rim_force_per_bar_n
        else:
            self.slide_est_mps = math.nan
            return math.nan
        # both signals through the same moving average: the relation is linear, so this is the slide's own
        # moving average (half a window late), with the roller's noise cut by the window's square root
        win = self._obs_win
        win.append((roller.speed_mps, rim_n))
        self._obs_sum_v += roller.speed_mps
        self._obs_sum_f += rim_n
        if len(win) > p.observer_window:
            v_old, f_old = win.popleft()
            self._obs_sum_v -= v_old
            self._obs_sum_f -= f_old
        v_r = self._obs_sum_v / len(win)
        f_rim = self._obs_sum_f / len(win)
        if self._obs_t is None:  # the first observation: the wheel rolled when the pulses began
            self._obs_v0, self._obs_impulse = v_r, 0.0
        else:
            self._obs_impulse += f_rim * max(0.0, t_s - self._obs_t)
        self._obs_t = t_s
        deficit = self._obs_impulse - (p.roller_mass_kg + p.wheel_mass_kg) * (self._obs_v0 - v_r)
        if deficit <= 0.0 and vented:
            self._obs_v0, self._obs_impulse, deficit = v_r, 0.0, 0.0
        self.slide_est_mps = max(0.0, deficit) / p.wheel_mass_kg
        return self.slide_est_mps

    def _out(self, pressure_bar: float, drive: bool, t_s: float, mode: str) -> SafeCommand:
        if pressure_bar <= 0.0:
            if self._vent_cmd_since is None:
                self._vent_cmd_since = t_s
        else:
            self._vent_cmd_since = None
        self.mode = mode
        self.last_pressure_cmd_bar = pressure_bar
        return SafeCommand(
            Demand(
                pressure_bar=pressure_bar,
                drive_enable=drive,
                drive_speed_setpoint_mps=0.0,
                drive_torque_off=not drive,
            ),
            estop_request=self.escalated is not None,
            mode=mode,
        )

    def finished(self, t_s: float) -> bool:
        """rigctl may let go: rest confirmed, or the hard limit of the safe state is over."""
        if self.rest_confirmed or self.single_source_rest:
            return True
        if self.trip_t_s is None or t_s - self.trip_t_s < self.p.max_s:
            return False
        if self._moving:  # never let go of a rig a trusted source reads moving: hold, escalated
            self.escalate("still moving at the safe state's time limit")
            return False
        return True
