"""Watchdogs: every input, the bus, the e-stop and the loop itself; the first cause found trips the safe state.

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
"""A wheel turning above this surface speed at two force frames in a row cannot have stuck to its pads between
them (at the physics' largest deceleration it needs ~6 ms to stop from here): a force step there is no stick or
slip, so one beyond what the pressure can make in a frame is implausible by itself (``Watchdog._force``)."""

_NO_RUN = (math.inf, -math.inf)
"""``Watchdog._force_run_p`` with no reading in it (one tuple, not a new one per force frame)."""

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
    """First-order lag behind a dead time, fed with the commands actually sent (one per cycle); advanced by
    ``Watchdog._expected_pressure`` (both models in one loop, with one previous time: it runs every
    cycle)."""

    __slots__ = ("dead_s", "i", "p_bar", "tau_s")

    def __init__(self, tau_s: float, dead_s: float) -> None:
        self.tau_s, self.dead_s = tau_s, dead_s
        self.i = 0
        self.p_bar = 0.0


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
        "hi_q",
        "lo_q",
        "max_bar",
        "min_bar",
        "pending",
        "rest",
        "rest_range",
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
        self.alphas: dict[float, tuple[float, ...]] = {}
        """Δt → the bank's lag fractions (in lockstep a run has a few dozen distinct Δt: the cycle times'
        float differences; each is an ``exp`` per lag, kept by Δt as ``_ValveRateCheck._fraction`` does)."""
        self.rest = True
        """Every lag of the bank stands exactly at the target (vented before the first command, and after a
        long hold): a step moves none of them (``y + (u − y)·a`` = ``y``), so it is skipped and the bank's
        range is ``rest_range`` — the same numbers the step would give, without the step."""
        self.rest_range = (0.0, 0.0)
        self.pending: deque[tuple[float, float, float]] = deque()
        """(t, lowest, highest) of the bank at each command, not yet old enough to be in the window."""
        self.lo_q: deque[tuple[float, float, float]] = deque()
        self.hi_q: deque[tuple[float, float, float]] = deque()
        """Monotonic queues of the window's samples (``pending``'s tuples themselves): lo_q increasing lowest
        values (front = the window's lowest), hi_q decreasing highest values (front = the highest)."""

    def note_command(self, t_s: float, cmd_bar: float) -> None:
        """The set-point sent at ``t_s`` (every cycle): advance the bank to ``t_s`` on the previous one, record
        the bank's range there, and take the new target (below the valve's regulating range it vents)."""
        t_last = self.t_last
        if self.t_first is None:
            self.t_first = t_s
        if t_last is not None and not self.rest:  # the bank one step to t_s
            dt = t_s - t_last
            if dt > 0.0:
                alphas = self.alphas.get(dt)
                if alphas is None:
                    alphas = tuple(_lag_fraction(dt, tau) for tau in self.taus)
                    if len(self.alphas) >= 4096:
                        self.alphas.clear()
                    self.alphas[dt] = alphas
                u, y = self.target, self.y
                if len(y) == 9:
                    # hot path (every braking cycle): the nine lags written out, the same ``y + (u − y)·a``
                    # per lag as the loop below, without the loop (a third of its time)
                    y0, y1, y2, y3, y4, y5, y6, y7, y8 = y
                    a0, a1, a2, a3, a4, a5, a6, a7, a8 = alphas
                    self.y = y = [
                        y0 + (u - y0) * a0,
                        y1 + (u - y1) * a1,
                        y2 + (u - y2) * a2,
                        y3 + (u - y3) * a3,
                        y4 + (u - y4) * a4,
                        y5 + (u - y5) * a5,
                        y6 + (u - y6) * a6,
                        y7 + (u - y7) * a7,
                        y8 + (u - y8) * a8,
                    ]
                else:
                    for k, a in enumerate(alphas):
                        y[k] += (u - y[k]) * a
        self.t_last = t_s
        if self.rest:
            lo, hi = self.rest_range
        else:
            # min(y), max(y): ``_min_max`` written out (every braking cycle; its call costs as much as the
            # loop), held to the builtins with the bank by test_watchdog_fast.py's envelope cells
            y = self.y
            lo = hi = y[0]
            for yk in y:
                if yk < lo:
                    lo = yk
                elif yk > hi:
                    hi = yk
            if lo == hi == self.target:  # every lag exactly at the target: no later step moves one
                self.rest = True
                self.rest_range = (lo, hi)
        self.pending.append((t_s, lo, hi))
        if not cmd_bar >= self.min_bar:  # also NaN
            target = 0.0
        else:
            top = self.max_bar
            target = top if top < cmd_bar else cmd_bar  # min(cmd_bar, top), the builtin's rule
        if target != self.target:
            self.rest = False
        self.target = target

    def bounds(self, t_s: float, slack_s: float) -> tuple[float, float]:
        """(lowest, highest) pressure a healthy valve can show in a reading judged at ``t_s``: the bank's range
        over [t − age − d₂, t − d₁], each edge widened by ``slack_s`` (one sample spacing: the response between
        two samples lies between them)."""
        end = t_s - self.d_fast + slack_s
        start = t_s - self.age_s - self.d_slow - slack_s
        pend, lo_q, hi_q = self.pending, self.lo_q, self.hi_q
        while pend and pend[0][0] <= end:
            sample = pend.popleft()  # (t, lowest, highest): the one tuple goes into both queues
            lo = sample[1]
            while lo_q and lo_q[-1][1] >= lo:
                lo_q.pop()
            lo_q.append(sample)
            hi = sample[2]
            while hi_q and hi_q[-1][2] <= hi:
                hi_q.pop()
            hi_q.append(sample)
        while lo_q and lo_q[0][0] < start:
            lo_q.popleft()
        while hi_q and hi_q[0][0] < start:
            hi_q.popleft()
        lo = lo_q[0][1] if lo_q else math.inf
        hi = hi_q[0][2] if hi_q else -math.inf
        # Candidates beyond the window's samples, rare (the first 30 ms, a dead time under a cycle): without
        # one, the range is the samples' (``min(x, inf)`` is x and ``max(x, -inf)`` is x for every x, NaN
        # included: the builtins keep the first unless a later one is smaller/larger)
        if self.t_last is not None and end > self.t_last:
            # the window reaches past the last command (a dead time shorter than a cycle): the bank now too
            dt = t_s - self.t_last
            now = [
                yk + (self.target - yk) * _lag_fraction(dt, tau)
                for yk, tau in zip(self.y, self.taus, strict=False)
            ]
            cand_lo, cand_hi = min(now), max(now)
            if self.t_first is not None and start < self.t_first:
                cand_lo, cand_hi = min(cand_lo, 0.0), max(cand_hi, 0.0)  # vented before the first command
            lo, hi = min(lo, cand_lo), max(hi, cand_hi)
        elif self.t_first is not None and start < self.t_first:
            lo, hi = min(lo, 0.0), max(hi, 0.0)  # vented before the first command (``min(inf, 0.0)`` is 0.0)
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
        the shortest lag's set-points, see ``_judge``); a reading inside it cannot trip any lag;
      * that band's inputs without a scan (seventh speed pass; ``test_valve_rate_fast.py`` holds them to
        ``min``/``max`` of the plain windows): the stored readings' lowest and highest as sliding extremes
        (monotonic queues, kept by ``check``), and the shortest lag's set-points as one value where they all lie in
        the run of equal set-points the newest belongs to (``_cmd_run_from``: a held set-point — vented
        through spin-up and settle, a held brake). Only their values enter the band (no text), so which of
        equal values (0.0 or -0.0) stands for them cannot matter: ``±0 ∓ slack`` is the same float."""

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
        self._hist_len = max(self.LAGS) + 1
        self._age_s = 0.001 + p.reading_delay_s
        """A reading's age when judged: one cycle at most, and its delay."""
        self._lags_up_to = tuple(
            tuple(lag for lag in self.LAGS if lag <= n) for n in range(max(self.LAGS) + 2)
        )
        """The lags a history of n readings has (n up to ``hist``'s length), in order, for ``_judge``."""
        """(t, reading, frame counter, absolute index of the last set-point at or before the reading's
        window start − 1 … see ``check``) of the last readings."""
        self._p_n = 0
        """Readings stored so far (the sequence numbers of ``_p_lo_q``/``_p_hi_q``)."""
        self._p_lo_q: deque[tuple[int, float]] = deque()
        self._p_hi_q: deque[tuple[int, float]] = deque()
        """The readings of ``hist`` (their lowest and highest bound every lag's band) as sliding extremes:
        (sequence number, reading), ``_p_lo_q`` increasing (its first = the lowest of ``hist``'s readings),
        ``_p_hi_q`` decreasing (its first = the highest)."""
        self._cmd_run_from = 0
        """Absolute index of the first set-point of the newest run of equal ones (every set-point from there
        on equals the newest, ``==``)."""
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
        self._p_lo_q.clear()
        self._p_hi_q.clear()

    def note_command(self, t_s: float, pressure_cmd_bar: float) -> None:
        """The set-point actually framed this cycle, and when."""
        ct, cp = self.cmd_t, self.cmd_p
        if not self._plain and (
            not t_s > self._a_last  # also NaN
            or (ct and not t_s >= ct[-1])
            or not math.isfinite(pressure_cmd_bar)
        ):
            self._plain = True
        if not cp or pressure_cmd_bar != cp[-1]:
            self._cmd_run_from = len(cp) + self._cmd_base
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
        # the reading stored (written here, not in a method of its own: once per valve frame). Its window
        # starts at the last set-point at or before ``a``; every set-point commanded after this one comes
        # later than ``a`` (``note_command`` watches), so that index never moves (dropping the list's front
        # only shifts it, and where it fell off the front the start is the list's first set-point, as
        # ``max(… - base, 0)`` gives)
        a = t_s - self._age_s - self.dead_slow
        j = bisect.bisect_right(self.cmd_t, a) - 1 + self._cmd_base
        hist.append((t_s, p_bar, frames, j))
        # the sliding extremes of the readings ``hist`` keeps (its last ``maxlen``)
        n = self._p_n
        self._p_n = n + 1
        old = n - self._hist_len  # this reading's and later numbers are in; ``old`` and earlier out
        lo_q, hi_q = self._p_lo_q, self._p_hi_q
        entry = (n, p_bar)  # one tuple in both queues
        while lo_q and lo_q[-1][1] >= p_bar:
            lo_q.pop()
        lo_q.append(entry)
        while lo_q[0][0] <= old:
            lo_q.popleft()
        while hi_q and hi_q[-1][1] <= p_bar:
            hi_q.pop()
        hi_q.append(entry)
        while hi_q[0][0] <= old:
            hi_q.popleft()
        self._a_last = a
        return out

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
            if i1 + base >= self._cmd_run_from:  # all in the newest run of equal set-points
                w_lo = w_hi = cmd_p[-1]
            else:
                w_lo, w_hi = _min_max(cmd_p[i1:i_end])
            if v_max < w_hi:
                w_hi = v_max
            p_lo, p_hi = self._p_lo_q[0][1], self._p_hi_q[0][1]  # min(), max() of the stored readings
            up = p_lo if p_lo < w_hi else w_hi
            down = p_hi if exhaust_possible or p_hi > w_lo else w_lo
            if exhaust_possible and down < 0.0:
                down = 0.0
            # the slack only where the band without it holds the reading: the slack (> 0) narrows the band,
            # and the roundings keep that order (``up - slack + margin`` ≤ ``up + margin``, ``down + slack -
            # margin`` ≥ ``down - margin``), so a reading outside the wider band is outside the narrower
            if p_bar <= up + margin and p_bar >= down - margin:
                a, b, c, d = abs(p_lo), abs(p_hi), abs(w_lo), abs(w_hi)
                if b > a:  # max(a, b, c, d), the builtin's rule (a later one replaces only if ``>``)
                    a = b
                if c > a:
                    a = c
                if d > a:
                    a = d
                slack = 1e-9 * (1.0 + a)
                if p_bar <= up - slack + margin and p_bar >= down + slack - margin:
                    return None
        vf = pp.valve_frame_s
        fractions = self._fractions
        run_i0 = -1  # the running window [run_i0, i_end) and its lowest/highest set-point
        r_lo = r_hi = r_hc = 0.0  # r_hc: r_hi clamped to the valve's top
        for lag in self._lags_up_to[n]:  # the lags up to n, in order (``if lag > n: break`` of the loop)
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
                        s_lo, s_hi = _min_max(cmd_p[i0:run_i0])
                        if s_lo <= r_lo:  # min() of the whole window keeps the first of equals
                            r_lo = s_lo
                        if s_hi >= r_hi:
                            r_hi = s_hi
                            r_hc = v_max if v_max < s_hi else s_hi
                        run_i0 = i0
                else:
                    r_lo, r_hi = _min_max(cmd_p[i0:i_end])
                    r_hc = v_max if v_max < r_hi else r_hi
                    run_i0 = i0
                t_lo, t_hi = r_lo, r_hc
            else:
                # one set-point, or nothing commanded yet: vented
                t_lo = t_hi = cmd_p[i0] if i0 < len(cmd_p) else 0.0
                if v_max < t_hi:
                    t_hi = v_max
            # ``_fraction``'s own look-up, its call only on a miss
            ef, es, ex = fractions.get(dt) or self._fraction(dt)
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


