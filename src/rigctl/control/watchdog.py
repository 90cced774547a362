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
    roller_radius_m: float
    overrun_trip_s: float = 0.1
    wheel_radius_m: float = 0.092
    max_accel_mps2: float = 500.0
    min_dt_s: float = 0.001
    stuck_force_frames: int = 40
    burst_jump_n: float = 150.0
    burst_jumps: int = 4
    burst_window: int = 20
    valve_time_constant_s: float = 0.05
    valve_dead_time_s: float = 0.015
    tracking_error_bar: float = 1.0
    tracking_time_s: float = 0.15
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


class _EncoderCheck:
    """Speed-step plausibility on one encoder's speed estimate (which uses node timestamps, so bus jitter does
    not enter it): between two readings the surface speed may change by at most ``max_accel_mps2`` × Δt.
    A spike (hundreds of counts in one frame) or a count that freezes at speed breaks this at once; a locking
    wheel (about 100 m/s² on this rig) does not."""

    def __init__(self, name: str, radius_m: float, p: WatchdogParams) -> None:
        self.name = name
        self.radius_m = radius_m
        self.p = p
        self._v: float | None = None
        self._t = 0.0

    def reset(self) -> None:
        self._v = None

    def check(self, r: EncoderReading, t_s: float) -> Trip | None:
        if not r.valid or not math.isfinite(r.omega_radps):
            self.reset()
            return None
        v = r.omega_radps * self.radius_m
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
        self.wheel = _EncoderCheck("wheel_encoder", p.wheel_radius_m, p)
        self.roller = _EncoderCheck("roller_encoder", p.roller_radius_m, p)
        self._force_frames = -1
        self._force_raw: int | None = None
        self._force_same = 0
        self._force_last_n: float | None = None
        self._jumps: deque[bool] = deque(maxlen=p.burst_window)
        self._unknown = 0
        self._unknown_hist: deque[tuple[float, int]] = deque()
        self._tx_full = 0
        self._tx_fail_run = 0
        self._cmd_hist: deque[tuple[float, float]] = deque()
        self._p_expected = 0.0
        self._t_prev: float | None = None
        self._track_bad_since: float | None = None
        self.p_expected_bar = 0.0
        self._lock_since: float | None = None
        self.wheel_lock_s = 0.0
        """Longest continuous wheel lock seen so far (trusted encoders only)."""
        self._cross_since: float | None = None

    # ------------------------------------------------------------------ valve model
    def note_command(self, t_s: float, pressure_cmd_bar: float) -> None:
        """Feed the command actually sent this cycle, for the valve-tracking prediction."""
        self._cmd_hist.append((t_s, pressure_cmd_bar))

    def _expected_pressure(self, t_s: float) -> float:
        p = self.p
        cutoff = t_s - p.valve_dead_time_s
        target = 0.0
        while len(self._cmd_hist) > 1 and self._cmd_hist[1][0] <= cutoff:
            self._cmd_hist.popleft()
        if self._cmd_hist and self._cmd_hist[0][0] <= cutoff:
            target = self._cmd_hist[0][1]
        dt = 0.0 if self._t_prev is None else t_s - self._t_prev
        self._t_prev = t_s
        if dt > 0:
            k = dt / (p.valve_time_constant_s + dt)
            self._p_expected += k * (target - self._p_expected)
        self.p_expected_bar = self._p_expected
        return self._p_expected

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
        v_roller = r.roller.omega_radps * self.p.roller_radius_m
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
        v_wheel = r.wheel.omega_radps * p.wheel_radius_m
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
        expected = self._expected_pressure(t_s)
        err = r.valve.pressure_bar - expected
        if not math.isfinite(err) or abs(err) > self.p.tracking_error_bar:
            if self._track_bad_since is None:
                self._track_bad_since = t_s
            if t_s - self._track_bad_since >= self.p.tracking_time_s:
                return Trip(
                    TripKind.VALVE,
                    "valve",
                    f"valve not tracking: measured {r.valve.pressure_bar:.2f} bar, "
                    f"expected {expected:.2f} bar for {t_s - self._track_bad_since:.2f} s",
                )
        else:
            self._track_bad_since = None
        return None
