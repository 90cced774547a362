"""The estimator's state built by slot stores (pure Python, every cycle) equals the dataclass constructor's."""

from __future__ import annotations

import dataclasses
import math
import random

import pytest

from rigctl.control import estimator as est_mod
from rigctl.control.estimator import Estimator, EstimatorParams


def _run(fast: bool, monkeypatch: pytest.MonkeyPatch) -> list[tuple[object, ...]]:
    monkeypatch.setattr(est_mod, "_FAST_STATE", fast)
    e = Estimator(
        EstimatorParams(
            wheel_radius_m=0.46, roller_radius_m=0.5, wheel_inertia_kgm2=110.0, braking_radius_m=0.25
        )
    )
    rng = random.Random(3)
    out = []
    t = 0.0
    for k in range(400):
        t += rng.choice([0.001, 0.001, 0.0, 0.0011, -0.0005])
        if k == 100:
            e.mark_brake_start(1.25)
        e.pressure_cmd_bar = rng.choice([0.0, 3.5, -0.0, 8.0])
        v = rng.choice([0.0, -0.0, 0.03, 41.6, math.nan, rng.uniform(-1.0, 42.0)])
        st = e.update(
            t,
            wheel_speed_mps=v,
            roller_speed_mps=rng.uniform(0.0, 42.0),
            roller_angle_rad=rng.uniform(0.0, 900.0),
            brake_force_n=rng.choice([0.0, 1.5e4, math.inf]),
            pressure_bar=rng.uniform(0.0, 6.0),
            valid=rng.random() < 0.9,
        )
        assert type(st) is est_mod.RigState
        out.append(tuple((type(x), repr(x)) for x in dataclasses.astuple(st)))
    return out


def test_fast_state_equals_the_constructor(monkeypatch: pytest.MonkeyPatch) -> None:
    from rigctl.base.build import compiled_modules

    if "rigctl.base.state" not in compiled_modules():
        assert est_mod._FAST_STATE  # a plain slots class: the fast build is the one that runs
    assert _run(True, monkeypatch) == _run(False, monkeypatch)
