"""The plant stepper's sub-step loop compiled with numba (optional: ``pip install 'rigctl[fast]'``).

Why: the four linearly implicit sub-steps of ``RealtimeStepper.advance`` are ~340 bytecodes each, the largest
single share of a lockstep frame (~12 µs of ~36 in the stack); compiled they cost well under a µs, so bench
workers and long lockstep runs gain a few µs per simulated ms. The expressions are those of
``RealtimeStepper.advance`` in the same order (no fast-math, no contraction), and the friction laws' shape
functions are those of ``rigctl.model.friction`` written out per law, so the results are the same floats;
``tests/model/test_compiled_stepper.py`` holds the two equal.

Off unless asked for: ``RealtimeStepper(compiled=True)`` or ``RIGCTL_COMPILED_STEPPER=1`` in the environment
(numba's import and first compilation cost ~1 s; the compiled code is cached on disk after the first run).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

LAW_IDS: dict[str, int] = {
    "constant": 0,
    "kraft": 1,
    "fingberg": 2,
    "fingberg_printed": 3,
    "periard": 4,
    "galton": 5,
}
"""Friction law name → the shape's index in the compiled loop."""

ENV_VAR = "RIGCTL_COMPILED_STEPPER"


def wanted_by_environment() -> bool:
    return os.environ.get(ENV_VAR, "").strip().lower() in ("1", "true", "yes", "on")


def _shape(kind: int, u: float) -> float:
    if kind == 0:
        return 1.0
    if kind == 1:
        if u <= 0.0:
            return 1.0
        return 1.0 - 0.5 * math.exp(-0.138 / u) - 0.5 * math.exp(-6.9 / u)
    if kind == 2:
        return 50.0 / (100.0 + u * u) + 0.1 / (0.2 + u)
    if kind == 3:
        return 50.0 / (100.0 + u * u) - 0.1 / (0.2 + u)
    if kind == 4:
        return 1.0 / (1.0 + 0.03 * u)
    return (1.0 + 0.018 * u) / (1.0 + 0.097 * u)


def _shape_d(kind: int, u: float) -> float:
    if kind == 0:
        return 0.0
    if kind == 1:
        if u <= 1e-3:
            return 0.0
        return -0.5 * (0.138 / (u * u)) * math.exp(-0.138 / u) - 0.5 * (6.9 / (u * u)) * math.exp(-6.9 / u)
    if kind == 2:
        d = 100.0 + u * u
        return -100.0 * u / (d * d) - 0.1 / ((0.2 + u) * (0.2 + u))
    if kind == 3:
        d = 100.0 + u * u
        return -100.0 * u / (d * d) + 0.1 / ((0.2 + u) * (0.2 + u))
    if kind == 4:
        d = 1.0 + 0.03 * u
        return -0.03 / (d * d)
    d = 1.0 + 0.097 * u
    return (0.018 - 0.097) / (d * d)


def _substeps(
    c: Any,
    kind: int,
    mu0: float,
    vscale: float,
    fn0: float,
    fn1: float,
    h: float,
    m: int,
    tdrive: float,
    v_secant: float,
    ww: float,
    wr: float,
    thw: float,
    thr: float,
) -> tuple[float, float, float, float]:
    """``RealtimeStepper.advance``'s sub-step loop; ``c`` is ``RealtimeStepper._constants()`` as an array."""
    r = c[0]
    big_r = c[1]
    jw = c[2]
    jr = c[3]
    f11 = c[4]
    nload = c[5]
    nexp = c[6]
    fl2 = c[7]
    inv_n = c[8]
    rb = c[10]
    pmu = c[11]
    chi = c[12]
    nrb = c[13]
    c_slope = c[14]
    c11 = c[15]
    c12 = c[16]
    c21 = c[17]
    c22 = c[18]
    neg_h = -h
    dfn = fn1 - fn0
    for i in range(1, m + 1):
        frac = i / m
        fn = fn0 + dfn * frac
        vw = ww * r
        vr = wr * big_r
        s = vr - vw
        d2 = vr * vr + fl2
        d = math.sqrt(d2)
        u = f11 * s / d
        us = abs(s) / vscale
        w = mu0 * _shape(kind, us) * nload
        if s == 0.0:
            dmu_n = 0.0 * nload
        else:
            dm = mu0 * _shape_d(kind, us) / vscale
            dmu_n = (dm if s > 0.0 else -dm) * nload
        if w > 0.0:
            ratio = abs(u / w)
            if ratio < 1e8:
                q = ratio**nexp
                base = 1.0 + q
                sec = base**-inv_n
                f = u * sec
                if vr > v_secant or vr < -v_secant:
                    sec /= base
                dfdw = f * q / (base * w)
                dfvw = -sec * f11 / d - dfdw * dmu_n
                dfvr = sec * f11 * (1.0 / d - s * vr / (d2 * d)) + dfdw * dmu_n
            else:
                f = math.copysign(w, u)
                dmu = dmu_n * (1.0 if u > 0.0 else -1.0)
                dfvw = -dmu
                dfvr = dmu
        else:
            f = 0.0
            dfvw = 0.0
            dfvr = 0.0
        lim = pmu * fn
        z = ww * rb * chi
        den = lim * lim + z * z
        if lim > 0.0 and den > 0.0:
            sq = math.sqrt(den)
            ff = z * lim / sq
            tb = nrb * ff
            slope_t = c_slope * lim**3 / (den * sq)
            slope_s = tb / ww if ww != 0.0 else slope_t
            db = slope_t if slope_t > slope_s else slope_s
        else:
            tb = 0.0
            db = 0.0
        fw = (2.0 * f * r - tb) / jw
        fr = (-2.0 * f * big_r + tdrive) / jr
        a11 = 1.0 - h * (c11 * dfvw - db) / jw
        a12 = neg_h * (c12 * dfvr) / jw
        a21 = neg_h * (c21 * dfvw) / jr
        a22 = 1.0 + h * (c22 * dfvr) / jr
        det = a11 * a22 - a12 * a21
        dww = h * (a22 * fw - a12 * fr) / det
        dwr = h * (a11 * fr - a21 * fw) / det
        thw += h * (ww + 0.5 * dww)
        thr += h * (wr + 0.5 * dwr)
        ww += dww
        wr += dwr
    return ww, wr, thw, thr


_kernel: Callable[..., tuple[float, float, float, float]] | None = None
_tried = False


def kernel() -> Callable[..., tuple[float, float, float, float]] | None:
    """The compiled ``_substeps`` (compiled on first call, cached on disk), or None without numba."""
    global _kernel, _tried
    if not _tried:
        _tried = True
        try:
            import numba
        except ImportError:
            return None
        shape = numba.njit(cache=True, inline="always")(_shape)
        shape_d = numba.njit(cache=True, inline="always")(_shape_d)
        # the loop calls the module's _shape/_shape_d by name: compile a copy that sees the jitted ones
        import types

        env = {**_substeps.__globals__, "_shape": shape, "_shape_d": shape_d}
        fn = types.FunctionType(_substeps.__code__, env, "_substeps")
        _kernel = numba.njit(cache=True, nogil=True)(fn)
    return _kernel
