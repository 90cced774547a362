"""The whole watchdog module as it was at 3f22e63 (before issue 16's fourth pass), verbatim below this
docstring's first paragraph: the reference the faster ``rigctl.control.watchdog`` must equal call for call,
Trip text included (``test_watchdog_fast.py``). Kept outside ``src``, like ``valve_rate_reference.py``. A
change of what the watchdog detects goes into both (the force beam's single step on a fast wheel,
``FORCE_NO_STICK_MPS``, session 14); a change of how fast it runs only into ``src``.

Watchdogs: every input, the bus, the e-stop and the loop itself; the first cause found trips the safe state.

The drivers already flag each reading ``stale`` (no frame within ``stale_factor`` × its DBC cycle time) or
``invalid`` (DLC, counter, range, node status bits). On top of that this module checks what only makes sense
across signals or over time — plausibility:
  * encoder plausibility: the speed may not change faster than ``max_accel_mps2`` (a spike or a count frozen
    at speed does; a locking wheel, about 100 m/s² here, does not);
  * encoders frame by frame: the acceleration between consecutive frames beyond quantisation may not exceed
    what the rig's torques allow on that shaft (``physical_limits``);
  * force beam: a stuck-at value (identical raw ADC counts, as many frames as the tare's noise makes
    impossible for a live amplifier), reversals faster than the brake can reverse (spike, noise burst), a
    force above what the measured pressure can produce (pad μ × piston force);
  * valve pressure frame by frame against the valve's physics (lag and dead time ×0.5 … ×2 toward the
    set-points actually commanded, the e-stop exhaust where it may be open);
  * drive speed frame by frame against the roller's physics, and against the roller encoder;
  * valve tracking: the measured pressure leaves where any healthy valve (lag and dead time ×0.5 … ×2) can
    be after the commands actually sent by more than ``tracking_error_bar`` in ``tracking_frames`` readings
    in a row (stuck, slow or vented by something else: ``_ValveEnvelope``);
  * overspeed, unknown-ID flood, transmit failures, bus-off / bus gone, node heartbeats, e-stop, loop lateness.
Nothing here touches the bus or raises: it returns a :class:`~rigctl.base.trips.Trip` or None.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

from rigctl.base.trips import Trip, TripKind
from rigctl.can.limits import VENTED_BAR
from rigctl.drivers.encoder import EncoderReading
from rigctl.drivers.hardware import RigReadings
from rigctl.model.valve import EXHAUST_TIME_CONSTANT_S


@dataclass(frozen=True, slots=True)
class WatchdogParams:
    overspeed_mps: float
    overrun_trip_s: float = 0.1
    max_accel_mps2: float = 500.0
    min_dt_s: float = 0.001
    stuck_force_frames: int = 40
    stuck_valve_frames: int = 8
    """Identical valve pressure readings (0.001 bar resolution, ~0.01 bar sensor noise) this many frames in a
    row while above ``stuck_valve_min_bar`` = a frozen pressure sensor (near 0 the noise clips and zeros repeat)."""
    stuck_valve_min_bar: float = 0.1
    valve_time_constant_s: float = 0.05
    valve_dead_time_s: float = 0.015
    tracking_error_bar: float = 0.1
    """Beyond what any healthy valve (lag and dead time ×0.5 … ×2, ``_ValveEnvelope``) can show, by more than
    this: the sensor's noise as the rate check allows it (0.01 bar rms: 10 σ). The envelope's lag grid is
    within 0.001 bar of the continuous family (``tests/control/test_valve_envelope.py``) …"""
    tracking_frames: int = 1
    """… in this many valve readings in a row = the valve does not follow (stuck, much too slow, vented by
    something else). One: outside the family by 10 σ of the sensor's noise is no healthy valve."""
    valve_min_bar: float = 1.0
    """Below this set-point the valve vents (its regulating range starts here)."""
    cycle_s: float = 0.001
    """The control period: a reading is up to one period old when it is judged (plus ``reading_delay_s``)."""
    unknown_id_window_s: float = 0.1
    unknown_id_max: int = 20
    """More frames with IDs outside the contract than this within the window = a flood (a stray frame is not)."""
    tx_fail_cycles: int = 3
    wheel_lock_limit_s: float = 1.0
    """The wheel below ``lock_ratio`` × the roller's speed this long while braking = locked: a trip."""
    lock_ratio: float = 0.2
    lock_min_speed_mps: float = 1.0
    unbraked_follow_limit_s: float = 0.2
    """Not braking and the caliper below ``unbraked_vented_bar``, the wheel read standing (below
    ``unbraked_still_mps``) while the roller turns above ``lock_min_speed_mps``, this long: the wheel is not seen
    or does not turn (``_wheel_follow``; 0 = off). Standing, not "slower than the roller": on very low rail a
    light wheelset slips behind the spinning-up roller (1 t, μ0 0.01-0.02: 0.04-0.09 of its speed) but turns."""
    unbraked_vented_bar: float = VENTED_BAR
    unbraked_still_mps: float = 0.02
    cross_tolerance_mps: float = 0.02
    """Roller encoder against the drive's own speed (both measure the roller: the drive through its motor
    encoder and the gearbox): 10 LSB of DRIVE_STATUS.Speed and the encoder's quantisation …"""
    cross_tolerance_rel: float = 0.005
    """… plus 0.5 % of the speed (roller radius and gear ratio calibration: 0.9 mm of 180 mm) …"""
    cross_lag_s: float = 0.004
    """… plus the speed change over the two readings' age difference (the encoder's frame and half its
    estimator window, the drive's sampling): |a| × (this + window/2). Judged at each new drive frame."""
    wheel_frame_accel_mps2: float = 500.0
    roller_frame_accel_mps2: float = 500.0
    """Largest acceleration of each shaft's surface the rig's physics allows (``physical_limits``): judged
    frame by frame on the raw counts (``EncoderReading.accel_peak_radps2``)."""
    drive_accel_mps2: float = 500.0
    """The roller's largest acceleration, for the drive's own speed reading frame to frame …"""
    drive_speed_allowance_mps: float = 0.01
    """… plus its resolution and ripple (5 LSB)."""
    valve_max_bar: float = 8.0
    valve_frame_s: float = 0.002
    drive_frame_s: float = 0.01
    """The DBC cycle times of VALVE_STATUS and DRIVE_STATUS: the time between two frames is at least this
    per frame sent (readings that arrive bunched after a stall were sampled that far apart)."""
    reading_delay_s: float = 0.0
    """How much older than its frame period a reading may be when rigctl sees it: 0 in lockstep; on a wall
    clock the stale floor (frames that arrive bunched after a stall)."""
    valve_exhaust_time_constant_s: float = EXHAUST_TIME_CONSTANT_S
    """The e-stop chain's exhaust (dumps the caliper while the chain is latched)."""
    valve_noise_bar: float = 0.1
    """Valve pressure: frame-to-frame, a reading may leave what the valve's physics allows from an earlier
    reading (first-order lag ×0.5 … ×2, dead time ×0.5 … ×2, toward the set-points commanded meanwhile) by
    this much: the pressure sensor's noise (0.01 bar rms: 7 × the spread of a difference of two readings)."""
    brake_force_per_bar_n: float = 0.0
    """Largest brake force per bar of caliper pressure (sliding pads, pad μ + 50 %); 0 = no cross-check of the
    force beam against the valve's pressure."""
    force_jump_n: float = 150.0
    """Frame-to-frame force change above which a reversal within ``force_reversal_frames`` is implausible."""
    force_reversal_frames: int = 5
    force_noise_margin_n: float = 20.0
    """The force beam may read this much beyond what the pressure allows (noise, tare) — at least."""


