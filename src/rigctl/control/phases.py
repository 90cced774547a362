"""The manoeuvre's phases as a small state machine: what to demand of the rig in each, and when to move on.

preflight → spinup → settle → coast → brake → release → done, and from anywhere → safe.
It decides only from plain values (speeds, drive status, pre-flight verdict), so it is tested without a bus.
The brake's start is the first cycle of ``brake``: every summary metric counts from there.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import StrEnum
from typing import Final

from rigctl.base.trips import Trip, TripKind
from rigctl.can.limits import VENTED_BAR
from rigctl.control.interlocks import Demand, is_plus_zero
from rigctl.control.manoeuvre import Manoeuvre

V0_START_BAND = 0.001
"""Relative band around V0 the roller must hold for ``settle_s`` before the drive lets go (and still be in
when the brake is applied, twice it): the brake must start at V0 within ±0.2 %. The manoeuvre's
``spinup.tolerance`` (1 %) only says when spin-up has arrived; a drive that overshoots by 1–1.5 % and is let
go there costs ~3 % of stop distance. The roller has no losses to speak of, so it coasts at the speed the
drive let go at."""

MEAN_SPEED_WINDOW_S = 0.05
"""The band is judged on the roller's mean speed over this window (Δdistance/Δt of the encoder's count and
its node's latch time: exact to one count, 0.03 % of V0 at the lowest V0), not on one reading: at low V0 a
reading's quantisation step (0.23 % at 5 km/h, its window is 4 ms) is wider than the ±0.1 % band, so single
readings never hold it. Cycle or arrival times would not do: one 2 ms frame period in 50 ms is 4 %."""


class Phase(StrEnum):
    PREFLIGHT = "preflight"
    SPINUP = "spinup"
    SETTLE = "settle"
    COAST = "coast"
    BRAKE = "brake"
    RELEASE = "release"
    DONE = "done"
    SAFE = "safe"


# Phase's members as module constants, for the per-cycle tests (here and in ``control/loop.py``): an Enum
# class's attribute look-up goes through EnumType's ``__getattr__`` hook (CPython 3.11: ~5x a module
# global's, ~0.2 µs here), and a cycle tests the phase ~25 times.
_PREFLIGHT: Final = Phase.PREFLIGHT
_SPINUP: Final = Phase.SPINUP
_SETTLE: Final = Phase.SETTLE
_COAST: Final = Phase.COAST
_BRAKE: Final = Phase.BRAKE
_RELEASE: Final = Phase.RELEASE
_DONE: Final = Phase.DONE
_SAFE: Final = Phase.SAFE


@dataclass(slots=True)
class PhaseInputs:
    t_s: float
    roller_speed_mps: float
    drive_torque_on: bool
    """The drive reports it is producing torque (enabled and not in torque-off)."""
    preflight_ok: bool
    """Every pre-flight check holds this cycle (nodes, plausibility, valve vented, tare done)."""
    pressure_bar: float
    preflight_problem: str = ""
    """What pre-flight still waits for (nodes missing, stale, not at rest …): the pre-flight trip names it."""
    roller_distance_m: float = math.nan
    """The roller encoder's surface distance (``EncoderReading.distance_m``); NaN when not trusted: then the
    band is judged on ``roller_speed_mps``."""
    roller_node_t_s: float = math.nan
    """… and the node's latch time of it (``EncoderReading.node_t_s``)."""


@dataclass(slots=True)
class PhaseOutput:
    demand: Demand
    brake_demand_bar: float
    """The pressure the manoeuvre's law demands now (before anti-skid); 0 outside the brake phase."""
    transition: str | None
    """Text of a phase change that happened this cycle (for /events), else None."""


