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

**A law is one class** (:class:`LawShape` subclass, decorated with :func:`register_law`): its ``name``, its
default velocity scale, and its shape ``f(u)`` and slope ``df(u)`` written once in plain ``math`` for the
real-time stepper, whose per-call budget is a few microseconds. The vectorised shape (adhesion tables, the
offline peak search, plots) comes from the same ``f``: ``register_law`` tries ``f`` on an array and, if the
formula is plain arithmetic (it broadcasts) and agrees with the scalar values, uses it as it is; otherwise
(``math.exp``, an ``if``) it applies ``f`` element by element. A class may define ``f_array`` itself for
speed (Kraft does, with ``np.exp``); ``register_law`` checks it against ``f`` before accepting it. So a new
law cannot lack a vectorised branch, and cannot have one that disagrees with its scalar one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar, overload

import numpy as np
import numpy.typing as npt

from rigctl.base.errors import ConfigError

FloatArray = npt.NDArray[np.float64]

DEFAULT_VELOCITY_SCALE_MPS: float = 1.0 / math.sqrt(5.0)
"""Rig sliding velocity that corresponds to 1 m/s of full-scale sliding (similitude speed factor 1/√5)."""

FINGBERG_VELOCITY_SCALE_MPS: float = 0.65
"""Default velocity unit of the Fingberg law (eq. 9 does not state it): the value that reproduces the
speed dependence of the optimum in Tables 3 and 4 at μ0 0.4, 96 kg (docs/model.md, "calibration")."""

_PROBE_U = np.array([0.0, 1e-4, 0.01, 0.3, 1.0, 2.0, 7.5, 40.0, 1e3, 1e6])
"""Arguments at which ``register_law`` holds a law's vectorised shape equal to its scalar one."""


class LawShape:
    """One friction law: the shape f(u) of μ = μ0 · f(u), u = |v| / velocity_scale_mps >= 0.

    Subclass it, set ``name`` (and ``default_velocity_scale_mps`` if not the similitude's 1/√5 m/s), write
    ``f`` and ``df`` as static methods in plain math, and decorate the class with :func:`register_law`.
    ``df`` is the derivative of ``f`` (tests hold it to a finite difference of ``f``).
    """

    name: ClassVar[str]
    default_velocity_scale_mps: ClassVar[float] = DEFAULT_VELOCITY_SCALE_MPS
    array_path: ClassVar[str] = ""
    """How ``f_array`` is computed, set by ``register_law``: "own", "broadcast" or "elementwise"."""

    @staticmethod
    def f(u: float) -> float:
        raise NotImplementedError

    @staticmethod
    def df(u: float) -> float:
        raise NotImplementedError

    @classmethod
    def f_array(cls, u: FloatArray) -> FloatArray:
        """Vectorised f (replaced by ``register_law`` unless the class defines its own)."""
        raise NotImplementedError


_REGISTRY: dict[str, type[LawShape]] = {}

S = TypeVar("S", bound=type[LawShape])


def _elementwise(f: Callable[[float], float]) -> Callable[[FloatArray], FloatArray]:
    ufunc = np.frompyfunc(f, 1, 1)

    def f_array(u: FloatArray) -> FloatArray:
        return np.asarray(ufunc(np.asarray(u, dtype=np.float64)), dtype=np.float64)

    return f_array


def _agrees(f_array: Callable[[FloatArray], Any], f: Callable[[float], float]) -> bool:
    try:
        with np.errstate(all="ignore"):
            got = f_array(_PROBE_U.copy())
    except (TypeError, ValueError, ArithmeticError):  # math.* on an array, an `if` on an array
        return False
    if not isinstance(got, np.ndarray) or got.shape != _PROBE_U.shape:
        return False
    want = np.array([f(float(u)) for u in _PROBE_U])
    return bool(np.allclose(got, want, rtol=1e-12, atol=0.0, equal_nan=False))


