"""The valve-pressure rate check as it was first written (``watchdog._ValveRateCheck`` at f7a065f): a
plain scan of every lag, a bisect, a slice and a min/max each. Kept here, outside ``src``, as the
reference the fast check must equal verdict for verdict and word for word (``test_valve_rate_fast.py``)."""

from __future__ import annotations

import bisect
import math
from collections import deque

from rigctl.base.trips import Trip, TripKind
from rigctl.control.watchdog import WatchdogParams


def _lag_fraction(dt_s: float, tau_s: float) -> float:
    return 1.0 - math.exp(-dt_s / tau_s) if tau_s > 0.0 else 1.0


class ReferenceValveRateCheck:
    LAGS = (1, 2, 3, 4, 5, 6, 8, 10, 13, 17, 25)

    def __init__(self, p: WatchdogParams) -> None:
        self.p = p
        tau, dead = p.valve_time_constant_s, p.valve_dead_time_s
        self.tau_fast, self.tau_slow = 0.5 * tau, 2.0 * tau
        self.dead_fast, self.dead_slow = 0.5 * dead, 2.0 * dead
        self.hist: deque[tuple[float, float, int]] = deque(maxlen=max(self.LAGS) + 1)
        self.frames = -1
        self.cmd_t: list[float] = []
        self.cmd_p: list[float] = []

    def note_command(self, t_s: float, pressure_cmd_bar: float) -> None:
        """What ``Watchdog.note_command`` did with the rate check's set-point lists."""
        ct, cp = self.cmd_t, self.cmd_p
        ct.append(t_s)
        cp.append(pressure_cmd_bar)
        if len(ct) > 4096:
            del ct[:2048]
            del cp[:2048]

    def check(self, t_s: float, p_bar: float, frames: int, exhaust_possible: bool) -> Trip | None:
        cmd_t, cmd_p = self.cmd_t, self.cmd_p
        if frames == self.frames:
            return None
        self.frames = frames
        if not math.isfinite(p_bar):
            self.hist.clear()
            return None
        hist = self.hist
        n = len(hist)
        out: Trip | None = None
        if n:
            pp = self.p
            age = 0.001 + pp.reading_delay_s
            margin = pp.valve_noise_bar
            hi_cmd_end = t_s - self.dead_fast
            i_end = bisect.bisect_right(cmd_t, hi_cmd_end)
            for lag in self.LAGS:
                if lag > n:
                    break
                t0, p0, f0 = hist[-lag]
                dt = max(t_s - t0, (frames - f0) * pp.valve_frame_s)
                if dt <= 0.0:
                    continue
                a = t0 - age - self.dead_slow
                i0 = max(bisect.bisect_right(cmd_t, a) - 1, 0)
                window = cmd_p[i0:i_end] if i_end > i0 else cmd_p[i0 : i0 + 1]
                if window:
                    t_lo, t_hi = min(window), max(window)
                else:
                    t_lo = t_hi = 0.0
                t_hi = min(t_hi, pp.valve_max_bar)
                ef = _lag_fraction(dt, self.tau_fast)
                es = _lag_fraction(dt, self.tau_slow)
                hi = p0 + (t_hi - p0) * (ef if t_hi > p0 else es)
                if exhaust_possible:
                    ex = _lag_fraction(dt, min(self.tau_fast, pp.valve_exhaust_time_constant_s))
                    lo = p0 * (1.0 - ex)
                else:
                    lo = p0 + (t_lo - p0) * (es if t_lo > p0 else ef)
                if p_bar > hi + margin or p_bar < lo - margin:
                    out = Trip(
                        TripKind.VALVE,
                        "valve",
                        f"valve pressure implausible: {p_bar:.2f} bar, a healthy valve can be at "
                        f"{lo:.2f}–{hi:.2f} bar {dt * 1e3:.0f} ms after {p0:.2f} bar "
                        f"(set-points {t_lo:.2f}–{t_hi:.2f} bar)",
                    )
                    break
        hist.append((t_s, p_bar, frames))
        return out