FORCE_IDEAL_FROZEN_FRAMES = 3
"""A noiseless force beam is frozen when its raw value stays identical (this many frames or more) while the
valve's pressure — both ends in the regulating range, so the pads are in contact — moved by more than the
pressure sensor's noise (``valve_noise_bar``, 0.1 bar: ~6 N of pad force at the rig's pad μ, 6000 counts) with
the wheel turning (the pads slide: their force follows the pressure). At rest, vented or at a held pressure
an ideal beam's value may stay identical for ever."""
FORCE_SLIDING_MPS = 0.5
"""The wheel turns (its pads slide on the disc) above this surface speed."""
FORCE_NO_STICK_MPS = 3.0

_P_RECENT_S = 0.02
"""How far back the valve's highest reading is what the brake force may still follow (the force beam's
amplifier lag, the valve reading's age, the pads' release)."""


MU_MAX = 1.0
"""Adhesion above any wheel on a roller (dry steel reaches ~0.5; scenarios allow μ0 up to 1): the creep force's
bound in the physics limits."""
PAD_MU_MARGIN = 1.5
"""Pad friction may be this much above the rig config's ``pad_mu`` (temperature, bedding-in)."""


@dataclass(frozen=True, slots=True)
class PhysicalLimits:
    """What the rig's physics allows its signals to do, from the rig config (``plant:``) and the DBC."""

    wheel_accel_mps2: float
    """Wheel surface: the largest brake torque (8 bar, pad μ × 1.5) plus the largest creep torque (μ 1 on
    both wheels), over the wheelset's inertia."""
    roller_accel_mps2: float
    """Roller surface: the drive's largest torque (DRIVE_STATUS.Torque's DBC range) plus the largest creep
    torque, over the roller's inertia for this run (flywheel included)."""
    brake_force_per_bar_n: float
    """Largest sliding brake force per bar (all calipers, pad μ × 1.5)."""
    force_jump_n: float
    """Largest frame-to-frame (1 ms) change of the brake force the pressure can cause: the force per bar ×
    the fastest pressure change (8 bar through the faster of the healthy valve at half its lag and the
    exhaust)."""


def physical_limits(
    plant: Any, mass_kg: float, drive_torque_max_nm: float, frame_s: float = 0.001
) -> PhysicalLimits:
    from rigctl.model.caliper import torque_for_pressure_nm
    from rigctl.model.plant import rig_constants

    k = rig_constants(plant, mass_kg)
    cal = plant.caliper
    p_max = plant.valve.max_regulated_bar
    creep_n = 2.0 * MU_MAX * k.normal_force_n
    brake_nm = torque_for_pressure_nm(p_max, cal) * PAD_MU_MARGIN
    wheel = (brake_nm + creep_n * k.wheel_radius_m) / k.wheelset_inertia_kgm2 * k.wheel_radius_m
    roller = (
        (abs(drive_torque_max_nm) + creep_n * k.roller_radius_m) / k.roller_inertia_kgm2 * k.roller_radius_m
    )
    per_bar = torque_for_pressure_nm(1.0, cal) / cal.braking_radius_m * PAD_MU_MARGIN
    tau_min = min(0.5 * plant.valve.time_constant_s, EXHAUST_TIME_CONSTANT_S)
    dp = p_max * _lag_fraction(frame_s, tau_min)
    return PhysicalLimits(wheel, roller, per_bar, per_bar * dp)


def _lag_fraction(dt_s: float, tau_s: float) -> float:
    """How far a first-order lag of ``tau_s`` gets towards its target in ``dt_s``; all the way for an ideal
    valve (``time_constant_s: 0`` is a valid rig config)."""
    return 1.0 - math.exp(-dt_s / tau_s) if tau_s > 0.0 else 1.0


class _ValveModel:
    """First-order lag behind a dead time, fed with the commands actually sent (one per cycle)."""

    __slots__ = ("dead_s", "i", "p_bar", "t_prev", "tau_s")

    def __init__(self, tau_s: float, dead_s: float) -> None:
        self.tau_s, self.dead_s = tau_s, dead_s
        self.i = 0
        self.p_bar = 0.0
        self.t_prev: float | None = None

    def advance(self, hist: list[tuple[float, float]], t_s: float) -> float:
        cutoff = t_s - self.dead_s
        i, n = self.i, len(hist)
        while i + 1 < n and hist[i + 1][0] <= cutoff:
            i += 1
        self.i = i
        target = hist[i][1] if n and hist[i][0] <= cutoff else 0.0
        dt = 0.0 if self.t_prev is None else t_s - self.t_prev
        self.t_prev = t_s
        if dt > 0.0:
            self.p_bar += dt / (self.tau_s + dt) * (target - self.p_bar)
        return self.p_bar


ENVELOPE_TAU_FACTORS = (0.5, 0.5**0.75, 0.5**0.5, 0.5**0.25, 1.0, 2**0.25, 2**0.5, 2**0.75, 2.0)
"""The lags of the healthy-valve family the envelope follows (× the rig's): geometric, ⁴√2 apart. A first-order
lag's response to any command history moves smoothly with its lag: a valve with a lag between two of these
(and any dead time in the range) stays within 0.001 bar of the envelope on dithered, anti-skid-like, stepped
and ramped set-points (``tests/control/test_valve_envelope.py``)."""