def register_law(cls: S) -> S:
    """Class decorator: register a law under ``cls.name`` (lower case) and give it its vectorised shape.

    A class that defines ``f_array`` keeps it if it agrees with ``f`` at a spread of arguments (else this
    raises: the two branches of one law must not disagree); otherwise ``f`` itself is used on arrays when it
    broadcasts to the same values, else it is applied element by element.
    """
    name = getattr(cls, "name", "")
    if not name or name != name.strip().lower():
        raise ValueError(f"friction law class {cls.__name__}: name must be a non-empty lower-case word")
    if name in _REGISTRY and _REGISTRY[name] is not cls:
        raise ValueError(
            f"friction law {name!r} is registered twice ({_REGISTRY[name].__name__}, {cls.__name__})"
        )
    if cls.f is LawShape.f or cls.df is LawShape.df:
        raise ValueError(f"friction law {name!r}: define f and df")
    if "f_array" in vars(cls):
        if not _agrees(cls.f_array, cls.f):
            raise ValueError(f"friction law {name!r}: f_array disagrees with f")
        cls.array_path = "own"
    elif _agrees(cls.f, cls.f):  # type: ignore[arg-type]
        # the formula itself, unwrapped: FrictionLaw.mu hands it a float64 array, arithmetic keeps it one
        cls.f_array = staticmethod(cls.f)  # type: ignore[method-assign,assignment]
        cls.array_path = "broadcast"
    else:
        cls.f_array = staticmethod(_elementwise(cls.f))  # type: ignore[method-assign,assignment]
        cls.array_path = "elementwise"
    _REGISTRY[name] = cls
    return cls


def law_names() -> tuple[str, ...]:
    """Every registered law, in registration order (the paper's five first, then the printed variants)."""
    return tuple(_REGISTRY)


