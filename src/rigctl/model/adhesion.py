"""Adhesion limit: the peak of the steady creep-force curve F(ξ) against rolling speed, tabulated lazily.

The simulated plant publishes "the peak creep force available at this instant" as ground truth every frame;
maximising F(ξ) per frame would cost far more than the frame budget, so the peak is computed per speed bin
(``dv_mps`` wide) the first time a bin is needed — a vectorised scan over log ξ with a parabolic refinement
— and interpolated linearly in plain math afterwards. A braking run touches a few hundred bins, so a new
law (a μ0 patch) costs tens of microseconds per new bin instead of a full table.
"""

from __future__ import annotations

import math

import numpy as np

from rigctl.model.contact import creep_force_array
from rigctl.model.friction import FrictionLaw

_LOG_XI = np.linspace(math.log(1e-5), math.log(0.5), 240)
_XI = np.exp(_LOG_XI)
_DLX = float(_LOG_XI[1] - _LOG_XI[0])


class AdhesionTable:
    """Peak creep force per wheel (N) and its creepage on a speed grid 0 … ``v_max_mps`` (lazy)."""

    def __init__(
        self,
        law: FrictionLaw,
        f11_n: float,
        normal_force_n: float,
        n: float,
        v_max_mps: float = 60.0,
        dv_mps: float = 0.1,
    ) -> None:
        self.law = law
        self.f11_n = f11_n
        self.normal_force_n = normal_force_n
        self.n = n
        self.dv = dv_mps
        self._n = round(v_max_mps / dv_mps) + 1
        self._f: list[float | None] = [None] * self._n
        self._xi: list[float | None] = [None] * self._n

    def _bin(self, j: int) -> float:
        v = j * self.dv
        y = creep_force_array(_XI, v, self.f11_n, self.normal_force_n, self.law, self.n)
        i = int(np.argmax(y))
        lx = float(_LOG_XI[i])
        f = float(y[i])
        if 0 < i < len(y) - 1:
            y0, y1, y2 = float(y[i - 1]), f, float(y[i + 1])
            den = y0 - 2.0 * y1 + y2
            if den < 0.0:
                off = max(-1.0, min(1.0, 0.5 * (y0 - y2) / den))
                f = max(f, y1 - 0.25 * (y0 - y2) * off)
                lx += off * _DLX
        self._f[j] = f
        self._xi[j] = math.exp(lx)
        return f

    def peak_force(self, speed_mps: float) -> float:
        """Interpolated peak creep force per wheel at rolling speed ``speed_mps`` (scalar math)."""
        x = abs(speed_mps) / self.dv
        j = int(x)
        if j >= self._n - 1:
            j, fr = self._n - 2, 1.0
        else:
            fr = x - j
        fa = self._f[j]
        if fa is None:
            fa = self._bin(j)
        fb = self._f[j + 1]
        if fb is None:
            fb = self._bin(j + 1)
        return fa * (1.0 - fr) + fb * fr

    def peak_creepage(self, speed_mps: float) -> float:
        """Creepage at the peak, nearest bin (for plots and logs)."""
        j = min(round(abs(speed_mps) / self.dv), self._n - 1)
        xi = self._xi[j]
        if xi is None:
            self._bin(j)
            xi = self._xi[j]
        assert xi is not None
        return xi