class _ValveEnvelope:
    """Where ANY healthy valve's pressure can be now, from the set-points actually sent: the rig's valve (a
    first-order lag behind a dead time) with its lag anywhere in ×0.5 … ×2 (``ENVELOPE_TAU_FACTORS``) and its
    dead time anywhere in ×0.5 … ×2 — exactly, not on a grid: the response to the commands delayed by ``d`` is
    the undelayed response ``d`` earlier, so over all dead times in [d₁, d₂] it is the undelayed response's
    range over the window [t − d₂, t − d₁] (widened by the reading's age: the reading shows the pressure up to
    ``age_s`` before it is judged). One bank of undelayed lags, advanced once per command, and two running
    window extremes (monotonic queues): a few µs per cycle.

    Why this and not a bound from the lowest and highest set-point in a window (``_ValveRateCheck``): a
    controller that dithers the set-point between vent and 1 bar (anti-skid at the first touch) makes the
    lowest set-point 0 for as long as it dithers, so such a bound cannot demand any rise — while every healthy
    valve, fed the same pulses, does rise. The family's envelope follows the pulses themselves; a valve ten
    times too slow leaves it as soon as the slowest healthy one has risen by the sensor's noise."""

    __slots__ = (
        "age_s",
        "alphas",
        "d_fast",
        "d_slow",
        "dt_cache",
        "hi_q",
        "lo_q",
        "max_bar",
        "min_bar",
        "pending",
        "t_first",
        "t_last",
        "target",
        "taus",
        "y",
    )

    def __init__(self, tau_s: float, dead_s: float, min_bar: float, max_bar: float, age_s: float) -> None:
        self.taus = tuple(tau_s * f for f in ENVELOPE_TAU_FACTORS) if tau_s > 0.0 else (0.0,)
        self.d_fast, self.d_slow = 0.5 * dead_s, 2.0 * dead_s
        self.min_bar, self.max_bar = min_bar, max_bar
        self.age_s = age_s
        self.y = [0.0] * len(self.taus)
        self.target = 0.0
        self.t_last: float | None = None
        self.t_first: float | None = None
        """The first command: before it the valve was vented (what pre-flight checks), the bank at 0."""
        self.dt_cache = -1.0
        self.alphas: tuple[float, ...] = ()
        self.pending: deque[tuple[float, float, float]] = deque()
        """(t, lowest, highest) of the bank at each command, not yet old enough to be in the window."""
        self.lo_q: deque[tuple[float, float]] = deque()
        self.hi_q: deque[tuple[float, float]] = deque()
        """Monotonic queues of the window's samples: lo_q increasing values (front = the window's lowest),
        hi_q decreasing (front = the highest)."""

    def _advance(self, t_s: float) -> None:
        if self.t_last is not None:
            dt = t_s - self.t_last
            if dt > 0.0:
                if dt != self.dt_cache:
                    self.dt_cache = dt
                    self.alphas = tuple(_lag_fraction(dt, tau) for tau in self.taus)
                u, y = self.target, self.y
                for k, a in enumerate(self.alphas):
                    y[k] += (u - y[k]) * a
        self.t_last = t_s

    def note_command(self, t_s: float, cmd_bar: float) -> None:
        """The set-point sent at ``t_s`` (every cycle): advance the bank to ``t_s`` on the previous one, record
        the bank's range there, and take the new target (below the valve's regulating range it vents)."""
        if self.t_first is None:
            self.t_first = t_s
        self._advance(t_s)
        y = self.y
        self.pending.append((t_s, min(y), max(y)))
        if not cmd_bar >= self.min_bar:  # also NaN
            self.target = 0.0
        else:
            self.target = min(cmd_bar, self.max_bar)

    def bounds(self, t_s: float, slack_s: float) -> tuple[float, float]:
        """(lowest, highest) pressure a healthy valve can show in a reading judged at ``t_s``: the bank's range
        over [t − age − d₂, t − d₁], each edge widened by ``slack_s`` (one sample spacing: the response between
        two samples lies between them)."""
        end = t_s - self.d_fast + slack_s
        start = t_s - self.age_s - self.d_slow - slack_s
        pend, lo_q, hi_q = self.pending, self.lo_q, self.hi_q
        while pend and pend[0][0] <= end:
            t, lo, hi = pend.popleft()
            while lo_q and lo_q[-1][1] >= lo:
                lo_q.pop()
            lo_q.append((t, lo))
            while hi_q and hi_q[-1][1] <= hi:
                hi_q.pop()
            hi_q.append((t, hi))
        while lo_q and lo_q[0][0] < start:
            lo_q.popleft()
        while hi_q and hi_q[0][0] < start:
            hi_q.popleft()
        if self.t_last is not None and end > self.t_last:
            # the window reaches past the last command (a dead time shorter than a cycle): the bank now too
            dt = t_s - self.t_last
            now = [
                yk + (self.target - yk) * _lag_fraction(dt, tau)
                for yk, tau in zip(self.y, self.taus, strict=False)
            ]
            cand_lo, cand_hi = min(now), max(now)
        else:
            cand_lo, cand_hi = math.inf, -math.inf
        if self.t_first is not None and start < self.t_first:
            cand_lo, cand_hi = min(cand_lo, 0.0), max(cand_hi, 0.0)  # vented before the first command
        lo = min(lo_q[0][1] if lo_q else math.inf, cand_lo)
        hi = max(hi_q[0][1] if hi_q else -math.inf, cand_hi)
        if not math.isfinite(lo) or not math.isfinite(hi):
            # nothing in the window yet (the first cycles): the bank where it is
            y = self.y
            return min(y), max(y)
        return lo, hi