def law_shape(name: str) -> type[LawShape]:
    """The registered class of law ``name`` (exact, lower-case); ConfigError listing the names otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ConfigError(f"friction law {name!r}: unknown name (valid: {', '.join(_REGISTRY)})") from None


# --- the laws -----------------------------------------------------------------------------------------------


@register_law
class Constant(LawShape):
    """μ = μ0 at every sliding velocity (Coulomb)."""

    name = "constant"

    @staticmethod
    def f(u: float) -> float:
        return 1.0

    @staticmethod
    def df(u: float) -> float:
        return 0.0

    @staticmethod
    def f_array(u: FloatArray) -> FloatArray:
        return np.ones_like(u, dtype=np.float64)


@register_law
class Kraft(LawShape):
    """Eq. 7: 1 − 0.5 exp(−0.138/u) − 0.5 exp(−6.9/u); the limit at u → 0 is 1."""

    name = "kraft"

    @staticmethod
    def f(u: float) -> float:
        if u <= 0.0:
            return 1.0
        return 1.0 - 0.5 * math.exp(-0.138 / u) - 0.5 * math.exp(-6.9 / u)

    @staticmethod
    def df(u: float) -> float:
        if u <= 1e-3:  # both terms and their slopes vanish faster than any power of u
            return 0.0
        return -0.5 * (0.138 / (u * u)) * math.exp(-0.138 / u) - 0.5 * (6.9 / (u * u)) * math.exp(-6.9 / u)

    @staticmethod
    def f_array(u: FloatArray) -> FloatArray:
        # the same formula with np.exp (the element-wise default would be ~20x slower on the adhesion grid)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            safe = np.where(u > 0.0, u, 1.0)
            out = 1.0 - 0.5 * np.exp(-0.138 / safe) - 0.5 * np.exp(-6.9 / safe)
        return np.where(u > 0.0, out, 1.0)


@register_law
class Fingberg(LawShape):
    """Eq. 9 with the sign of the second term corrected: 50/(100+u²) + 0.1/(0.2+u); f(0) = 1."""

    name = "fingberg"
    default_velocity_scale_mps = FINGBERG_VELOCITY_SCALE_MPS

    @staticmethod
    def f(u: float) -> float:
        return 50.0 / (100.0 + u * u) + 0.1 / (0.2 + u)

    @staticmethod
    def df(u: float) -> float:
        d = 100.0 + u * u
        return -100.0 * u / (d * d) - 0.1 / ((0.2 + u) * (0.2 + u))


@register_law
class Periard(LawShape):
    """Eq. 10 (Poiré–Bochet data as given by Periard): 1/(1+0.03u)."""

    name = "periard"

    @staticmethod
    def f(u: float) -> float:
        return 1.0 / (1.0 + 0.03 * u)

    @staticmethod
    def df(u: float) -> float:
        d = 1.0 + 0.03 * u
        return -0.03 / (d * d)


@register_law
class Galton(LawShape):
    """Eq. 11 (Galton's data as given by Periard): (1+0.018u)/(1+0.097u); tends to 0.018/0.097 ≈ 0.186."""

    name = "galton"

    @staticmethod
    def f(u: float) -> float:
        return (1.0 + 0.018 * u) / (1.0 + 0.097 * u)

    @staticmethod
    def df(u: float) -> float:
        d = 1.0 + 0.097 * u
        return (0.018 - 0.097) / (d * d)


@register_law
class FingbergPrinted(LawShape):
    """Eq. 9 exactly as printed: 50/(100+u²) − 0.1/(0.2+u); f(0) = 0, max ≈ 0.435 near u = 2."""

    name = "fingberg_printed"
    default_velocity_scale_mps = FINGBERG_VELOCITY_SCALE_MPS

    @staticmethod
    def f(u: float) -> float:
        return 50.0 / (100.0 + u * u) - 0.1 / (0.2 + u)

    @staticmethod
    def df(u: float) -> float:
        d = 100.0 + u * u
        return -100.0 * u / (d * d) + 0.1 / ((0.2 + u) * (0.2 + u))


LAW_NAMES: tuple[str, ...] = law_names()
"""The laws defined in this module: the five of the paper, then the printed variants kept for reference
(``law_names()`` also lists any registered later)."""


# --- a law at a given μ0 and velocity scale ------------------------------------------------------------------


@dataclass(frozen=True)
class FrictionLaw:
    """μ(v) = μ0 · f(|v| / velocity_scale_mps), even in v: a registered law's shape at one μ0 and scale.

    ``velocity_scale_mps`` is the rig sliding velocity at which the law's argument is 1: the default
    1/√5 m/s evaluates the full-scale law at the full-scale equivalent of the rig's sliding velocity.
    A value (hashable, compared by name, μ0 and scale): the simulated plant caches adhesion tables by it.
    """

    name: str
    mu0: float
    velocity_scale_mps: float = math.nan
    """NaN (the default) means the law's default scale (``LawShape.default_velocity_scale_mps``)."""
    _f: Callable[[float], float] = field(init=False, repr=False, compare=False)
    """The shape's scalar f and f' (the stepper inlines them: plain functions, no method dispatch)."""
    _df: Callable[[float], float] = field(init=False, repr=False, compare=False)
    _f_array: Callable[[FloatArray], FloatArray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        shape = law_shape(self.name)
        if math.isnan(self.velocity_scale_mps):
            object.__setattr__(self, "velocity_scale_mps", shape.default_velocity_scale_mps)
        if not (self.mu0 >= 0.0 and math.isfinite(self.mu0)):
            raise ConfigError(f"friction law {self.name}: mu0 must be a finite number >= 0 (got {self.mu0})")
        if not (self.velocity_scale_mps > 0.0 and math.isfinite(self.velocity_scale_mps)):
            raise ConfigError(
                f"friction law {self.name}: velocity_scale_mps must be > 0 (got {self.velocity_scale_mps})"
            )
        object.__setattr__(self, "_f", shape.f)
        object.__setattr__(self, "_df", shape.df)
        object.__setattr__(self, "_f_array", shape.f_array)

    @overload
    def mu(self, v_slide_mps: float) -> float: ...
    @overload
    def mu(self, v_slide_mps: FloatArray) -> FloatArray: ...
    def mu(self, v_slide_mps: float | FloatArray) -> float | FloatArray:
        """Friction coefficient at sliding velocity ``v_slide_mps`` (rig scale, either sign)."""
        if isinstance(v_slide_mps, np.ndarray):
            u = np.abs(np.asarray(v_slide_mps, dtype=np.float64)) / self.velocity_scale_mps
            return self.mu0 * self._f_array(u)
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
    """The law ``name`` (any case, surrounding blanks ignored) at static coefficient ``mu0``;
    ``velocity_scale_mps=None`` uses the law's default (the similitude 1/√5 m/s, or for Fingberg its
    calibrated unit). An unknown name raises :class:`ConfigError` listing the valid names.
    """
    key = name.strip().lower()
    shape = law_shape(key)
    scale = shape.default_velocity_scale_mps if velocity_scale_mps is None else float(velocity_scale_mps)
    return FrictionLaw(key, float(mu0), scale)
