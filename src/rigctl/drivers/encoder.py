"""Incremental encoders (wheelset ``WHEEL_ENC`` and roller ``ROLLER_ENC``): angle and robust speed.

Each frame carries a 32-bit count latched at a node timestamp (µs, 24 bits), so speed is Δcount/Δt_node and
bus jitter does not enter it. Both wrap: differences are taken modulo 2^32 and 2^24.

Speed estimator (adaptive window, "minimum counts or maximum time"): over the newest frames, take the
shortest window that is at least ``min_window_s`` long and holds at least ``min_counts`` counts, or
``max_window_s`` if none does; ω = 2π·Δcount / (cpr·Δt), and |ω| is capped by one count over the time since
the count last changed (an upper bound that never binds while the count moves, so a wheel that locks reads
below 1 count/ms one frame later instead of decaying over the window). At speed the window is ``min_window_s`` (4 ms):
latency ≈ half the window, and quantisation noise ≈ 0.41 count over the window's counts (the difference of
two uniform latch errors), 0.015 % at 6.2 m/s on the wheel. At low speed the window grows until it holds
``min_counts``, so relative noise stays ≤ 1/(√6·min_counts); no count change over ``max_window_s`` is 0
(standstill is detected within ``max_window_s``). Speed is computed once per ``reading()``, not per frame, and
only when a frame came since the last one: a cycle without a new frame returns the previous reading object
(only its staleness is re-judged), so treat readings as read-only.
A count jump faster than ``max_speed_radps`` (node reboot) or a node clock jump restarts the history; the
angle stays continuous across it (bridged with the last speed over the frame gap).

Per frame the driver also measures the shaft's acceleration from the last three counts (the second difference
over the node's own frame times) beyond what whole-count quantisation and the interpolator can produce
(:data:`QUANT_COUNTS` counts per frame speed), and reports its peak since the last reading
(``accel_peak_mps2``, at the shaft's rolling radius): a shaft cannot change speed faster than its torques allow, so a count that jumps
(a spike) or jitters (a noise burst) shows here at the first frame, long before the smoothed speed estimate
moves. The watchdog judges it against the rig's physics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import itemgetter
from typing import Any

import can
from cantools.database.can import Database

from rigctl.base.slots import plain_slots
from rigctl.can.config import EncoderEstimatorConfig
from rigctl.can.dbc import counts_per_rev
from rigctl.can.limits import DEFAULT_STALE_FACTOR
from rigctl.can.validate import RxChannel
from rigctl.drivers.device import SingleMessageDevice

_TWO_PI = 2.0 * math.pi
_NO_FLAGS = (False, False, False)
"""``IncrementalEncoder._flags`` with no status bit set (tests/drivers/test_encoder_driver.py)."""
_C_MOD = 1 << 32
_C_HALF = 1 << 31
_T_MOD = 1 << 24
QUANT_COUNTS = 5.0
"""Counts a frame-to-frame speed difference may be off by quantisation alone: each frame speed is a difference
of two floored counts (±1 count), so their difference is off by up to ±2 counts, plus the sin/cos interpolator's
position error (a few tenths of a count rms: 3 × its second difference's spread)."""


@dataclass(slots=True)
class EncoderReading:
    t_s: float
    """Caller's clock when the last accepted frame was read (NaN before the first)."""
    count: int
    """Last raw count (wrapping)."""
    angle_rad: float
    """Angle since the first frame, unwrapped (continuous across count wrap and node restarts)."""
    omega_radps: float
    """Estimated angular speed (signed; NaN when not yet known)."""
    speed_mps: float
    """Surface speed of the shaft's rolling radius, ω·r (signed; NaN when not yet known): the one place an
    angular speed becomes m/s — the estimator, watchdogs, safe state, check and reset all read this."""
    distance_m: float
    """Surface distance since the first frame, ``angle_rad`` · r: exact to one count over any interval, so
    a mean speed over a window (Δdistance/Δ``node_t_s``) is far finer than one reading's ``speed_mps``."""
    node_t_s: float
    """The node's latch time of the newest count (its own clock, unwrapped, s): the time base of
    ``distance_m`` (free of bus and scheduling jitter)."""
    direction: int
    """+1 forward, -1 reverse, 0 standstill (from the estimate)."""
    window_s: float
    """Estimator window used (latency ≈ half of it)."""
    valid: bool
    """Fresh, accepted, no fault bit, speed known."""
    stale: bool
    signal_fault: bool
    count_error: bool
    overspeed: bool
    counter_error: bool
    """The last frame's counter was not previous + 1 (lost frames or a node reboot)."""
    counter_fault: bool
    """``RxChannel.counter_fault`` (counters enforced): the reading is not ``valid`` while it holds."""
    frames: int
    errors: int
    """Frames rejected so far (DLC, range, repeated counter, decode)."""
    counter_errors: int
    resets: int
    """Times the speed history restarted (implausible count or clock jump)."""
    accel_peak_mps2: float = 0.0
    """Largest frame-to-frame surface acceleration beyond quantisation (:data:`QUANT_COUNTS`) among the
    frames since the previous reading, m/s² (0 when every frame was consistent with a smooth motion)."""


_FAST_READING = plain_slots(EncoderReading)
"""``EncoderReading`` is a plain slots class (pure Python; a compiled build's is native):
``IncrementalEncoder.reading`` builds it by ``object.__new__`` and a slot store per field, not the dataclass's
``__init__`` (~1k instructions less a reading, 1.5 a cycle). ``tests/drivers/test_fast_readings.py`` holds
the two builds equal."""
_new: Any = object.__new__


class IncrementalEncoder(SingleMessageDevice):
    """Driver of one encoder node. ``handle`` per frame (cheap); ``reading`` once per cycle."""

    def __init__(
        self,
        db: Database,
        message_name: str,
        *,
        radius_m: float,
        cfg: EncoderEstimatorConfig | None = None,
        stale_factor: float = DEFAULT_STALE_FACTOR,
        accel_change_check: bool = False,
    ) -> None:
        """``accel_change_check``: also hold the frame-to-frame change of the acceleration to the limit (the
        third difference, see ``handle``): true of a shaft whose torques cannot step by more than their whole
        range within a frame — the wheelset's (brake through the valve's lag, creep force) — and not asserted
        of the roller's, whose drive may reverse its torque within a frame on a stiff current loop."""
        self._accel_change_check = accel_change_check
        if not (math.isfinite(radius_m) and radius_m > 0.0):
            raise ValueError(f"{message_name}: rolling radius must be > 0 m, got {radius_m!r}")
        self.radius_m = radius_m
        """Rolling radius of the shaft this encoder sits on (the rig config's geometry)."""
        self.cfg = cfg = cfg or EncoderEstimatorConfig()
        self._min_window_s = cfg.min_window_s
        self._max_window_s = cfg.max_window_s
        self._min_counts = cfg.min_counts
        self.rx = RxChannel(db.get_message_by_name(message_name), stale_factor=stale_factor)
        self._pick = itemgetter(
            *self.rx.indices("Count", "TimestampUs", "SignalFault", "CountError", "Overspeed")
        )
        self.counts_per_rev = counts_per_rev(db, message_name)
        self._rad_per_count = _TWO_PI / self.counts_per_rev
        self._max_counts_per_s = self.cfg.max_speed_radps / self._rad_per_count
        n = math.ceil(self.cfg.max_window_s / self.rx.cycle_s) + 3
        self._t: list[float] = [0.0] * n  # node time, s, unwrapped
        self._c: list[int] = [0] * n  # count, unwrapped
        self._n = n
        self._head = -1  # index of the newest sample
        self._size = 0
        self._raw_count = 0
        self._raw_ts = 0
        self._count0: int | None = None
        self._unwrapped = 0
        self._node_t_s = 0.0
        self._last_arrival_s = math.nan
        self._t_change_s = 0.0
        self._same = 0
        """How many of the newest samples hold the newest count (the count has not changed since)."""
        self._flags = (False, False, False)
        self._v_prev_cps = math.nan
        """Count rate of the previous frame (counts/s; NaN after a restart)."""
        self._dt_prev_s = 0.0
        self._a_prev_cps2 = math.nan
        """Count acceleration of the previous frame (counts/s², the second difference; NaN after a restart)."""
        self._q_prev_cps2 = 0.0
        """Its quantisation allowance (counts/s²)."""
        self._accel_peak = 0.0
        self.resets = 0
        self._cached: EncoderReading | None = None
        self._cached_frames = -1

    def handle(self, msg: can.Message, now_s: float) -> None:
        v = self.rx.accept_fast(msg, now_s)
        if v is None:
            return
        count, ts, sf, ce, ov = self._pick(v)
        count = int(count)
        ts = int(ts)
        # the status bits (all clear on nearly every frame: one shared tuple, not three bool() calls)
        self._flags = _NO_FLAGS if not (sf or ce or ov) else (bool(sf), bool(ce), bool(ov))
        if self._count0 is None:
            self._count0 = count
            self._restart(count, ts, now_s, first=True)
            return
        dc = ((count - self._raw_count + _C_HALF) % _C_MOD) - _C_HALF
        dt_s = ((ts - self._raw_ts) % _T_MOD) * 1e-6
        arrival_dt = now_s - self._last_arrival_s
        plausible = (
            (dt_s > 0.0 or dc == 0)
            and abs(dc) <= self._max_counts_per_s * (1e-6 if dt_s < 1e-6 else dt_s) + 2  # max(dt_s, 1e-6)
            and abs(dt_s - arrival_dt) < 1.0
        )
        if not plausible:
            self._restart(count, ts, now_s, first=False)
            return
        self._unwrapped = c = self._unwrapped + dc
        self._node_t_s = t_s = self._node_t_s + dt_s
        self._raw_count = count
        self._raw_ts = ts
        self._last_arrival_s = now_s
        if dt_s == 0.0:
            return
        v_cps = dc / dt_s
        v_prev = self._v_prev_cps
        if v_prev == v_prev:  # not NaN: a frame before this one since the last restart
            dt_prev = self._dt_prev_s
            quant = QUANT_COUNTS / (dt_s if dt_s < dt_prev else dt_prev)
            dv = v_cps - v_prev
            excess = (dv if dv >= 0.0 else -dv) - quant
            dt_mid = 0.5 * (dt_s + dt_prev)
            if excess > 0.0:
                a = excess * self._rad_per_count / dt_mid
                if a > self._accel_peak:
                    self._accel_peak = a
            if self._accel_change_check:
                # The acceleration's own change between frames (the third difference) is held to the same
                # limit: no torque on the wheelset steps by more than the whole range of its torques within
                # a frame (the brake's follows the valve's lag; the creep force can drop at once, a lock
                # stops the wheel at once, each by at most the limit). A noise burst makes the acceleration
                # swing sign frame after frame: its third difference is ~1.8x its second, so it is seen a
                # frame or two sooner at a heavy axle's wider limit (σ 50 counts at 22.5 t: 1 cell in 10 was
                # seen 7 frames late before; tests/drivers/test_encoder_driver.py).
                a_cps2 = dv / dt_mid
                q_cps2 = quant / dt_mid
                a_prev = self._a_prev_cps2
                if a_prev == a_prev:
                    da = a_cps2 - a_prev
                    jerk_excess = (da if da >= 0.0 else -da) - q_cps2 - self._q_prev_cps2
                    if jerk_excess > 0.0:
                        a = jerk_excess * self._rad_per_count
                        if a > self._accel_peak:
                            self._accel_peak = a
                self._a_prev_cps2 = a_cps2
                self._q_prev_cps2 = q_cps2
        self._v_prev_cps = v_cps
        self._dt_prev_s = dt_s
        if dc != 0:
            self._t_change_s = t_s
            self._same = 1
        else:
            self._same += 1
        # _push, inlined (once per frame)
        h = self._head + 1
        if h == self._n:
            h = 0
        self._t[h] = t_s
        self._c[h] = c
        self._head = h
        if self._size < self._n:
            self._size += 1

    def _restart(self, count: int, ts: int, now_s: float, *, first: bool) -> None:
        if not first:
            self.resets += 1
            # bridge the angle over the unknown jump with the last speed (the count itself restarted)
            omega, _ = self.estimate()
            gap_s = now_s - self._last_arrival_s
            if omega == omega and gap_s == gap_s and 0.0 < gap_s < 1.0:
                bridge = round(omega * gap_s / self._rad_per_count)
                self._unwrapped += bridge
                self._node_t_s += gap_s
        self._raw_count = count
        self._raw_ts = ts
        self._last_arrival_s = now_s
        self._size = 0
        self._head = -1
        self._t_change_s = self._node_t_s
        self._same = 1
        self._v_prev_cps = math.nan
        self._a_prev_cps2 = math.nan
        self._push(self._node_t_s, self._unwrapped)

    def _push(self, t_s: float, c: int) -> None:
        h = (self._head + 1) % self._n
        self._t[h] = t_s
        self._c[h] = c
        self._head = h
        if self._size < self._n:
            self._size += 1

    def estimate(self) -> tuple[float, float]:
        """(ω rad/s, window s) from the history; (NaN, 0) with fewer than two samples.

        The window search walks back from the newest sample to the first one that ends the window. At
        standstill or creeping speed that walk would span the whole ``max_window_s`` (100 samples) every
        cycle, so the stretch of newest samples that all hold the newest count (``_same``: since the last
        count change) is skipped in one step — no sample in it can satisfy ``min_counts`` — or, when the
        ``max_window_s`` limit falls inside it, found by bisection (node times only grow along the history).
        Same result as the plain walk (``tests/drivers/test_encoder_driver.py`` checks it on random runs).
        """
        size = self._size
        if size < 2:
            return math.nan, 0.0
        t, c, n = self._t, self._c, self._n
        h = self._head
        tn, cn = t[h], c[h]
        max_w, min_w, min_c = self._max_window_s, self._min_window_s, self._min_counts
        dt = 0.0
        dc = 0
        start = 1
        same = self._same if self._same < size else size
        if same > 1 and min_c > 0:
            j = h - (same - 1)
            if j < 0:
                j += n
            dt = tn - t[j]
            dc = cn - c[j]  # 0
            if dt < max_w:
                start = (
                    same  # samples 1 .. same-1: dt < max_w and |dc| = 0 < min_counts, none ends the window
                )
            else:
                lo, hi = 1, same - 1  # the first i with dt_i >= max_w, dt_hi >= max_w
                while lo < hi:
                    mid = (lo + hi) // 2
                    j = h - mid
                    if j < 0:
                        j += n
                    if tn - t[j] >= max_w:
                        hi = mid
                    else:
                        lo = mid + 1
                j = h - lo
                if j < 0:
                    j += n
                dt = tn - t[j]
                dc = cn - c[j]
                start = size  # found: no walk
        j = h - start + 1
        if j < 0:
            j += n
        for _ in range(start, size):  # newest to oldest: j = h-start, h-start-1, ... (mod n)
            j = j - 1 if j else n - 1
            dt = tn - t[j]
            dc = cn - c[j]
            if dt >= max_w or (dt >= min_w and (dc if dc >= 0 else -dc) >= min_c):
                break
        if dt <= 0.0:
            return math.nan, 0.0
        omega = dc * self._rad_per_count / dt
        since_change = tn - self._t_change_s
        if since_change > 0.0:
            # no count for since_change: |ω| < 1 count / since_change (a locked wheel reads ~0 within ms)
            cap = self._rad_per_count / since_change
            if omega > cap:
                omega = cap
            elif omega < -cap:
                omega = -cap
        return omega, dt

    def reading(self, now_s: float) -> EncoderReading:
        """This cycle's reading; the previous object again when no frame came and staleness is unchanged."""
        rx = self.rx
        st = rx.stats
        stale = rx.is_stale(now_s)
        cached = self._cached
        if cached is not None and self._cached_frames == st.frames and cached.stale == stale:
            return cached
        omega, window = self.estimate()
        sf, ce, ov = self._flags
        known = omega == omega
        angle = self._unwrapped * self._rad_per_count
        radius = self.radius_m
        # the derived fields once, for either build below (the two list the fields, not the rules)
        direction = (1 if omega > 0 else -1 if omega < 0 else 0) if known else 0
        valid = known and not stale and not (sf or ce or ov or rx.counter_fault)
        errors = st.dlc_errors + st.repeated + st.range_errors + st.decode_errors  # RxStats.rejected
        self._cached_frames = st.frames
        if _FAST_READING:  # EncoderReading(...) below, by slot stores in its field order (see _FAST_READING)
            r = _new(EncoderReading)
            r.t_s = st.last_rx_s
            r.count = self._raw_count
            r.angle_rad = angle
            r.omega_radps = omega
            r.speed_mps = omega * radius
            r.distance_m = angle * radius
            r.node_t_s = self._node_t_s
            r.direction = direction
            r.window_s = window
            r.valid = valid
            r.stale = stale
            r.signal_fault = sf
            r.count_error = ce
            r.overspeed = ov
            r.counter_error = rx.counter_jump
            r.counter_fault = rx.counter_fault
            r.frames = st.frames
            r.errors = errors
            r.counter_errors = st.counter_errors
            r.resets = self.resets
            r.accel_peak_mps2 = self._accel_peak * radius
            self._cached = r
            self._accel_peak = 0.0
            return r
        self._cached = r = EncoderReading(  # positionally: 3x cheaper than keywords for this many fields
            st.last_rx_s,  # t_s
            self._raw_count,  # count
            angle,  # angle_rad
            omega,  # omega_radps
            omega * radius,  # speed_mps
            angle * radius,  # distance_m
            self._node_t_s,  # node_t_s
            direction,  # direction
            window,  # window_s
            valid,  # valid
            stale,  # stale
            sf,  # signal_fault
            ce,  # count_error
            ov,  # overspeed
            rx.counter_jump,  # counter_error
            rx.counter_fault,  # counter_fault
            st.frames,  # frames
            errors,  # errors (tests/drivers/test_reading_errors.py)
            st.counter_errors,  # counter_errors
            self.resets,  # resets
            self._accel_peak * radius,  # accel_peak_mps2
        )
        self._accel_peak = 0.0
        return r
