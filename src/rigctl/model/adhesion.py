"""Adhesion limit: the peak of the steady creep-force curve F(ξ) against rolling speed, tabulated.

The simulated plant publishes "the peak creep force available at this instant" as ground truth every frame;
maximising F(ξ) per frame would cost far more than the frame budget, so the peak is tabulated once per law
(vectorised numpy) and interpolated in plain math.
"""

from __future__ import annotations

import math

import numpy as np

from rigctl.model.contact import creep_force_array
from rigctl.model.friction import FrictionLaw


class AdhesionTable:
    """Peak creep force per wheel (N) and its creepage, on a speed grid 0 … ``v_max_mps``."""

    def __init__(
        self,
        law: FrictionLaw,
        f11_n: float,
        normal_force_n: float,
        n: float,
        v_max_mps: float = 60.0,
        dv_mps: float = 0.1,
    ) -> None:
        self.dv = dv_mps
        self.speeds = np.arange(0.0, v_max_mps + dv_mps / 2, dv_mps)
        lx = np.linspace(math.log(1e-5), math.log(0.5), 400)
        xi = np.exp(lx)
        grid = creep_force_array(xi[None, :], self.speeds[:, None], f11_n, normal_force_n, law, n)
        i = np.argmax(grid, axis=1)
        # parabolic refinement of the maximum in log ξ (interior points only)
        ii = np.clip(i, 1, len(xi) - 2)
        rows = np.arange(len(self.speeds))
        y0, y1, y2 = grid[rows, ii - 1], grid[rows, ii], grid[rows, ii + 1]
        den = y0 - 2 * y1 + y2
        with np.errstate(divide="ignore", invalid="ignore"):
            off = np.where(den < 0, 0.5 * (y0 - y2) / den, 0.0)
        off = np.clip(off, -1.0, 1.0)
        peak = np.where(i == ii, y1 - 0.25 * (y0 - y2) * off, grid[rows, i])
        self.peak_force_n = np.maximum(peak, grid[rows, i])
        self.peak_creepage = np.exp(lx[ii] + off * (lx[1] - lx[0]))
        self._f = self.peak_force_n.tolist()
        self._n = len(self._f)

    def peak_force(self, speed_mps: float) -> float:
        """Interpolated peak creep force per wheel at rolling speed ``speed_mps`` (scalar math)."""
        x = abs(speed_mps) / self.dv
        j = int(x)
        if j >= self._n - 1:
            return self._f[-1]
        fr = x - j
        return self._f[j] * (1.0 - fr) + self._f[j + 1] * fr
