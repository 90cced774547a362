"""The ``adhesion`` controller after issue 10's sixth pass (``AdhesionMode`` members read as module
constants, the per-cycle ``min``/``max`` written out as comparisons, ``LowPass``'s ``max(dt, 0)`` likewise)
against the module as it was before (``adhesion_reference.py`` with ``common_reference.py``), update for
update: the command, ``active`` and every internal bit for bit (NaN and the sign of zero included), on the
toy plant's closed loop (slides, recoveries, patches, probes; with and without the creep stiffness, roller
and wheel reference) and on random brakes with noise, spikes, invalid cycles, dt jitter, NaN and negative dt.
A comparison written the wrong way round, or a bound dropped, fails here."""

from __future__ import annotations

import math
import struct
from dataclasses import replace
from typing import Any

import adhesion_reference as ref
import numpy as np
import pytest
from antiskid_toyplant import CTX, ToyPlant
from test_antiskid_robustness import brake_like

from rigctl.antiskid import adhesion as fast
from rigctl.antiskid.base import ControllerContext
from rigctl.base.state import RigState


def _bits(x: Any) -> Any:
    if isinstance(x, float):
        return struct.pack("<d", x)  # NaN, -0.0 and 0.0 told apart
    if isinstance(x, dict):
        return {k: _bits(v) for k, v in x.items()}
    return (type(x).__name__, x)


def _pair(ctx: ControllerContext, **params: Any) -> tuple[Any, Any]:
    a = fast.AdhesionSeeker(fast.AdhesionParams(**params))
    b = ref.AdhesionSeeker(ref.AdhesionParams(**params))
    a.reset(ctx)
    b.reset(ctx)
    return a, b


def _same(a: Any, b: Any, state: RigState, demand: float) -> Any:
    """One update of both; None when both raised the same (a non-finite force the loop never hands over as
    valid: ``RecentPeak.peak_since`` then finds no plateau)."""
    try:
        out_b = b.update(state, demand)
    except Exception as exc_b:
        with pytest.raises(type(exc_b)) as exc_a:
            a.update(state, demand)
        assert str(exc_a.value) == str(exc_b)
        return None
    out_a = a.update(state, demand)
    assert _bits(out_a.pressure_cmd_bar) == _bits(out_b.pressure_cmd_bar)
    assert out_a.active is out_b.active
    assert _bits(out_a.internals) == _bits(out_b.internals)
    assert int(a.mode) == int(b.mode) and _bits(a.t_mode_s) == _bits(b.t_mode_s)
    return out_a


def test_mode_constants_are_the_members() -> None:
    assert fast._FOLLOW is fast.AdhesionMode.FOLLOW
    assert fast._TRACK is fast.AdhesionMode.TRACK
    assert fast._DUMP is fast.AdhesionMode.DUMP


CTX_STIFF = replace(CTX, creep_stiffness_n=0.5e6, normal_force_n=470.0)


@pytest.mark.parametrize(
    ("ctx", "reference", "mu0", "demand", "patch"),
    [
        (CTX, "roller", 0.4, 6.0, None),
        (CTX_STIFF, "roller", 0.4, 8.0, None),
        (CTX_STIFF, "roller", 0.07, 6.0, None),
        (CTX_STIFF, "roller", 0.3, 8.0, (0.3, 0.6, 0.04)),  # a low-adhesion patch: slides, a drop, recovery
        (CTX_STIFF, "wheel", 0.1, 5.0, (0.2, 0.5, 0.03)),
        # μ0 0.1 → 0.3 at 0.8 s, σ not readable: "the rail carries more" read from the creepage (``creep_fall``)
        (CTX, "roller", 0.3, 8.0, (0.0, 0.8, 0.1)),
        # below 1 bar: the shaper's pulses (μ0 0.04: at 0.05 the pulses no longer overshoot into a slide since
        # issue 12's seventh round, and every mode's branch must run)
        (CTX, "roller", 0.04, 0.8, None),
    ],
)
def test_closed_loop_equals_the_reference(
    ctx: ControllerContext, reference: str, mu0: float, demand: float, patch: Any
) -> None:
    a, b = _pair(ctx, reference=reference)
    plant = ToyPlant(mu0=mu0)
    state = plant.step(0.0)
    modes = set()
    for _ in range(1500):
        if patch is not None:
            t0, t1, low = patch
            plant.mu0 = low if t0 <= plant.t_s < t1 else mu0
        out = _same(a, b, state, demand)
        modes.add(int(a.mode))
        state = plant.step(out.pressure_cmd_bar)
    if mu0 <= 0.1 or patch is not None:
        assert a.slides > 0 and modes == {0, 1, 2}  # every mode's branch ran


@pytest.mark.parametrize("seed", range(12))
def test_random_brakes_equal_the_reference(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    ctx = CTX_STIFF if seed % 2 else CTX
    a, b = _pair(ctx, reference="wheel" if seed % 3 == 0 else "roller")
    for state, demand in brake_like(seed, 1500, ctx):
        r = rng.random()
        if r < 0.01:  # NaN and non-positive dt, huge values: the written-out bounds meet them too
            field = str(rng.choice(["dt_s", "wheel_speed_mps", "roller_speed_mps", "brake_torque_nm"]))
            value = float(rng.choice([math.nan, -1e-3, 0.0, -0.0, 1e9, math.inf]))
            state = replace(state, **{field: value})
        elif r < 0.02:
            demand = float(rng.choice([math.nan, -1.0, 0.0, 1e-6, 20.0]))
        if _same(a, b, state, demand) is None:
            break  # both raised alike: what follows an exception is not a run's


def test_lowpass_kept_fractions_equal_the_reference() -> None:
    """``LowPass`` keeps its step fraction by dt (for its time constant): the same values as the filter that
    computes it every step, on repeated, jittered, zero, negative and NaN dt, non-finite inputs (a restart)
    and a time constant changed mid-run (the kept fractions must go)."""
    import common_reference

    from rigctl.antiskid.common import LowPass

    rng = np.random.default_rng(5)
    dts = [1e-3, 1e-3 + 2e-19, 0.999e-3, 0.0, -0.0, -1e-3, math.nan, 2e-3, 5e-4]
    for tau in (0.004, 0.0, 0.05):
        a, b = LowPass(tau), common_reference.LowPass(tau)
        for k in range(3000):
            if k == 1500:
                a.tau_s = b.tau_s = 0.5 * tau + 0.001
            x = (
                float(rng.choice([rng.normal(0.0, 10.0), math.nan, math.inf]))
                if rng.random() < 0.01
                else float(rng.normal(0.0, 10.0))
            )
            dt = float(rng.choice(dts))
            assert _bits(a.update(x, dt)) == _bits(b.update(x, dt)), (tau, k)
            assert _bits(a.value) == _bits(b.value)
        assert a == LowPass(a.tau_s, a.value)  # the kept fractions are no part of its equality
