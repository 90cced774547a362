"""Wheel–roller friction laws μ(v): the coefficient as a function of the sliding velocity (paper eqs. 7, 9–11).

Every law is a shape ``μ0 · f(|v| / velocity_scale_mps)``: the published laws come from full-scale tests
with v in m/s, and Jaschinski's similitude scales velocities by 1/√5, so by default a rig sliding velocity is
converted to the full-scale sliding velocity before the law is evaluated (``velocity_scale_mps = 1/√5``).
Eq. 9 (Fingberg) states no unit for v; its default scale (0.65 m/s of rig sliding) is calibrated on the
μ0 = 0.4, 96 kg rows of Tables 3–4 (the paper's withheld rows are not used).

The printed Fingberg law (eq. 9) gives μ(0) = 0 and never exceeds 0.435·μ0, so it cannot produce the creep
forces of the paper's Tables 3–6. The default ``fingberg`` flips the sign of its second term, which gives
μ(0) = μ0, keeps its fast fall at low sliding velocity (≈ 3.6 % of μ0 per cm/s of rig sliding) and its
vanishing at high sliding velocity; the printed form stays available as ``fingberg_printed``.
See docs/model.md.

Each law provides a vectorised ``mu`` (numpy or float) and scalar ``mu_scalar`` / ``dmu_dv_scalar`` in plain
``math`` for the real-time stepper, whose per-call budget is a few microseconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import overload

import numpy as np
import numpy.typing as npt

from rigctl.base.errors import ConfigError

FloatArray = npt.NDArray[np.float64]

DEFAULT_VELOCITY_SCALE_MPS: float = 1.0 / math.sqrt(5.0)
"""Rig sliding velocity that corresponds to 1 m/s of full-scale sliding (similitude speed factor 1/√5)."""

FINGBERG_VELOCITY_SCALE_MPS: float = 0.65
"""Default velocity unit of the Fingberg law (eq. 9 does not state it): the value that reproduces the
speed dependence of the optimum in Tables 3 and 4 at μ0 0.4, 96 kg (docs/model.md, "calibration")."""

LAW_DEFAULT_VELOCITY_SCALE_MPS: dict[str, float] = {
    "constant": DEFAULT_VELOCITY_SCALE_MPS,
    "kraft": DEFAULT_VELOCITY_SCALE_MPS,
    "fingberg": FINGBERG_VELOCITY_SCALE_MPS,
    "periard": DEFAULT_VELOCITY_SCALE_MPS,
    "galton": DEFAULT_VELOCITY_SCALE_MPS,
    "fingberg_printed": FINGBERG_VELOCITY_SCALE_MPS,
}

# Each shape is (f(u), f'(u)) for u = |v| / scale >= 0, written with math for scalar speed.
_Shape = tuple[Callable[[float], float], Callable[[float], float]]


def _constant(u: float) -> float:
    return 1.0


def _constant_d(u: float) -> float:
    return 0.0


def _kraft(u: float) -> float:
    # eq. 7: 1 - 0.5 exp(-0.138/u) - 0.5 exp(-6.9/u); the limit at u -> 0 is 1.
    if u <= 0.0:
        return 1.0
    return 1.0 - 0.5 * math.exp(-0.138 / u) - 0.5 * math.exp(-6.9 / u)


def _kraft_d(u: float) -> float:
    if u <= 1e-3:  # both terms and their slopes vanish faster than any power of u
        return 0.0
    return -0.5 * (0.138 / (u * u)) * math.exp(-0.138 / u) - 0.5 * (6.9 / (u * u)) * math.exp(-6.9 / u)


def _fingberg(u: float) -> float:
    # eq. 9 with the sign of the second term corrected: 50/(100+u²) + 0.1/(0.2+u); f(0) = 1.
    return 50.0 / (100.0 + u * u) + 0.1 / (0.2 + u)


def _fingberg_d(u: float) -> float:
    d = 100.0 + u * u
    return -100.0 * u / (d * d) - 0.1 / ((0.2 + u) * (0.2 + u))


def _fingberg_printed(u: float) -> float:
    # eq. 9 exactly as printed: 50/(100+u²) - 0.1/(0.2+u); f(0) = 0, max ≈ 0.435 near u = 2.
    return 50.0 / (100.0 + u * u) - 0.1 / (0.2 + u)


def _fingberg_printed_d(u: float) -> float:
    d = 100.0 + u * u
    return -100.0 * u / (d * d) + 0.1 / ((0.2 + u) * (0.2 + u))


def _periard(u: float) -> float:
    # eq. 10 (Poiré–Bochet data as given by Periard): 1/(1+0.03u).
    return 1.0 / (1.0 + 0.03 * u)


def _periard_d(u: float) -> float:
    d = 1.0 + 0.03 * u
    return -0.03 / (d * d)


def _galton(u: float) -> float:
    # eq. 11 (Galton's data as given by Periard): (1+0.018u)/(1+0.097u); tends to 0.018/0.097 ≈ 0.186.
    return (1.0 + 0.018 * u) / (1.0 + 0.097 * u)


def _galton_d(u: float) -> float:
    d = 1.0 + 0.097 * u
    return (0.018 - 0.097) / (d * d)


_SHAPES: dict[str, _Shape] = {
    "constant": (_constant, _constant_d),
    "kraft": (_kraft, _kraft_d),
    "fingberg": (_fingberg, _fingberg_d),
    "periard": (_periard, _periard_d),
    "galton": (_galton, _galton_d),
    "fingberg_printed": (_fingberg_printed, _fingberg_printed_d),
}

LAW_NAMES: tuple[str, ...] = tuple(_SHAPES)
"""Valid law names: the five of the paper, then the printed variants kept for reference."""


def _shape_array(name: str, u: FloatArray) -> FloatArray:
    """Vectorised f(u) for u >= 0 (same formulas as the scalar shapes)."""
    if name == "constant":
        return np.ones_like(u)
    if name == "kraft":
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            safe = np.where(u > 0.0, u, 1.0)
            out = 1.0 - 0.5 * np.exp(-0.138 / safe) - 0.5 * np.exp(-6.9 / safe)
        return np.where(u > 0.0, out, 1.0)
    if name == "fingberg":
        return 50.0 / (100.0 + u * u) + 0.1 / (0.2 + u)
    if name == "fingberg_printed":
        return 50.0 / (100.0 + u * u) - 0.1 / (0.2 + u)
    if name == "periard":
        return 1.0 / (1.0 + 0.03 * u)
    if name == "galton":
        return (1.0 + 0.018 * u) / (1.0 + 0.097 * u)
    raise AssertionError(name)  # pragma: no cover - names are validated in make_law


@dataclass(frozen=True)
class FrictionLaw:
    """μ(v) = μ0 · f(|v| / velocity_scale_mps), even in v.

    ``velocity_scale_mps`` is the rig sliding velocity at which the law's argument is 1: the default
    1/√5 m/s evaluates the full-scale law at the full-scale equivalent of the rig's sliding velocity.
    """

    name: str
    mu0: float
    velocity_scale_mps: float = math.nan
    """NaN (the default) means the law's default scale, ``LAW_DEFAULT_VELOCITY_SCALE_MPS[name]``."""
    _f: Callable[[float], float] = field(init=False, repr=False, compare=False)
    _df: Callable[[float], float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.name not in _SHAPES:
            raise ConfigError(f"friction law {self.name!r}: unknown name (valid: {', '.join(LAW_NAMES)})")
        if math.isnan(self.velocity_scale_mps):
            object.__setattr__(self, "velocity_scale_mps", LAW_DEFAULT_VELOCITY_SCALE_MPS[self.name])
        if not (self.mu0 >= 0.0 and math.isfinite(self.mu0)):
            raise ConfigError(f"friction law {self.name}: mu0 must be a finite number >= 0 (got {self.mu0})")
        if not (self.velocity_scale_mps > 0.0 and math.isfinite(self.velocity_scale_mps)):
            raise ConfigError(
                f"friction law {self.name}: velocity_scale_mps must be > 0 (got {self.velocity_scale_mps})"
            )
        f, df = _SHAPES[self.name]
        object.__setattr__(self, "_f", f)
        object.__setattr__(self, "_df", df)

    @overload
    def mu(self, v_slide_mps: float) -> float: ...
    @overload
    def mu(self, v_slide_mps: FloatArray) -> FloatArray: ...
    def mu(self, v_slide_mps: float | FloatArray) -> float | FloatArray:
        """Friction coefficient at sliding velocity ``v_slide_mps`` (rig scale, either sign)."""
        if isinstance(v_slide_mps, np.ndarray):
            u = np.abs(np.asarray(v_slide_mps, dtype=float)) / self.velocity_scale_mps
            return self.mu0 * _shape_array(self.name, u)
        return self.mu_scalar(float(v_slide_mps))

    def mu_scalar(self, v_slide_mps: float) -> float:
        """Scalar μ(v) in plain math (the real-time path)."""
        return self.mu0 * self._f(abs(v_slide_mps) / self.velocity_scale_mps)

    def dmu_dv_scalar(self, v_slide_mps: float) -> float:
        """dμ/dv at ``v_slide_mps`` (odd in v; 0 at v = 0 by convention, where the law has a kink)."""
        if v_slide_mps == 0.0:
            return 0.0
        s = self.velocity_scale_mps
        d = self.mu0 * self._df(abs(v_slide_mps) / s) / s
        return d if v_slide_mps > 0.0 else -d


def make_law(name: str, mu0: float, velocity_scale_mps: float | None = None) -> FrictionLaw:
    """The law ``name`` at static coefficient ``mu0``; ``velocity_scale_mps=None`` uses the law's default
    (``LAW_DEFAULT_VELOCITY_SCALE_MPS``: the similitude 1/√5 m/s, or for Fingberg its calibrated unit).

    An unknown name raises :class:`ConfigError` listing the valid names.
    """
    key = name.strip().lower()
    if key not in _SHAPES:
        raise ConfigError(f"friction law {name!r}: unknown name (valid: {', '.join(LAW_NAMES)})")
    scale = LAW_DEFAULT_VELOCITY_SCALE_MPS[key] if velocity_scale_mps is None else float(velocity_scale_mps)
    return FrictionLaw(key, float(mu0), scale)