def _min_max(xs: list[float]) -> tuple[float, float]:
    """``(min(xs), max(xs))`` of a non-empty list, by the builtins' own rule (a later item replaces the lowest
    only if ``<`` it, the highest only if ``>``: the first of equals, NaN where the first is NaN) in float
    compares: cheaper than the two generic calls on the few set-points of a window. An item below the lowest
    cannot also be above the highest (both start at the first item; a NaN first stays both)."""
    lo = hi = xs[0]
    for x in xs:
        if x < lo:
            lo = x
        elif x > hi:
            hi = x
    return lo, hi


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
        self._min_dt_s = p.min_dt_s
        self._max_accel = p.max_accel_mps2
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
        dt = t_s - self._t
        if self._min_dt_s > dt:  # max(dt, min_dt_s), the builtin's rule (NaN stays)
            dt = self._min_dt_s
        accel = (v - self._v) / dt
        self._v, self._t = v, t_s
        lim = self._max_accel
        if accel > lim or accel < -lim:  # abs(accel) > lim without the call (NaN: neither)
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
        self._unknown_win = 0
        """The sum of ``_unknown_hist``'s counts."""
        self._tx_full = 0
        self._tx_fail_run = 0
        self._cmd_hist: list[tuple[float, float]] = []
        tau, dead = p.valve_time_constant_s, p.valve_dead_time_s
        self._models = (_ValveModel(tau, dead), _ValveModel(0.5 * tau, 0.5 * dead))
        """The nominal valve and the fast one (``_expected_pressure``)."""
        self._model_t_prev: float | None = None
        """When both models were last stepped (``_expected_pressure`` steps them together)."""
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
        self._p_recent: deque[list[float]] = deque()
        """The valve readings of the last ``_P_RECENT_S`` (one a cycle): the highest is what the brake force
        may follow. Kept as runs, ``[t of the run's last reading, reading, run's sequence number]``: the cycles
        between two valve frames see the same reading (the same float object), and a reading that ``is`` the
        newest run's, no earlier in time, only moves the run's time on (``_valve_checks``). The window of runs
        gives what the window of readings gave, exactly: it is non-empty at the same cycles (a run leaves from
        the front when its last reading does: its times do not decrease), its newest reading is the newest,
        and its highest the same value of the same run (equal readings of one run are one float)."""
        self._p_recent_top: deque[list[float]] = deque()
        """The runs of ``_p_recent`` no later one exceeds, oldest first: its first holds the highest reading of
        ``_p_recent``, the first of equals (a sliding maximum: no scan of the window every cycle)."""
        self._p_recent_n = 0.0
        """Runs put into ``_p_recent`` so far (a float: it is a field of the runs)."""
        self._p_recent_s = _P_RECENT_S + p.reading_delay_s
        """How far back ``_p_recent`` reaches."""
        self._per_bar_on = p.brake_force_per_bar_n > 0.0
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

    def _expected_pressure(self, t_s: float) -> float:
        """The rig's valve model's pressure now (the tracking trip's "expected"), and the same valve twice as
        fast (dead time and lag), whose pressure is where the valve may be heading (the brake-force check).
        Which pressures a healthy valve can show is the envelope's (``_ValveEnvelope``)."""
        # Hot path (every cycle). Both models are stepped at every call, so they share one previous time and
        # one Δt (each kept its own before, always equal); a step with no Δt (the first call, a time not
        # after the previous one, NaN) leaves the pressure, and its target is then not looked up.
        hist = self._cmd_hist
        n = len(hist)
        t_prev = self._model_t_prev
        self._model_t_prev = t_s
        dt = t_s - t_prev if t_prev is not None else 0.0
        for m in self._models:  # each model one step: the newest set-point past its dead time, its lag
            cutoff = t_s - m.dead_s
            i = m.i
            while i + 1 < n and hist[i + 1][0] <= cutoff:
                i += 1
            m.i = i
            if dt > 0.0:
                target = hist[i][1] if n and hist[i][0] <= cutoff else 0.0
                m.p_bar += dt / (m.tau_s + dt) * (target - m.p_bar)
        nominal = self._models[0].p_bar
        self.p_expected_bar = nominal
        return nominal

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
        self._tx_full = b.tx_buffer_full if b.tx_buffer_full > b.tx_errors else b.tx_errors  # max(), inlined
        if self._tx_fail_run >= self.p.tx_fail_cycles:
            return Trip(TripKind.BUS, "bus", f"bus fault: transmit failing ({b.last_error or 'ENOBUFS'})")
        new = b.unknown_ids - self._unknown
        self._unknown = b.unknown_ids
        hist = self._unknown_hist
        if new > 0:
            hist.append((t_s, new))
            self._unknown_win += new
        while hist and hist[0][0] < t_s - self.p.unknown_id_window_s:
            self._unknown_win -= hist.popleft()[1]
        n_win = self._unknown_win  # the sum of the window's counts, kept as they come and go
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
        skip: frozenset[str] | set[str] = frozenset(),
    ) -> Trip | None:
        """Checks once the manoeuvre runs (after pre-flight): every input fresh, valid and plausible.

        ``skip``: sources already distrusted (the safe state's), whose checks must not mask the others'. The
        checks return the first trip they find, so a dropped drive returned "drive stale" every cycle of the
        safe stop and a valve that then stuck at 6 bar was never reported: the safe state waited its own
        0.25 s vent timeout while the wheel locked (1.1 s at μ0 0.05, 150 km/h)."""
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
                if name in skip:
                    continue
                if rd.counter_fault:
                    return Trip(
                        TripKind.COUNTER, name, f"{name} counter fault: wrong or repeated sequence counters"
                    )
                if rd.stale:
                    return Trip(TripKind.STALE, name, f"{name} stale")
                if not rd.valid:
                    return Trip(TripKind.INVALID, name, f"{name} invalid")
        if r.safety.stale and "safety" not in skip:
            return Trip(TripKind.STALE, "safety", "safety node stale")
        if not r.safety.all_alive:
            dead = [n for n, alive in r.safety.heartbeats.items() if not alive and n not in skip]
            if dead:
                return Trip(TripKind.HEARTBEAT, sorted(dead)[0], f"heartbeat lost: {', '.join(sorted(dead))}")
        if r.drive.fault and "drive" not in skip:
            return Trip(TripKind.DEVICE_FAULT, "drive", "drive fault")
        if r.valve.fault and "valve" not in skip:
            return Trip(TripKind.DEVICE_FAULT, "valve", "valve fault")
        v_roller = r.roller.speed_mps
        if v_roller > self.p.overspeed_mps and "roller_encoder" not in skip:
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
                if a > limit and name not in skip:
                    return Trip(
                        TripKind.IMPLAUSIBLE,
                        name,
                        f"{name} implausible: {a:.0f} m/s² between frames (the rig's physics allows {limit:.0f})",
                    )
        # in the safe state: every check runs, the first trip of a source still trusted counts. The same checks in
        # the same order as the hot path's chain below (which stops at the first trip):
        # test_watchdog_fast.py::test_the_safe_states_check_list_is_the_hot_paths holds the two equal
        if skip:
            for cause in (
                self.wheel.check(w, t_s),
                self.roller.check(rl, t_s),
                # against a roller encoder already blamed the drive's cross-check would blame the drive next
                self._drive_rate(r, v_roller, t_s, roller_accel_mps2, cross="roller_encoder" not in skip),
                self._force(r),
                self._valve_frozen(r),
                # the force/pressure cross-check says nothing once either side is blamed (a beam caught lying
                # would blame the valve next); the valve's own physics check still runs
                self._valve_checks(r, t_s, cross="force_beam" not in skip and "valve" not in skip)
                if pressure_meas_ok
                else None,
                self._wheel_lock(r, v_roller, t_s, braking),
                self._wheel_follow(r, v_roller, t_s, braking),
                self._tracking(r, t_s) if pressure_meas_ok else None,
            ):
                if cause and cause.source not in skip:
                    return cause
            return None
        cause = self.wheel.check(w, t_s) or self.roller.check(rl, t_s)
        if cause:
            return cause
        # Hot path (seventh speed pass): a check whose first lines would return None at once with nothing
        # changed is not called — the drive's and the valve's at a cycle without a new frame of theirs (the
        # drive's every 10 ms, the valve's every 2 ms), the wheel lock's while not braking and no lock runs,
        # the unbraked follow check's while braking and none runs (session 13), and of the tracking check
        # only its first line (the valve models' step) at a cycle without a new valve frame.
        # Each guard is exactly that check's early return (test_watchdog_fast.py: the shadow cells against
        # the reference watchdog and the safe state's list, which calls every check, call for call).
        d_frames = dr.frames
        cause = (
            (
                self._drive_rate(r, v_roller, t_s, roller_accel_mps2)
                if d_frames != self._drive_frames
                or dr.stale
                or d_frames <= 0
                or not math.isfinite(dr.speed_mps)
                else None
            )
            or self._force(r)
            or (self._valve_frozen(r) if va.frames != self._valve_frames else None)
            or (self._valve_checks(r, t_s) if pressure_meas_ok else None)
            or (
                self._wheel_lock(r, v_roller, t_s, braking)
                if braking or self._lock_since is not None
                else None
            )
            or (
                self._wheel_follow(r, v_roller, t_s, braking)
                if not braking or self._follow_since is not None
                else None
            )
        )
        if cause:
            return cause
        if not pressure_meas_ok:
            return None
        if va.frames == self._track_frames:  # ``_tracking`` at a cycle without a new valve frame
            self._expected_pressure(t_s)
            return None
        return self._tracking(r, t_s)

    def _valve_checks(self, r: RigReadings, t_s: float, cross: bool = True) -> Trip | None:
        """The valve's pressure against its physics (``_ValveRateCheck``), and the brake force against the
        pressure: the pads' friction cannot exceed pad μ × the piston force, so a force beam reading more than
        ``brake_force_per_bar_n`` × the highest recent pressure means one of the two lies (both are distrusted;
        the valve's reading is the one the safe stop leans on, so it is the trip's source: the e-stop)."""
        v, sf = r.valve, r.safety
        exhaust = sf.exhaust_open or sf.estop or sf.stale
        vr = self._valve_rate
        if v.frames != vr.frames:  # its first line: no new frame, nothing to judge (every other cycle)
            cause = vr.check(t_s, v.pressure_bar, v.frames, exhaust)
            if cause:
                return cause
        rec = self._p_recent
        top = self._p_recent_top
        x = v.pressure_bar
        if math.isfinite(x):
            last = rec[-1] if rec else None
            if last is not None and x is last[1] and t_s >= last[0]:
                last[0] = t_s  # the same reading again (no new valve frame): the run goes on
            else:
                run = [t_s, x, self._p_recent_n]
                rec.append(run)
                while top and top[-1][1] < x:
                    top.pop()
                top.append(run)
                self._p_recent_n += 1.0
        if rec and rec[0][0] < t_s - self._p_recent_s:
            rec.popleft()
            while rec and rec[0][0] < t_s - self._p_recent_s:
                rec.popleft()
            first = rec[0][2] if rec else self._p_recent_n  # rec is always the newest runs: a suffix of them
            while top and top[0][2] < first:
                top.popleft()
        f = r.force
        if (
            cross
            and rec
            and self._per_bar_on
            # hot path: below what the highest recent reading alone allows, no pressure ahead of it can
            # matter (``allowed`` only grows with ``p_max`` ≥ that reading); a NaN force passes this test
            # and stops at the next
            and not f.force_n
            <= self.p.brake_force_per_bar_n * (0.0 if top[0][1] < 0.0 else top[0][1]) + self._force_margin_n
            and math.isfinite(f.force_n)  # (``0.0 if x < 0.0 else x``: max(x, 0.0), the builtin's rule)
        ):
            p = self.p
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

    def _drive_rate(
        self, r: RigReadings, v_roller: float, t_s: float, a_mps2: float, cross: bool = True
    ) -> Trip | None:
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
            # the two-value max()s of this check written out as the builtin decides (the first unless the
            # second is ``>`` it: the same object, NaN and signed zeros included; a call is ~1.3k instructions)
            dt_t, dt_f = t_s - prev[0], (d.frames - prev[2]) * p.drive_frame_s
            dt = dt_f if dt_f > dt_t else dt_t  # max(dt_t, dt_f)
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
        if not (cross and rl.valid and math.isfinite(v_roller)):
            return None
        diff = abs(v_roller - d.speed_mps)
        lag = p.cross_lag_s + 0.5 * (rl.window_s if math.isfinite(rl.window_s) else 0.0)
        if p.reading_delay_s > 0.0:  # wall clock: either reading may have waited (a frame period, the floor)
            lag += p.drive_frame_s + p.reading_delay_s
        # the roller's acceleration over the encoder's window (its speed is an average over it): the largest
        # of the estimator's and the drive's own frame-to-frame change over the last drive frames
        acc = self._acc_hist
        if prev is not None:
            dt_t, dt_f = t_s - prev[0], p.drive_frame_s
            a_drive = abs(d.speed_mps - prev[1]) / (dt_f if dt_f > dt_t else dt_t)  # max(dt_t, dt_f)
        else:
            a_drive = 0.0
        a_est = abs(a_mps2) if math.isfinite(a_mps2) else 0.0
        acc.append(a_drive if a_drive > a_est else a_est)  # max(a_est, a_drive)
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
        av_r, av_d = abs(v_roller), abs(d.speed_mps)
        tol = p.cross_tolerance_mps + p.cross_tolerance_rel * (av_d if av_d > av_r else av_r) + lag_mps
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
        the valve's dead time and lag. A spike or a noise burst does exactly that. And a step beyond the
        pressure's rate with the wheel turning above ``FORCE_NO_STICK_MPS`` at both frames: no stick or slip
        there, so such a step is implausible without waiting for its reversal."""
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
                self._force_run_p = _NO_RUN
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
        lim = self._force_jump_limit_n
        jumped = self._force_jumped = jump > lim or jump < -lim  # abs(jump) > lim without the call
        jumps = self._force_jumps
        while jumps and f.frames - jumps[0][0] > p.force_reversal_frames:
            jumps.popleft()
        if jumped:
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
        expected = self._expected_pressure(t_s)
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
