"""Fixed-rate scheduling on absolute deadlines, with overrun accounting.

Deadline k is ``t0 + k·period``. When a cycle finishes after the next deadline, the missed deadlines are
skipped (never run back-to-back to catch up, which would burst commands onto the bus) and counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class CycleStats:
    """Late starts and compute times of every cycle, for the run summary and the loop watchdog."""

    cycles: int = 0
    overruns: int = 0
    skipped_deadlines: int = 0
    lateness_s: list[float] = field(default_factory=list)
    compute_s: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        late = np.asarray(self.lateness_s) if self.lateness_s else np.zeros(1)
        comp = np.asarray(self.compute_s) if self.compute_s else np.zeros(1)
        return {
            "cycles": float(self.cycles),
            "overruns": float(self.overruns),
            "skipped_deadlines": float(self.skipped_deadlines),
            "late_p50_s": float(np.percentile(late, 50)),
            "late_p99_s": float(np.percentile(late, 99)),
            "late_max_s": float(late.max()),
            "compute_p50_s": float(np.percentile(comp, 50)),
            "compute_p99_s": float(np.percentile(comp, 99)),
            "compute_max_s": float(comp.max()),
        }


class DeadlineScheduler:
    """Computes the next absolute deadline; the clock does the waiting."""

    def __init__(self, period_s: float, t0_s: float) -> None:
        self.period_s = period_s
        self.t0_s = t0_s
        self.k = 0
        self.stats = CycleStats()

    @property
    def deadline_s(self) -> float:
        return self.t0_s + self.k * self.period_s

    def start_cycle(self, now_s: float) -> float:
        """Record how late this cycle starts against its deadline; returns the lateness."""
        late = now_s - (self.t0_s + self.k * self.period_s)  # now_s - deadline_s
        if not late > 0.0:  # max(0.0, late): 0.0 unless late is greater (NaN too)
            late = 0.0
        self.stats.cycles += 1
        self.stats.lateness_s.append(late)
        return late

    def end_cycle(self, start_s: float, now_s: float) -> float:
        """Advance to the next deadline not yet passed; returns it."""
        self.stats.compute_s.append(now_s - start_s)
        nxt = self.k + 1
        if now_s > self.t0_s + nxt * self.period_s:
            self.stats.overruns += 1
            k_now = math.floor((now_s - self.t0_s) / self.period_s) + 1
            self.stats.skipped_deadlines += k_now - nxt
            nxt = k_now
        self.k = nxt
        return self.t0_s + nxt * self.period_s  # deadline_s