class _ValveRateCheck:
    """Frame-to-frame plausibility of the valve's pressure reading: from each of a few earlier readings, where
    can a healthy valve's pressure be now? Between the two readings the valve acts on set-points commanded in
    a window widened by its dead time (×0.5 … ×2) and the reading's own age (a frame period); a first-order
    lag (×0.5 … ×2) moves the pressure toward them, never past them, so from ``p0`` after ``T`` it lies
    between the slowest move toward the lowest of those set-points and the fastest toward the highest. With
    the e-stop chain's exhaust possibly open the pressure may also fall at the exhaust's rate toward 0. A
    reading outside by more than the sensor's noise is physically impossible: a spike, a noise burst, a
    valve stuck or moved by something else, a frozen reading while the command moves.

    Hot path (it runs at every valve frame): two copies of one judgement, held equal verdict for verdict and
    word for word by ``tests/control/test_valve_rate_fast.py`` (against the plain scan as first written):
    ``_judge`` (the fast one) and ``_judge_plain`` (every lag its own bisect, slice, min/max and ``exp``,
    used once the set-points stop being in time order or finite, where the fast one's shortcuts would not
    hold). What makes ``_judge`` cheap, each exact:
      * a reading's first set-point index is fixed once it is stored (every later set-point is commanded
        after it), so it is found once, not at every lag of every later frame;
      * the lags' windows share their end and reach further back with the lag, so one min/max runs on from
        lag to lag over the set-points the next lag adds;
      * the three lag fractions (``exp``) depend on Δt alone and are kept by Δt;
      * before any lag: a band every lag's band contains (from the lowest/highest of the stored readings and
        the shortest lag's set-points, see ``_judge``); a reading inside it cannot trip any lag."""

    LAGS = (1, 2, 3, 4, 5, 6, 8, 10, 13, 17, 25)
    """Earlier readings (frames back) each new reading is judged from: short lags see spikes and noise, long
    ones a pressure that does not move although it must."""

    _CMD_KEEP = 4096
    """Set-points kept (the check looks back well under a second); the oldest 2048 go when there are more."""

    def __init__(self, p: WatchdogParams) -> None:
        self.p = p
        tau, dead = p.valve_time_constant_s, p.valve_dead_time_s
        self.tau_fast, self.tau_slow = 0.5 * tau, 2.0 * tau
        self.dead_fast, self.dead_slow = 0.5 * dead, 2.0 * dead
        self.tau_exhaust = min(self.tau_fast, p.valve_exhaust_time_constant_s)
        self.hist: deque[tuple[float, float, int, int]] = deque(maxlen=max(self.LAGS) + 1)
        """(t, reading, frame counter, absolute index of the last set-point at or before the reading's
        window start − 1 … see ``_store``) of the last readings."""
        self._p_hist: deque[float] = deque(maxlen=max(self.LAGS) + 1)
        """The readings of ``hist`` alone (their lowest and highest bound every lag's band)."""
        self.frames = -1
        self.cmd_t: list[float] = []
        self.cmd_p: list[float] = []
        """Set-points actually sent and when (``note_command``), in time order."""
        self._cmd_base = 0
        """Set-points dropped from the front of ``cmd_t`` so far (absolute index = list index + this)."""
        self._a_last = -math.inf
        """The window start of the newest stored reading: a set-point commanded at or before it would move
        a stored reading's first index (never, in time order: then ``_plain``)."""
        self._plain = False
        """Set-points out of time order or not finite: the plain scan from then on."""
        self._fractions: dict[float, tuple[float, float, float]] = {}
        """Δt → the fast, slow and exhaust lag fractions."""

    def reset(self) -> None:
        self.hist.clear()
        self._p_hist.clear()

    def note_command(self, t_s: float, pressure_cmd_bar: float) -> None:
        """The set-point actually framed this cycle, and when."""
        ct, cp = self.cmd_t, self.cmd_p
        if not self._plain and (
            not t_s > self._a_last  # also NaN
            or (ct and not t_s >= ct[-1])
            or not math.isfinite(pressure_cmd_bar)
        ):
            self._plain = True
        ct.append(t_s)
        cp.append(pressure_cmd_bar)
        if len(ct) > self._CMD_KEEP:
            del ct[:2048]
            del cp[:2048]
            self._cmd_base += 2048

    def check(self, t_s: float, p_bar: float, frames: int, exhaust_possible: bool) -> Trip | None:
        if frames == self.frames:
            return None
        self.frames = frames
        if not math.isfinite(p_bar):
            self.reset()
            return None
        hist = self.hist
        if not self._plain and (not math.isfinite(t_s) or (hist and t_s < hist[-1][0])):
            self._plain = True  # readings out of time order: the stored first indices no longer hold
        out: Trip | None = None
        if hist:
            if self._plain:
                out = self._judge_plain(t_s, p_bar, frames, exhaust_possible)
            else:
                out = self._judge(t_s, p_bar, frames, exhaust_possible)
        self._store(t_s, p_bar, frames)
        return out

    def _store(self, t_s: float, p_bar: float, frames: int) -> None:
        # the reading's window starts at the last set-point at or before ``a``; every set-point commanded
        # after this one comes later than ``a`` (``note_command`` watches), so that index never moves
        # (dropping the list's front only shifts it, and where it fell off the front the start is the
        # list's first set-point, as ``max(… - base, 0)`` gives)
        a = t_s - (0.001 + self.p.reading_delay_s) - self.dead_slow
        j = bisect.bisect_right(self.cmd_t, a) - 1 + self._cmd_base
        self.hist.append((t_s, p_bar, frames, j))
        self._p_hist.append(p_bar)
        self._a_last = a

    def _fraction(self, dt: float) -> tuple[float, float, float]:
        f = self._fractions.get(dt)
        if f is None:
            f = (
                _lag_fraction(dt, self.tau_fast),
                _lag_fraction(dt, self.tau_slow),
                _lag_fraction(dt, self.tau_exhaust),
            )
            if len(self._fractions) >= 4096:
                self._fractions.clear()
            self._fractions[dt] = f
        return f

    def _judge(self, t_s: float, p_bar: float, frames: int, exhaust_possible: bool) -> Trip | None:
        pp = self.p
        margin = pp.valve_noise_bar
        v_max = pp.valve_max_bar
        cmd_p = self.cmd_p
        base = self._cmd_base
        hist = self.hist
        n = len(hist)
        i_end = bisect.bisect_right(self.cmd_t, t_s - self.dead_fast)
        i1 = hist[-1][3] - base
        if i1 < 0:
            i1 = 0
        if i_end > i1:
            # Every lag's window holds the shortest lag's (they share the end and reach further back), so
            # its highest set-point is at least that one's, its lowest at most. From p0 toward the highest
            # set-point a lag's upper bound never lies below the lower of the two, and toward the lowest its
            # lower bound never above the higher of p0 and it (with the exhaust: of p0 and 0). So a reading
            # between the lowest and the highest of those, widened by the noise margin, is inside every
            # lag's band (the 1e-9 relative slack covers the bounds' rounding).
            w = cmd_p[i1:i_end]
            w_lo, w_hi = min(w), max(w)
            if v_max < w_hi:
                w_hi = v_max
            ph = self._p_hist
            p_lo, p_hi = min(ph), max(ph)
            up = p_lo if p_lo < w_hi else w_hi
            down = p_hi if exhaust_possible or p_hi > w_lo else w_lo
            if exhaust_possible and down < 0.0:
                down = 0.0
            slack = 1e-9 * (1.0 + max(abs(p_lo), abs(p_hi), abs(w_lo), abs(w_hi)))
            if p_bar <= up - slack + margin and p_bar >= down + slack - margin:
                return None
        vf = pp.valve_frame_s
        run_i0 = -1  # the running window [run_i0, i_end) and its lowest/highest set-point
        r_lo = r_hi = 0.0
        for lag in self.LAGS:
            if lag > n:
                break
            t0, p0, f0, j = hist[-lag]
            d1 = t_s - t0
            d2 = (frames - f0) * vf
            dt = d2 if d2 > d1 else d1  # max(d1, d2), NaN and ties alike
            if dt <= 0.0:
                continue
            i0 = j - base
            if i0 < 0:
                i0 = 0
            if i_end > i0:
                if run_i0 >= 0 and i0 <= run_i0:
                    if i0 < run_i0:  # the set-points this lag adds, ahead of the window so far
                        seg = cmd_p[i0:run_i0]
                        s_lo, s_hi = min(seg), max(seg)
                        if s_lo <= r_lo:  # min() of the whole window keeps the first of equals
                            r_lo = s_lo
                        if s_hi >= r_hi:
                            r_hi = s_hi
                        run_i0 = i0
                else:
                    seg = cmd_p[i0:i_end]
                    r_lo, r_hi = min(seg), max(seg)
                    run_i0 = i0
                t_lo, t_hi = r_lo, r_hi
            elif i0 < len(cmd_p):
                t_lo = t_hi = cmd_p[i0]
            else:
                t_lo = t_hi = 0.0  # nothing commanded yet: vented
            if v_max < t_hi:
                t_hi = v_max
            ef, es, ex = self._fraction(dt)
            hi = p0 + (t_hi - p0) * (ef if t_hi > p0 else es)
            if exhaust_possible:
                lo = p0 * (1.0 - ex)
            else:
                lo = p0 + (t_lo - p0) * (es if t_lo > p0 else ef)
            if p_bar > hi + margin or p_bar < lo - margin:
                return _implausible(p_bar, lo, hi, dt, p0, t_lo, t_hi)
        return None

    def _judge_plain(self, t_s: float, p_bar: float, frames: int, exhaust_possible: bool) -> Trip | None:
        pp = self.p
        hist = self.hist
        n = len(hist)
        cmd_t, cmd_p = self.cmd_t, self.cmd_p
        age = (
            0.001 + pp.reading_delay_s
        )  # a reading is its node's measurement when sent: one cycle old at most
        margin = pp.valve_noise_bar
        i_end = bisect.bisect_right(cmd_t, t_s - self.dead_fast)
        for lag in self.LAGS:
            if lag > n:
                break
            t0, p0, f0, _ = hist[-lag]
            dt = max(t_s - t0, (frames - f0) * pp.valve_frame_s)
            if dt <= 0.0:
                continue
            a = t0 - age - self.dead_slow
            i0 = max(bisect.bisect_right(cmd_t, a) - 1, 0)
            window = cmd_p[i0:i_end] if i_end > i0 else cmd_p[i0 : i0 + 1]
            if window:
                t_lo, t_hi = min(window), max(window)
            else:
                t_lo = t_hi = 0.0  # nothing commanded yet: vented
            t_hi = min(t_hi, pp.valve_max_bar)
            ef = _lag_fraction(dt, self.tau_fast)
            es = _lag_fraction(dt, self.tau_slow)
            hi = p0 + (t_hi - p0) * (ef if t_hi > p0 else es)
            if exhaust_possible:
                lo = p0 * (1.0 - _lag_fraction(dt, self.tau_exhaust))
            else:
                lo = p0 + (t_lo - p0) * (es if t_lo > p0 else ef)
            if p_bar > hi + margin or p_bar < lo - margin:
                return _implausible(p_bar, lo, hi, dt, p0, t_lo, t_hi)
        return None


def _implausible(p_bar: float, lo: float, hi: float, dt: float, p0: float, t_lo: float, t_hi: float) -> Trip:
    return Trip(
        TripKind.VALVE,
        "valve",
        f"valve pressure implausible: {p_bar:.2f} bar, a healthy valve can be at "
        f"{lo:.2f}–{hi:.2f} bar {dt * 1e3:.0f} ms after {p0:.2f} bar "
        f"(set-points {t_lo:.2f}–{t_hi:.2f} bar)",
    )


