"""Watchdogs: every input, the bus, the e-stop and the loop itself; the first cause found trips the safe state.

The drivers already flag each reading ``stale`` (no frame within ``stale_factor`` × its DBC cycle time) or
``invalid`` (DLC, counter, range, node status bits). On top of that this module checks what only makes sense
across signals or over time — plausibility:
  * encoder plausibility: the speed may not change faster than ``max_accel_mps2`` (a spike or a count frozen
    at speed does; a locking wheel, about 100 m/s² here, does not);
  * force beam: a stuck-at value (identical raw ADC counts for ``stuck_force_frames`` frames: a live 24-bit
    amplifier always shows at least 1 LSB of noise) and noise bursts (≥ ``burst_jumps`` frame-to-frame jumps
    above ``burst_jump_n`` within ``burst_window`` frames);
  * valve tracking: the measured pressure departs from what the valve's lag and dead time predict from the
    commands by more than ``tracking_error_bar`` for ``tracking_time_s`` (stuck or slow valve);
  * overspeed, unknown-ID flood, transmit failures, bus-off / bus gone, node heartbeats, e-stop, loop lateness.
Nothing here touches the bus or raises: it returns a :class:`~rigctl.base.trips.Trip` or None.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from rigctl.base.trips import Trip, TripKind
from rigctl.drivers.encoder import EncoderReading
from rigctl.drivers.hardware import RigReadings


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
    burst_jump_n: float = 150.0
    burst_jumps: int = 4
    burst_window: int = 20
    valve_time_constant_s: float = 0.05
    valve_dead_time_s: float = 0.015
    tracking_error_bar: float = 0.5
    """Beyond what a healthy valve (its model at ×0.5 … ×2 speed) can show, by more than this …"""
    tracking_time_s: float = 0.02
    """… for this long = the valve does not follow (stuck, much too slow, vented by something else)."""
    unknown_id_window_s: float = 0.1
    unknown_id_max: int = 20
    """More frames with IDs outside the contract than this within the window = a flood (a stray frame is not)."""
    tx_fail_cycles: int = 3
    wheel_lock_limit_s: float = 1.0
    """The wheel below ``lock_ratio`` × the roller's speed this long while braking = locked: a trip."""
    lock_ratio: float = 0.2
    lock_min_speed_mps: float = 1.0
    cross_tolerance_mps: float = 0.3
    cross_tolerance_rel: float = 0.05
    cross_time_s: float = 0.03
    """Roller encoder and the drive's own speed apart by more than tolerance this long = implausible."""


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
        self._jumps: deque[bool] = deque(maxlen=p.burst_window)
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
        self._track_bad_since: float | None = None
        self.p_expected_bar = 0.0
        self._lock_since: float | None = None
        self.wheel_lock_s = 0.0
        """Longest continuous wheel lock seen so far (trusted encoders only)."""
        self._cross_since: float | None = None
        self._valve_frames = -1
        self._valve_last = math.nan
        self._valve_same = 0

    # ------------------------------------------------------------------ valve model
    def note_command(self, t_s: float, pressure_cmd_bar: float) -> None:
        """Feed the command actually sent this cycle, for the valve-tracking prediction."""
        hist = self._cmd_hist
        hist.append((t_s, pressure_cmd_bar))
        if len(hist) > 8192:  # drop what every model has passed (they only look back by their dead time)
            cut = min(m.i for m in self._models) - 1
            if cut > 0:
                del hist[:cut]
                for m in self._models:
                    m.i -= cut

    def _expected_pressure(self, t_s: float) -> tuple[float, float, float]:
        """(nominal, lowest, highest) pressure a healthy valve can show now: the rig's valve model, and the
        same valve twice as fast and twice as slow (dead time and lag), so that a valve within that spread
        (wear, temperature, a different unit) never trips, and a stuck or much slower one does at once."""
        hist = self._cmd_hist
        nominal, fast, slow = (m.advance(hist, t_s) for m in self._models)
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
        self, r: RigReadings, t_s: float, pressure_meas_ok: bool = True, braking: bool = False
    ) -> Trip | None:
        """Checks once the manoeuvre runs (after pre-flight): every input fresh, valid and plausible."""
        for name, rd in (
            ("wheel_encoder", r.wheel),
            ("roller_encoder", r.roller),
            ("force_beam", r.force),
            ("valve", r.valve),
            ("drive", r.drive),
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
        for chk, rd in ((self.wheel, r.wheel), (self.roller, r.roller)):
            cause = chk.check(rd, t_s)
            if cause:
                return cause
        cause = (
            self._force(r)
            or self._cross_check(r, v_roller, t_s)
            or self._wheel_lock(r, v_roller, t_s, braking)
        )
        if cause:
            return cause
        return self._tracking(r, t_s) if pressure_meas_ok else None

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

    def _cross_check(self, r: RigReadings, v_roller: float, t_s: float) -> Trip | None:
        """Two independent measurements of the roller: its encoder and the drive's own speed."""
        d = r.drive
        if d.stale or d.frames <= 0 or not math.isfinite(d.speed_mps) or not math.isfinite(v_roller):
            self._cross_since = None
            return None
        p = self.p
        diff = abs(v_roller - d.speed_mps)
        if diff <= p.cross_tolerance_mps + p.cross_tolerance_rel * max(abs(v_roller), abs(d.speed_mps)):
            self._cross_since = None
            return None
        if self._cross_since is None:
            self._cross_since = t_s
        if t_s - self._cross_since < p.cross_time_s:
            return None
        # Which one is wrong? A roller cannot change speed faster than the drive's torque and the brake allow;
        # the source that stopped changing while the other moves is the frozen one. Without more, blame the
        # encoder (the drive's speed comes from its own motor encoder through the gearbox, independently).
        return Trip(
            TripKind.IMPLAUSIBLE,
            "roller_encoder",
            f"roller_encoder implausible: {v_roller:.2f} m/s against the drive's {d.speed_mps:.2f} m/s",
        )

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
        f = r.force
        if self._force_frames < 0 or f.frames < self._force_frames:
            self._force_frames = f.frames
            return None
        if f.frames == self._force_frames:
            return None
        self._force_frames = f.frames
        p = self.p
        if p.stuck_force_frames > 0:
            if f.raw_counts == self._force_raw:
                self._force_same += 1
                if self._force_same >= p.stuck_force_frames:
                    return Trip(
                        TripKind.IMPLAUSIBLE,
                        "force_beam",
                        f"force_beam frozen: raw value {f.raw_counts} for {self._force_same} frames",
                    )
            else:
                self._force_same = 0
        self._force_raw = f.raw_counts
        if self._force_last_n is not None:
            self._jumps.append(abs(f.force_n - self._force_last_n) > p.burst_jump_n)
            if sum(self._jumps) >= p.burst_jumps:
                return Trip(
                    TripKind.IMPLAUSIBLE,
                    "force_beam",
                    f"force_beam implausible: {sum(self._jumps)} jumps > {p.burst_jump_n:g} N in {len(self._jumps)} frames",
                )
        self._force_last_n = f.force_n
        return None

    def _tracking(self, r: RigReadings, t_s: float) -> Trip | None:
        expected, low, high = self._expected_pressure(t_s)
        meas = r.valve.pressure_bar
        margin = self.p.tracking_error_bar
        if not math.isfinite(meas) or meas < low - margin or meas > high + margin:
            if self._track_bad_since is None:
                self._track_bad_since = t_s
            if t_s - self._track_bad_since >= self.p.tracking_time_s:
                return Trip(
                    TripKind.VALVE,
                    "valve",
                    f"valve not tracking: measured {meas:.2f} bar, expected {expected:.2f} bar "
                    f"(a healthy valve: {low:.2f}–{high:.2f}) for {t_s - self._track_bad_since:.3f} s",
                )
        else:
            self._track_bad_since = None
        return None
