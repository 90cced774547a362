"""Clocks, injected into the loop and the simulated plant: lockstep and realtime differ only in how they wait.

``now_s()`` is the time base of a run: simulated seconds in lockstep, ``time.monotonic()`` seconds in
realtime. ``wall_ns(t_s)`` maps it to Unix-epoch nanoseconds for log ``log_time`` (in lockstep: the run's
start wall time plus simulated time), so logs from different runs and tools line up.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol


class Clock(Protocol):
    def now_s(self) -> float: ...

    def sleep_until(self, t_s: float) -> None:
        """Return at (or as soon as possible after) ``t_s``; never earlier."""
        ...

    def wall_ns(self, t_s: float) -> int:
        """Unix-epoch nanoseconds of run time ``t_s``."""
        ...

    @property
    def lockstep(self) -> bool: ...


class RealtimeClock:
    """Wall-clock time; ``sleep_until`` sleeps to an absolute monotonic deadline (short spin for the last bit)."""

    def __init__(self, spin_s: float = 0.0) -> None:
        self._spin_s = spin_s
        self._t0_mono = time.monotonic()
        self._t0_wall_ns = time.time_ns()

    @property
    def lockstep(self) -> bool:
        return False

    def now_s(self) -> float:
        return time.monotonic() - self._t0_mono

    def sleep_until(self, t_s: float) -> None:
        while True:
            remaining = t_s - self.now_s()
            if remaining <= 0:
                return
            if remaining > self._spin_s:
                time.sleep(remaining - self._spin_s)

    def wall_ns(self, t_s: float) -> int:
        return self._t0_wall_ns + round(t_s * 1e9)


class LockstepClock:
    """Simulated time. Waiting until ``t_s`` means letting the world (the simulated plant) advance to ``t_s``.

    ``advance`` is called with the target time; it runs everything that happens before then (plant frames,
    frames published on the in-process bus) and returns. Nothing here reads the wall clock except the run's
    start time, so the same inputs give the same outputs.
    """

    def __init__(
        self,
        advance: Callable[[float], None] | None = None,
        start_wall_ns: int | None = None,
        start_s: float = 0.0,
    ) -> None:
        self._t_s = start_s
        self._advance = advance
        self._t0_wall_ns = time.time_ns() if start_wall_ns is None else start_wall_ns

    @property
    def lockstep(self) -> bool:
        return True

    def set_advance(self, advance: Callable[[float], None]) -> None:
        self._advance = advance

    def now_s(self) -> float:
        return self._t_s

    def sleep_until(self, t_s: float) -> None:
        if t_s <= self._t_s:
            return
        if self._advance is not None:
            self._advance(t_s)
        self._t_s = t_s

    def wall_ns(self, t_s: float) -> int:
        return self._t0_wall_ns + round(t_s * 1e9)
