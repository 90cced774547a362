"""Proportional pressure valve: vented, or regulated in 1–8 bar, with first-order lag and dead time.

The fault injector mutates ``time_constant_s``, ``dead_time_s`` and ``stuck_bar`` on a live object:
``stuck_bar`` not None freezes the caliper pressure at that value (a stuck spool).

``exhaust_open`` is the e-stop chain's own exhaust valve (docs/safety.md): it dumps the caliper to
atmosphere past the proportional valve, stuck spool or not, with its own time constant.
"""

from __future__ import annotations

import math
from collections import deque

from rigctl.model.params import ValveParams


def regulated_target_bar(cmd_bar: float, min_bar: float, max_bar: float) -> float:
    """What the valve regulates to: a command below ``min_bar`` vents (0), others clamp to ``max_bar``."""
    if not cmd_bar >= min_bar:  # also catches NaN
        return 0.0
    # min(cmd_bar, max_bar) as the builtin decides it (cmd_bar unless max_bar < cmd_bar: the same object):
    # a call of the builtin is ~1.3k instructions, and this runs every frame
    return max_bar if max_bar < cmd_bar else cmd_bar


EXHAUST_TIME_CONSTANT_S = 0.02
"""The e-stop exhaust valve: a large orifice straight to atmosphere (8 bar → below 0.3 bar in ~70 ms)."""


class Valve:
    """Caliper pressure as the valve delivers it, advanced in fixed frames."""

    def __init__(self, params: ValveParams, frame_s: float) -> None:
        self.time_constant_s: float = params.time_constant_s
        self.dead_time_s: float = params.dead_time_s
        self.stuck_bar: float | None = None
        self.exhaust_open = False
        self.exhaust_time_constant_s = EXHAUST_TIME_CONSTANT_S
        self.min_bar = params.min_regulated_bar
        self.max_bar = params.max_regulated_bar
        self.frame_s = frame_s
        self.pressure_bar = 0.0
        self._history: deque[float] = deque([0.0], maxlen=max(2, int(1.0 / frame_s) + 2))
        self._alpha_tau = -1.0
        self._alpha = 1.0
        self._delay_key = (math.nan, math.nan)
        """(dead_time_s, frame_s) the delay in frames was rounded for (the fault injector changes the first)."""
        self._delay_k = 0

    def reset(self, pressure_bar: float = 0.0) -> None:
        self.pressure_bar = pressure_bar
        self._history.clear()
        self._history.append(pressure_bar)

    def delayed_target_bar(self) -> float:
        """The regulated target of the command issued ``dead_time_s`` ago (rounded to whole frames)."""
        dead, frame = self.dead_time_s, self.frame_s
        if dead != self._delay_key[0] or frame != self._delay_key[1]:  # NaN never matches: round() raises
            self._delay_k = round(dead / frame)
            self._delay_key = (dead, frame)
        k = self._delay_k
        h = self._history
        return h[-1 - k] if k < len(h) else h[0]

    def step(self, cmd_bar: float) -> float:
        """Take this frame's command, advance one frame, return the caliper pressure at the frame's end."""
        self._history.append(regulated_target_bar(cmd_bar, self.min_bar, self.max_bar))
        if self.exhaust_open:
            self.pressure_bar *= math.exp(-self.frame_s / self.exhaust_time_constant_s)
            return self.pressure_bar
        if self.stuck_bar is not None:
            self.pressure_bar = self.stuck_bar
            return self.pressure_bar
        target = self.delayed_target_bar()
        tau = self.time_constant_s
        if tau != self._alpha_tau:
            self._alpha = 1.0 if tau <= 0.0 else 1.0 - math.exp(-self.frame_s / tau)
            self._alpha_tau = tau
        self.pressure_bar += (target - self.pressure_bar) * self._alpha
        return self.pressure_bar