class _EncoderCheck:
    """Speed-step plausibility on one encoder's speed estimate (which uses node timestamps, so bus jitter does
    not enter it): between two readings the surface speed may change by at most ``max_accel_mps2`` × Δt.
    A spike (hundreds of counts in one frame) or a count that freezes at speed breaks this at once; a locking
    wheel (about 100 m/s² on this rig) does not."""

    def __init__(self, name: str, p: WatchdogParams) -> None:
        self.name = name
        self.p = p
        self._v: float | None = None
        self._t = 0.0

    def reset(self) -> None:
        self._v = None

    def check(self, r: EncoderReading, t_s: float) -> Trip | None:
        v = r.speed_mps
        if not r.valid or not math.isfinite(v):
            self.reset()
            return None
        if self._v is None:
            self._v, self._t = v, t_s
            return None
        dt = max(t_s - self._t, self.p.min_dt_s)
        accel = (v - self._v) / dt
        self._v, self._t = v, t_s
        if abs(accel) > self.p.max_accel_mps2:
            return Trip(
                TripKind.IMPLAUSIBLE,
                self.name,
                f"{self.name} implausible: speed step {accel:+.0f} m/s² (limit {self.p.max_accel_mps2:g})",
            )
        return None


class Watchdog:
    def __init__(self, p: WatchdogParams) -> None:
        self.p = p
        self.wheel = _EncoderCheck("wheel_encoder", p)
        self.roller = _EncoderCheck("roller_encoder", p)
        self._force_frames = -1
        self._force_raw: int | None = None
        self._force_same = 0
        self._force_last_n: float | None = None
        self._force_last_wheel_mps = 0.0
        """The wheel's speed at the force frame before (0 where it was not trusted)."""
        self._force_step: tuple[int, float, float] | None = None
        """A step beyond the pressure's rate on a fast wheel, waiting for the valve's reading: (frames, step,
        the valve's reading before it)."""
        self._force_step_frames = 1 + math.ceil((p.valve_frame_s + p.reading_delay_s) / p.cycle_s - 1e-9)
        """How many beam frames the valve's reading may take to show a step of the caliper's own."""
        self._unknown = 0
        self._unknown_hist: deque[tuple[float, int]] = deque()
        self._tx_full = 0
        self._tx_fail_run = 0
        self._cmd_hist: list[tuple[float, float]] = []
        tau, dead = p.valve_time_constant_s, p.valve_dead_time_s
        self._models = (
            _ValveModel(tau, dead),
            _ValveModel(0.5 * tau, 0.5 * dead),
            _ValveModel(2 * tau, 2 * dead),
        )
        self._track_bad = 0
        self._track_frames = -1
        self._envelope = _ValveEnvelope(
            tau,
            dead,
            p.valve_min_bar,
            p.valve_max_bar,
            p.cycle_s + p.reading_delay_s,
        )
        self.p_expected_bar = 0.0
        self._lock_since: float | None = None
        self._follow_since: float | None = None
        self.wheel_lock_s = 0.0
        """Longest continuous wheel lock seen so far (trusted encoders only)."""
        self._cross_since: float | None = None
        self._valve_frames = -1
        self._valve_last = math.nan
        self._valve_same = 0
        self._valve_rate = _ValveRateCheck(p)
        self._p_recent: deque[tuple[float, float]] = deque()
        """(t, valve reading) of the last ``_P_RECENT_S``: the highest is what the brake force may follow."""
        self._p_recent_top: deque[tuple[int, float]] = deque()
        """(sequence number, reading) of the readings no later one exceeds, oldest first: its first is the
        highest of ``_p_recent`` (a sliding maximum: no scan of the window every cycle)."""
        self._p_recent_n = 0
        """Readings put into ``_p_recent`` so far."""
        self._ahead_fraction = _lag_fraction(
            p.valve_frame_s + 0.001 + p.reading_delay_s, 0.5 * p.valve_time_constant_s
        )
        """How far a healthy fast valve gets toward its target within a reading's age (a frame and its delay)."""
        self._force_jumps: deque[tuple[int, float]] = deque()
        """(frame, signed jump) of the force beam's recent large frame-to-frame changes."""
        self.force_frozen_frames = p.stuck_force_frames
        """Identical raw force values in a row that mean "frozen" (``set_force_noise``)."""
        self._force_noise_derived()
        self._drive_frames = -1
        self._drive_prev: tuple[float, float, int] | None = None
        self._drive_vals: deque[float] = deque(maxlen=3)
        self._drive_run: tuple[float, float, float] | None = None
        """(drive speed, lowest encoder speed + its lag term, highest encoder speed − its lag term) since the
        drive's reading last changed: a reading that stays bit-identical while the encoder's speed moves
        away from where it was is frozen (``_drive_rate``)."""
        self._acc_hist: deque[float] = deque(maxlen=15)
        """|roller acceleration| at the last drive frames (~150 ms: the encoder's longest window and more)."""

    # ------------------------------------------------------------------ valve model
    def note_command(self, t_s: float, pressure_cmd_bar: float) -> None:
        """Feed the command actually sent this cycle, for the valve-tracking prediction."""
        self._envelope.note_command(t_s, pressure_cmd_bar)
        hist = self._cmd_hist
        hist.append((t_s, pressure_cmd_bar))
        self._valve_rate.note_command(t_s, pressure_cmd_bar)
        if len(hist) > 8192:  # drop what every model has passed (they only look back by their dead time)
            cut = min(m.i for m in self._models) - 1
            if cut > 0:
                del hist[:cut]
                for m in self._models:
                    m.i -= cut

    def set_force_noise(self, diff_rms_counts: float, span_n_per_count: float = 0.001) -> None:
        """The force amplifier's noise as the tare measured it (RMS of frame-to-frame raw changes at rest):
        a live amplifier repeats a raw value with probability about 1 / (√(2π) · that RMS) per frame, so
        ``n`` identical frames in a row (n − 1 repeats) happen by chance with probability ≈ that^(n−1). The
        frozen threshold is the smallest ``n`` with that below 1e-12 per frame (never in a rig's lifetime),
        at least 3; an amplifier quieter than 2 counts rms keeps ``stuck_force_frames``. Below 1 count rms
        (an ideal, noiseless amplifier is a valid config) chance says nothing — a constant force reads
        bit-identical for ever — and only the physics does: frozen is then a raw value that stays identical
        while the pressure moves the pads (``_force``)."""
        p = self.p
        self._force_ideal = math.isfinite(diff_rms_counts) and diff_rms_counts < 1.0
        if math.isfinite(diff_rms_counts):
            self._force_noise_n = diff_rms_counts * abs(span_n_per_count) / math.sqrt(2.0)
            self._force_noise_derived()
        if not (math.isfinite(diff_rms_counts) and diff_rms_counts >= 2.0) or p.stuck_force_frames <= 0:
            self.force_frozen_frames = p.stuck_force_frames
            return
        rep = 1.0 / (math.sqrt(2.0 * math.pi) * diff_rms_counts)
        n = 1 + math.ceil(12.0 / -math.log10(rep))
        self.force_frozen_frames = max(3, min(n, p.stuck_force_frames))

    def _expected_pressure(self, t_s: float) -> tuple[float, float, float]:
        """(nominal, lowest, highest) pressure a healthy valve can show now: the rig's valve model, and the
        same valve twice as fast and twice as slow (dead time and lag), so that a valve within that spread
        (wear, temperature, a different unit) never trips, and a stuck or much slower one does at once."""
        hist = self._cmd_hist
        m_nominal, m_fast, m_slow = self._models
        nominal, fast, slow = (
            m_nominal.advance(hist, t_s),
            m_fast.advance(hist, t_s),
            m_slow.advance(hist, t_s),
        )
        self.p_expected_bar = nominal
        return nominal, min(fast, slow, nominal), max(fast, slow, nominal)

    # ------------------------------------------------------------------ checks
    def always(self, r: RigReadings, t_s: float, estop_is_trip: bool = True) -> Trip | None:
        """Checks that hold in every phase, pre-flight included (where a latched e-stop left from before is a
        pre-flight problem to reset, not a trip)."""
        if r.safety.estop and estop_is_trip:
            src = r.safety.sources
            why = [
                n
                for n, on in (
                    ("button", src.button),
                    ("guard", src.guard),
                    ("rigctl request", src.rigctl),
                    ("rigctl heartbeat lost", src.watchdog),
                )
                if on
            ]
            return Trip(TripKind.ESTOP, "safety", f"e-stop ({', '.join(why)})" if why else "e-stop")
        if r.safety.counter_fault:
            # two senders on SAFETY_ESTOP (a rogue "no e-stop" beside the real chain) break its counters
            return Trip(
                TripKind.COUNTER,
                "safety",
                "safety counter fault: SAFETY_ESTOP or a heartbeat has a second sender",
            )
        b = r.bus
        if b.masquerade_frames:
            ids = ", ".join(f"0x{i:03X}" for i in b.masquerade_ids)
            return Trip(TripKind.MASQUERADE, "bus", f"masquerade: another sender on rigctl's own ID {ids}")
        if b.bus_gone:
            return Trip(TripKind.BUS, "bus", f"bus fault: bus gone ({b.last_error})")
        if b.bus_off:
            return Trip(TripKind.BUS, "bus", "bus fault: bus-off")
        if b.tx_buffer_full > self._tx_full or b.tx_errors > self._tx_full:
            self._tx_fail_run += 1
        else:
            self._tx_fail_run = 0
        self._tx_full = max(b.tx_buffer_full, b.tx_errors)
        if self._tx_fail_run >= self.p.tx_fail_cycles:
            return Trip(TripKind.BUS, "bus", f"bus fault: transmit failing ({b.last_error or 'ENOBUFS'})")
        new = b.unknown_ids - self._unknown
        self._unknown = b.unknown_ids
        if new > 0:
            self._unknown_hist.append((t_s, new))
        while self._unknown_hist and self._unknown_hist[0][0] < t_s - self.p.unknown_id_window_s:
            self._unknown_hist.popleft()
        n_win = sum(n for _, n in self._unknown_hist)
        if n_win > self.p.unknown_id_max:
            return Trip(
                TripKind.BUS,
                "bus",
                f"bus fault: unknown-ID flood ({n_win} frames in {self.p.unknown_id_window_s * 1e3:.0f} ms, "
                f"last 0x{b.last_unknown_id or 0:03X})",
            )
        return None

    def loop_late(self, lateness_s: float) -> Trip | None:
        """The loop watchdog (armed after pre-flight: start-up hiccups while the rig stands still are harmless)."""
        if lateness_s > self.p.overrun_trip_s:
            return Trip(TripKind.LOOP, "loop", f"loop watchdog: cycle {lateness_s * 1e3:.1f} ms late")
        return None

    def armed(
        self,
        r: RigReadings,
        t_s: float,
        pressure_meas_ok: bool = True,
        braking: bool = False,
        roller_accel_mps2: float = 0.0,
    ) -> Trip | None:
        """Checks once the manoeuvre runs (after pre-flight): every input fresh, valid and plausible."""
        w, rl, fb, va, dr = r.wheel, r.roller, r.force, r.valve, r.drive
        if not (  # hot path: one test while all is well; the loop below names the first that is not
            w.valid
            and rl.valid
            and fb.valid
            and va.valid
            and dr.valid
            and not (w.stale or rl.stale or fb.stale or va.stale or dr.stale)
            and not (
                w.counter_fault
                or rl.counter_fault
                or fb.counter_fault
                or va.counter_fault
                or dr.counter_fault
            )
        ):
            for name, rd in (
                ("wheel_encoder", w),
                ("roller_encoder", rl),
                ("force_beam", fb),
                ("valve", va),
                ("drive", dr),
            ):
                if rd.counter_fault:
                    return Trip(
                        TripKind.COUNTER, name, f"{name} counter fault: wrong or repeated sequence counters"
                    )
                if rd.stale:
                    return Trip(TripKind.STALE, name, f"{name} stale")
                if not rd.valid:
                    return Trip(TripKind.INVALID, name, f"{name} invalid")
        if r.safety.stale:
            return Trip(TripKind.STALE, "safety", "safety node stale")
        if not r.safety.all_alive:
            dead = [n for n, alive in r.safety.heartbeats.items() if not alive]
            return Trip(TripKind.HEARTBEAT, sorted(dead)[0], f"heartbeat lost: {', '.join(sorted(dead))}")
        if r.drive.fault:
            return Trip(TripKind.DEVICE_FAULT, "drive", "drive fault")
        if r.valve.fault:
            return Trip(TripKind.DEVICE_FAULT, "valve", "valve fault")
        v_roller = r.roller.speed_mps
        if v_roller > self.p.overspeed_mps:
            return Trip(
                TripKind.OVERSPEED,
                "roller",
                f"overspeed: roller {v_roller:.2f} m/s > {self.p.overspeed_mps:.2f} m/s",
            )
        p = self.p
        if w.accel_peak_mps2 > p.wheel_frame_accel_mps2 or rl.accel_peak_mps2 > p.roller_frame_accel_mps2:
            for name, rd, limit in (
                ("wheel_encoder", w, p.wheel_frame_accel_mps2),
                ("roller_encoder", rl, p.roller_frame_accel_mps2),
            ):
                a = rd.accel_peak_mps2
                if a > limit:
                    return Trip(
                        TripKind.IMPLAUSIBLE,
                        name,
                        f"{name} implausible: {a:.0f} m/s² between frames (the rig's physics allows {limit:.0f})",
                    )
        cause = self.wheel.check(w, t_s) or self.roller.check(rl, t_s)
        if cause:
            return cause
        cause = (
            self._drive_rate(r, v_roller, t_s, roller_accel_mps2)
            or self._force(r)
            or self._valve_frozen(r)
            or (self._valve_checks(r, t_s) if pressure_meas_ok else None)
            or self._wheel_lock(r, v_roller, t_s, braking)
            or self._wheel_follow(r, v_roller, t_s, braking)
        )
        if cause:
            return cause
        return self._tracking(r, t_s) if pressure_meas_ok else None

    def _valve_checks(self, r: RigReadings, t_s: float) -> Trip | None:
        """The valve's pressure against its physics (``_ValveRateCheck``), and the brake force against the
        pressure: the pads' friction cannot exceed pad μ × the piston force, so a force beam reading more than
        ``brake_force_per_bar_n`` × the highest recent pressure means one of the two lies (both are distrusted;
        the valve's reading is the one the safe stop leans on, so it is the trip's source: the e-stop)."""
        v, sf = r.valve, r.safety
        exhaust = sf.exhaust_open or sf.estop or sf.stale
        cause = self._valve_rate.check(t_s, v.pressure_bar, v.frames, exhaust)
        if cause:
            return cause
        p = self.p
        rec = self._p_recent
        top = self._p_recent_top
        x = v.pressure_bar
        if math.isfinite(x):
            rec.append((t_s, x))
            while top and top[-1][1] < x:
                top.pop()
            top.append((self._p_recent_n, x))
            self._p_recent_n += 1
        while rec and rec[0][0] < t_s - (_P_RECENT_S + p.reading_delay_s):
            rec.popleft()
        first = self._p_recent_n - len(rec)  # rec is always the newest readings: a suffix of them
        while top and top[0][0] < first:
            top.popleft()
        f = r.force
        if p.brake_force_per_bar_n > 0.0 and rec and math.isfinite(f.force_n):
            # the pressure may be ahead of the last reading by what a healthy fast valve adds within the
            # reading's age (a frame and its delay) toward where it is heading: with a very fast (or ideal)
            # valve the force leads the reading; a reading frozen at vent under an applied brake does not
            # get the whole commanded pressure as an excuse
            p_last = rec[-1][1]
            heading = self._models[1].p_bar
            ahead = p_last + max(0.0, heading - p_last) * self._ahead_fraction
            p_max = max(top[0][1], ahead)  # top[0]: max(x for _, x in rec), the first of equals
            allowed = p.brake_force_per_bar_n * max(p_max, 0.0) + self._force_margin_n
            if f.force_n > allowed:
                text = f"brake force {f.force_n:.0f} N with at most {p_max:.2f} bar measured or commanded (the pads allow {allowed:.0f} N)"
                if self._force_jumped:  # the force stepped there in one frame: the beam, not the pressure
                    return Trip(
                        TripKind.IMPLAUSIBLE, "force_beam", f"force_beam implausible: {text}", ("valve",)
                    )
                return Trip(TripKind.VALVE, "valve", f"valve pressure implausible: {text}", ("force_beam",))
        return None

    def _force_noise_derived(self) -> None:
        """What the force checks derive from the amplifier's noise, once per change of it, not per frame."""
        noise = self._force_noise_n
        p = self.p
        self._force_margin_n = (
            max(p.force_noise_margin_n, 8.0 * noise) if math.isfinite(noise) else p.force_noise_margin_n
        )
        """The force beam may read this much beyond what the pressure allows, and below 0."""
        self._force_jump_limit_n = p.force_jump_n + (
            6.0 * math.sqrt(2.0) * noise if math.isfinite(noise) else 0.0
        )
        """A frame-to-frame force change above this is a jump (``_force``)."""

    _force_noise_n: float = math.nan
    _force_ideal: bool = False
    """The tare measured (almost) no amplifier noise: identical frames are no evidence by themselves."""
    _force_run_p: tuple[float, float] = (math.inf, -math.inf)
    """Lowest and highest valve pressure reading, with the pads in contact and sliding, since the force beam's
    raw value last changed."""
    _force_jumped: bool = False
    """The force beam's last frame changed by more than the pressure can make it (``_force``)."""

    def _drive_rate(self, r: RigReadings, v_roller: float, t_s: float, a_mps2: float) -> Trip | None:
        """At each new drive frame: its speed may not have moved more than the roller's physics allows since
        the previous frame, and it must agree with the roller encoder (both measure the roller). A drive speed
        that stands still while the encoder moves is the frozen one; any other disagreement distrusts both."""
        d = r.drive
        if d.stale or d.frames <= 0 or not math.isfinite(d.speed_mps):
            self._drive_prev = None
            self._drive_vals.clear()
            self._drive_run = None
            return None
        if d.frames == self._drive_frames:
            return None
        self._drive_frames = d.frames
        p = self.p
        prev = self._drive_prev
        self._drive_prev = (t_s, d.speed_mps, d.frames)
        self._drive_vals.append(d.speed_mps)
        if prev is not None:
            dt = max(t_s - prev[0], (d.frames - prev[2]) * p.drive_frame_s)
            step = abs(d.speed_mps - prev[1])
            allowed = p.drive_accel_mps2 * dt + p.drive_speed_allowance_mps
            if dt > 0.0 and step > allowed:
                return Trip(
                    TripKind.IMPLAUSIBLE,
                    "drive",
                    f"drive implausible: speed {prev[1]:.2f} → {d.speed_mps:.2f} m/s in {dt * 1e3:.0f} ms "
                    f"(the roller's physics allows {allowed:.2f} m/s)",
                )
        rl = r.roller
        if not (rl.valid and math.isfinite(v_roller)):
            return None
        diff = abs(v_roller - d.speed_mps)
        lag = p.cross_lag_s + 0.5 * (rl.window_s if math.isfinite(rl.window_s) else 0.0)
        if p.reading_delay_s > 0.0:  # wall clock: either reading may have waited (a frame period, the floor)
            lag += p.drive_frame_s + p.reading_delay_s
        # the roller's acceleration over the encoder's window (its speed is an average over it): the largest
        # of the estimator's and the drive's own frame-to-frame change over the last drive frames
        acc = self._acc_hist
        a_drive = (
            abs(d.speed_mps - prev[1]) / max(t_s - prev[0], p.drive_frame_s) if prev is not None else 0.0
        )
        acc.append(max(abs(a_mps2) if math.isfinite(a_mps2) else 0.0, a_drive))
        lag_mps = max(acc) * lag
        run = self._drive_run
        if run is None or run[0] != d.speed_mps:
            self._drive_run = (d.speed_mps, v_roller + lag_mps, v_roller - lag_mps)
        else:
            # The drive's reading has not changed by one bit since this run began: a live drive's reading
            # moves with the roller (the same shaft, 0.002 m/s per bit). What the two may disagree on is a
            # change, not a speed: the calibration term (0.5 %) applies to how far the roller moved, not to
            # its speed — so a frozen reading shows long before its value is off by 0.5 %. Against every
            # encoder reading of the run, each widened by its lag term then (a stop: the encoder's window
            # still averages 0.02 m/s of the last deceleration when the drive already reads 0) and now.
            _, lo_ref, hi_ref = run
            up = v_roller - lag_mps - lo_ref
            down = hi_ref - (v_roller + lag_mps)
            moved = max(up, down)
            if moved > p.cross_tolerance_mps + p.cross_tolerance_rel * (moved + 2.0 * lag_mps):
                return Trip(
                    TripKind.IMPLAUSIBLE,
                    "drive",
                    f"drive implausible (frozen): {d.speed_mps:.3f} m/s unchanged while the roller encoder "
                    f"moved {'+' if up >= down else '-'}{moved:.3f} m/s beyond its lag (to {v_roller:.3f} m/s)",
                )
            self._drive_run = (run[0], min(lo_ref, v_roller + lag_mps), max(hi_ref, v_roller - lag_mps))
        tol = p.cross_tolerance_mps + p.cross_tolerance_rel * max(abs(v_roller), abs(d.speed_mps)) + lag_mps
        if diff <= tol:
            return None
        vals = self._drive_vals
        text = f"{v_roller:.3f} m/s by the roller encoder against the drive's {d.speed_mps:.3f} m/s"
        if len(vals) == vals.maxlen and max(vals) == min(vals):
            return Trip(TripKind.IMPLAUSIBLE, "drive", f"drive implausible (frozen): {text}")
        return Trip(TripKind.IMPLAUSIBLE, "roller_encoder", f"roller_encoder implausible: {text}", ("drive",))

    def _valve_frozen(self, r: RigReadings) -> Trip | None:
        v = r.valve
        if v.frames == self._valve_frames:
            return None
        self._valve_frames = v.frames
        p = self.p
        if p.stuck_valve_frames <= 0 or not v.pressure_bar > p.stuck_valve_min_bar:
            self._valve_same = 0
        elif v.pressure_bar == self._valve_last:
            self._valve_same += 1
            if self._valve_same >= p.stuck_valve_frames:
                return Trip(
                    TripKind.IMPLAUSIBLE,
                    "valve",
                    f"valve pressure frozen: {v.pressure_bar:.3f} bar for {self._valve_same} frames",
                )
        else:
            self._valve_same = 0
        self._valve_last = v.pressure_bar
        return None

    def _wheel_follow(self, r: RigReadings, v_roller: float, t_s: float, braking: bool) -> Trip | None:
        """With the brake released the roller drives the wheel: a wheel read standing for
        ``unbraked_follow_limit_s`` while the roller turns is not seen (its encoder frozen or dead: a count frozen at
        standstill in pre-flight read 0 through the whole spin-up, and the wheel-lock check, which runs only
        while braking, found it one second into the brake) or does not turn (no contact, a seized bearing)."""
        p = self.p
        v_wheel = r.wheel.speed_mps
        apart = (
            not braking
            and p.unbraked_follow_limit_s > 0.0
            and r.valve.pressure_bar < p.unbraked_vented_bar
            and v_roller > p.lock_min_speed_mps
            and abs(v_wheel) < p.unbraked_still_mps
        )
        if not apart:
            self._follow_since = None
            return None
        if self._follow_since is None:
            self._follow_since = t_s
        if t_s - self._follow_since >= p.unbraked_follow_limit_s:
            return Trip(
                TripKind.IMPLAUSIBLE,
                "wheel_encoder",
                f"wheel_encoder implausible: {v_wheel:.2f} m/s with the brake released while the roller turns at "
                f"{v_roller:.2f} m/s (the roller drives the wheel: its encoder frozen or dead, or it does not turn)",
            )
        return None

    def _wheel_lock(self, r: RigReadings, v_roller: float, t_s: float, braking: bool) -> Trip | None:
        p = self.p
        v_wheel = r.wheel.speed_mps
        locked = (
            braking
            and math.isfinite(v_wheel)
            and math.isfinite(v_roller)
            and v_roller > p.lock_min_speed_mps
            and abs(v_wheel) < p.lock_ratio * v_roller
        )
        if not locked:
            self._lock_since = None
            return None
        if self._lock_since is None:
            self._lock_since = t_s
        held = t_s - self._lock_since
        self.wheel_lock_s = max(self.wheel_lock_s, held)
        if held >= p.wheel_lock_limit_s:
            return Trip(
                TripKind.WHEEL_LOCK,
                "wheel_encoder",
                f"wheel locked for {held:.2f} s (limit {p.wheel_lock_limit_s:g} s)",
            )
        return None

    def _force(self, r: RigReadings) -> Trip | None:
        """Force beam, per new frame: frozen (``force_frozen_frames`` identical raw values: a live amplifier
        shows its noise), and reversals — a change above ``force_jump_n`` (+ 6 × the amplifier's difference
        noise) followed within ``force_reversal_frames`` by one the other way. The brake force moves with the
        pressure (slowly, through the valve) and steps once where the pads stick or slip again (a wheel that
        locks or rolls again), but it cannot step there and back within a few milliseconds: reversing needs
        the valve's dead time and lag. A spike or a noise burst does exactly that."""
        f = r.force
        if self._force_frames < 0 or f.frames < self._force_frames:
            self._force_frames = f.frames
            return None
        if f.frames == self._force_frames:
            return None
        one_frame = f.frames == self._force_frames + 1 and not f.counter_error
        self._force_frames = f.frames
        p = self.p
        n_frozen = self.force_frozen_frames
        p_now = r.valve.pressure_bar
        if n_frozen > 0:
            if f.raw_counts == self._force_raw:
                self._force_same += 1
                if not self._force_ideal and self._force_same + 1 >= n_frozen:
                    return Trip(
                        TripKind.IMPLAUSIBLE,
                        "force_beam",
                        f"force_beam frozen: raw value {f.raw_counts} in {self._force_same + 1} frames in a row",
                    )
                if (
                    self._force_ideal
                    and not r.valve.stale
                    and p_now >= p.valve_min_bar
                    and r.wheel.valid
                    and r.wheel.speed_mps > FORCE_SLIDING_MPS
                ):
                    # the pads are in contact and slide: their force follows the pressure
                    lo, hi = self._force_run_p
                    lo, hi = min(lo, p_now), max(hi, p_now)
                    self._force_run_p = (lo, hi)
                    if self._force_same + 1 >= FORCE_IDEAL_FROZEN_FRAMES and hi - lo > p.valve_noise_bar:
                        # a noiseless beam: a raw value that stays bit-identical while the pressure on
                        # sliding pads moved (by more than its sensor's noise) is frozen
                        return Trip(
                            TripKind.IMPLAUSIBLE,
                            "force_beam",
                            f"force_beam frozen: raw value {f.raw_counts} in {self._force_same + 1} frames in "
                            f"a row while the pressure moved {lo:.2f} … {hi:.2f} bar on a turning wheel",
                        )
            else:
                self._force_same = 0
                self._force_run_p = (math.inf, -math.inf)
        self._force_raw = f.raw_counts
        last = self._force_last_n
        self._force_last_n = f.force_n
        w = r.wheel
        wheel_before = self._force_last_wheel_mps
        wheel_now = self._force_last_wheel_mps = (
            w.speed_mps if w.valid and not w.stale and w.speed_mps > 0.0 else 0.0
        )
        if last is None or not (math.isfinite(last) and math.isfinite(f.force_n)):
            return None
        jump = f.force_n - last
        limit = self._force_jump_limit_n
        jumps = self._force_jumps
        self._force_jumped = abs(jump) > limit
        while jumps and f.frames - jumps[0][0] > p.force_reversal_frames:
            jumps.popleft()
        if abs(jump) > limit:
            for _, earlier in jumps:
                if earlier * jump < 0.0:
                    return Trip(
                        TripKind.IMPLAUSIBLE,
                        "force_beam",
                        f"force_beam implausible: {earlier:+.0f} N then {jump:+.0f} N within "
                        f"{p.force_reversal_frames} frames (the brake cannot reverse that fast)",
                    )
            if (
                one_frame
                and self._force_step is None
                and wheel_now > FORCE_NO_STICK_MPS
                and wheel_before > FORCE_NO_STICK_MPS
            ):
                # the one step a brake force makes beyond the pressure's rate is where the pads stick or slip
                # again; on a wheel that turned fast at both frames there is none — unless the caliper's
                # pressure itself stepped (a stuck or failing valve: the valve's checks judge that), which its
                # reading shows within ``_force_step_frames``
                self._force_step = (f.frames, jump, p_now)
            jumps.append((f.frames, jump))
        step = self._force_step
        if step is not None and f.frames - step[0] >= self._force_step_frames:
            self._force_step = None
            moved = p_now - step[2]
            # explained where the pressure moved the same way by what could make the step beyond the limit
            if not (
                moved * step[1] > 0.0
                and abs(moved) * p.brake_force_per_bar_n >= abs(step[1]) - self._force_jump_limit_n
            ):
                return Trip(
                    TripKind.IMPLAUSIBLE,
                    "force_beam",
                    f"force_beam implausible: {step[1]:+.0f} N in one frame on a wheel turning above "
                    f"{FORCE_NO_STICK_MPS:g} m/s, the pressure {step[2]:.2f} → {p_now:.2f} bar (it can change "
                    f"the force by {self._force_jump_limit_n:.0f} N a frame)",
                )
        if f.force_n < -self._force_margin_n:
            return Trip(
                TripKind.IMPLAUSIBLE,
                "force_beam",
                f"force_beam implausible: {f.force_n:.0f} N (a brake force is never negative)",
            )
        return None

    def _tracking(self, r: RigReadings, t_s: float) -> Trip | None:
        """Each new valve reading against the healthy-valve envelope (``_ValveEnvelope``) of the set-points
        actually sent; with the e-stop chain's exhaust possibly open the pressure may fall to 0 at any time."""
        expected = self._expected_pressure(t_s)[0]
        v = r.valve
        if v.frames == self._track_frames:
            return None
        self._track_frames = v.frames
        p = self.p
        low, high = self._envelope.bounds(t_s, p.cycle_s)
        sf = r.safety
        if sf.exhaust_open or sf.estop or sf.stale:
            low = 0.0
        meas = v.pressure_bar
        margin = p.tracking_error_bar
        if not math.isfinite(meas) or meas < low - margin or meas > high + margin:
            self._track_bad += 1
            if self._track_bad >= p.tracking_frames:
                return Trip(
                    TripKind.VALVE,
                    "valve",
                    f"valve not tracking: measured {meas:.2f} bar, expected {expected:.2f} bar (a healthy "
                    f"valve: {low:.2f}–{high:.2f}) in {self._track_bad} readings",
                )
        else:
            self._track_bad = 0
        return None