class Sequencer:
    """Phase logic of one manoeuvre; ``trip`` moves it to ``safe`` and it never leaves."""

    def __init__(
        self,
        manoeuvre: Manoeuvre,
        *,
        v0_mps: float,
        stop_speed_mps: float,
        stop_hold_s: float,
        preflight_timeout_s: float,
        release_vented_bar: float = VENTED_BAR,
        release_timeout_s: float = 5.0,
    ) -> None:
        self.m = manoeuvre
        # what a cycle reads of the (frozen) manoeuvre, as plain attributes: a pydantic model's attribute
        # look-up is ~5x a plain object's (its __getattr__ hook), and a cycle read ~5 of them
        sp, br = manoeuvre.spinup, manoeuvre.brake
        self._tolerance, self._spinup_timeout_s = sp.tolerance, sp.timeout_s
        self._settle_s, self._coast_s = sp.settle_s, sp.coast_s
        self._ramp_s, self._brake_bar, self._hold_s = br.ramp_s, br.pressure_bar, br.hold_after_stop_s
        self._max_brake_s = manoeuvre.max_brake_s
        self.v0_mps = v0_mps
        self.stop_speed_mps = stop_speed_mps
        self.stop_hold_s = stop_hold_s
        self.preflight_timeout_s = preflight_timeout_s
        self.release_vented_bar = release_vented_bar
        self.release_timeout_s = release_timeout_s
        self.phase = _PREFLIGHT
        self.t_phase_s: float | None = None
        self.brake_start_s: float | None = None
        self.stop_s: float | None = None
        self._band_since_s: float | None = None
        self._slow_since_s: float | None = None
        self._distance: deque[tuple[float, float]] = deque()
        self.fault: Trip | None = None
        """Set when the sequence itself fails (pre-flight, spin-up timeout, brake too long)."""
        self._idle_demands: dict[Phase, Demand] = {}
        """Each phase's demand without brake pressure, built at its first cycle (``_demand``)."""
        self._brake_demand = Demand(0.0, False, 0.0, True)
        """The demand with brake pressure, refilled by ``_demand`` every braking cycle (see there)."""
        self._out = PhaseOutput(self._brake_demand, 0.0, None)
        """What :meth:`step` returns, refilled every cycle: valid until the next ``step``."""

    # -- helpers ---------------------------------------------------------------------------------------
    def _enter(self, phase: Phase, t_s: float) -> str:
        old = self.phase
        self.phase = phase
        self.t_phase_s = t_s
        return f"phase {old.value} -> {phase.value}"

    def trip(self, t_s: float) -> str | None:
        if self.phase is _SAFE:
            return None
        return self._enter(_SAFE, t_s)

    def brake_law_bar(self, t_s: float) -> float:
        """The manoeuvre's pressure law: linear ramp to pressure_bar over ramp_s from brake application."""
        if self.brake_start_s is None:
            return 0.0
        tau = t_s - self.brake_start_s
        ramp = self._ramp_s
        if ramp <= 0:
            frac = 1.0
        else:  # min(1.0, max(0.0, tau / ramp)), written out (every braking cycle): the same float
            x = tau / ramp
            x = x if x > 0.0 else 0.0
            frac = x if x < 1.0 else 1.0
        return self._brake_bar * frac

    def _mean_speed_mps(self, inp: PhaseInputs) -> float:
        """The roller's mean speed over the last :data:`MEAN_SPEED_WINDOW_S` (``roller_speed_mps`` until the
        window is full, or when the distance is not known)."""
        hist = self._distance
        d, t = inp.roller_distance_m, inp.roller_node_t_s
        if not (math.isfinite(d) and math.isfinite(t)):
            hist.clear()
            return inp.roller_speed_mps
        if not hist or t > hist[-1][0]:  # one sample per frame (a cycle without a new frame repeats it)
            hist.append((t, d))
        while len(hist) > 2 and t - hist[1][0] >= MEAN_SPEED_WINDOW_S:
            hist.popleft()
        t0, d0 = hist[0]
        span = t - t0
        return (d - d0) / span if span >= 0.8 * MEAN_SPEED_WINDOW_S else inp.roller_speed_mps

    # -- one cycle -------------------------------------------------------------------------------------
    def step(self, inp: PhaseInputs) -> PhaseOutput:
        """One cycle of the phase logic. The :class:`PhaseOutput` (and a braking demand in it) is the
        sequencer's own, refilled at every call: read it before the next ``step``."""
        t = inp.t_s
        if self.t_phase_s is None:
            self.t_phase_s = t
        transition: str | None = None
        elapsed = t - self.t_phase_s
        v = inp.roller_speed_mps

        if self.phase is _PREFLIGHT:
            if inp.preflight_ok:
                transition = self._enter(_SPINUP, t)
            elif elapsed > self.preflight_timeout_s:
                why = f": {inp.preflight_problem}" if inp.preflight_problem else ""
                self.fault = Trip(TripKind.TIMEOUT, "preflight", f"pre-flight checks did not pass{why}")
        elif self.phase is _SPINUP:
            if abs(v - self.v0_mps) <= self._tolerance * self.v0_mps:
                self._band_since_s = t
                transition = self._enter(_SETTLE, t)
            elif elapsed > self._spinup_timeout_s:
                self.fault = Trip(
                    TripKind.TIMEOUT,
                    "spinup",
                    f"spin-up did not reach {self.v0_mps:.2f} m/s in {self._spinup_timeout_s:g} s",
                )
        elif self.phase is _SETTLE:
            band = min(2.0 * self._tolerance, V0_START_BAND)
            in_band = abs(self._mean_speed_mps(inp) - self.v0_mps) <= band * self.v0_mps
            if not in_band:
                self._band_since_s = None
            elif self._band_since_s is None:
                self._band_since_s = t
            if self._band_since_s is not None and t - self._band_since_s >= self._settle_s:
                transition = self._enter(_COAST, t)
            elif elapsed > self._spinup_timeout_s:
                self.fault = Trip(TripKind.TIMEOUT, "settle", "speed did not settle")
        elif self.phase is _COAST:
            v_mean = self._mean_speed_mps(inp)
            if not inp.drive_torque_on and elapsed >= self._coast_s:
                if abs(v_mean - self.v0_mps) <= 2.0 * V0_START_BAND * self.v0_mps:
                    self.brake_start_s = t
                    transition = self._enter(_BRAKE, t)
                else:  # drifted off V0 while coasting: the drive takes it back first
                    self._band_since_s = None
                    transition = self._enter(_SETTLE, t)
            elif elapsed > 5.0 + self._coast_s:
                self.fault = Trip(TripKind.TIMEOUT, "coast", "drive did not confirm torque off")
        elif self.phase is _BRAKE:
            if v < self.stop_speed_mps:
                if self._slow_since_s is None:
                    self._slow_since_s = t
                if t - self._slow_since_s >= self.stop_hold_s:
                    self.stop_s = self._slow_since_s
                    transition = self._enter(_RELEASE, t)
            else:
                self._slow_since_s = None
            if self.phase is _BRAKE and elapsed > self._max_brake_s:
                self.fault = Trip(
                    TripKind.TIMEOUT, "brake", f"no stop within max_brake_s = {self._max_brake_s:g} s"
                )
        elif self.phase is _RELEASE:
            if elapsed >= self._hold_s and inp.pressure_bar < self.release_vented_bar:
                transition = self._enter(_DONE, t)
            elif elapsed > self._hold_s + self.release_timeout_s:
                self.fault = Trip(
                    TripKind.VALVE,
                    "valve",
                    f"release: pressure {inp.pressure_bar:.2f} bar still above {self.release_vented_bar:g} bar "
                    f"{self.release_timeout_s:g} s after vent",
                )

        brake_bar = self._brake_demand_bar(t)
        # refilled, not built (~2k instructions a build, every cycle): the loop reads it within the cycle
        out = self._out
        out.demand = self._demand(brake_bar)
        out.brake_demand_bar = brake_bar
        out.transition = transition
        return out

    def _brake_demand_bar(self, t_s: float) -> float:
        if self.phase is _BRAKE:
            return self.brake_law_bar(t_s)
        if self.phase is _RELEASE and self.t_phase_s is not None:
            if t_s - self.t_phase_s < self._hold_s:
                return self._brake_bar
        return 0.0

    def _demand(self, brake_bar: float) -> Demand:
        """This phase's demand, with the brake pressure ``_brake_demand_bar`` gave for this cycle."""
        phase = self.phase
        if is_plus_zero(brake_bar):
            # no brake (every cycle but the brake phase's): the phase's one demand, built once (a Demand is
            # never changed once built, and building one every cycle is ~2.5k instructions)
            d = self._idle_demands.get(phase)
            if d is None:
                d = self._idle_demands[phase] = self._new_demand(phase, 0.0)
            return d
        # with brake pressure (every braking cycle): the sequencer's one such demand, refilled with every field
        # as ``_new_demand`` sets them (the loop reads it within the cycle and keeps it no longer)
        d = self._brake_demand
        driving = phase is _SPINUP or phase is _SETTLE
        d.pressure_bar = brake_bar
        d.drive_enable = driving
        d.drive_speed_setpoint_mps = self.v0_mps if driving else 0.0
        d.drive_torque_off = not driving
        return d

    def _new_demand(self, phase: Phase, brake_bar: float) -> Demand:
        driving = phase is _SPINUP or phase is _SETTLE
        return Demand(brake_bar, driving, self.v0_mps if driving else 0.0, not driving)

    @property
    def finished(self) -> bool:
        return self.phase is _DONE
