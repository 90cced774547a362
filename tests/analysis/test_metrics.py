"""The run summary's metrics against closed-form answers of a synthetic braking run."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigctl.analysis.metrics import STOP_SPEED_MPS, adhesion_utilisation, compute_summary
from rigctl.runlog.reader import records_to_columns
from rigctl.runlog.synthetic import SyntheticRun


def columns(spec: SyntheticRun) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    cycles = list(spec.cycles())
    times = [round(float(s["t_s"]) * 1e9) for s, _ in cycles]
    return records_to_columns(times, [s for s, _ in cycles]), records_to_columns(
        times, [t for _, t in cycles]
    )


def test_constant_deceleration_stop_time_distance_and_decel() -> None:
    spec = SyntheticRun(v0_mps=10.0, decel_mps2=2.0)
    state, _ = columns(spec)
    out = compute_summary(state)
    assert out["t_stop_s"] == pytest.approx(spec.brake_to_stop_s(), abs=1e-9)
    assert out["s_stop_m"] == pytest.approx(spec.brake_to_stop_m(), abs=1e-6)
    assert out["mean_decel_mps2"] == pytest.approx(2.0, rel=1e-9)
    assert out["max_creepage"] == pytest.approx(0.002)
    assert out["wheel_lock_s"] == 0.0


def test_wheel_lock_counts_only_while_the_roller_is_above_half_a_metre_per_second() -> None:
    # locked from 1.0 s to 2.0 s after brake application: roller 8 → 6 m/s, all above 0.5 m/s
    spec = SyntheticRun(v0_mps=10.0, decel_mps2=2.0, lock_from_s=1.0, lock_to_s=2.0)
    out = compute_summary(columns(spec)[0])
    assert out["wheel_lock_s"] == pytest.approx(1.0, abs=2e-3)
    assert out["max_creepage"] == 1.0
    # locked from 4.8 s (roller 0.4 m/s) to the stop: below 0.5 m/s, not counted
    late = SyntheticRun(v0_mps=10.0, decel_mps2=2.0, lock_from_s=4.8, lock_to_s=9.0)
    assert compute_summary(columns(late)[0])["wheel_lock_s"] == 0.0


def test_no_brake_phase_gives_nan_and_no_stop_gives_nan_times() -> None:
    state, _ = columns(SyntheticRun())
    coast_only = {k: v[:100] for k, v in state.items()}
    assert all(math.isnan(v) for v in compute_summary(coast_only).values())
    never_stops = {k: v[: len(v) // 2] for k, v in state.items()}
    out = compute_summary(never_stops)
    assert math.isnan(out["t_stop_s"]) and math.isnan(out["s_stop_m"]) and math.isnan(out["mean_decel_mps2"])
    assert out["max_creepage"] == pytest.approx(0.002)


@settings(max_examples=12, deadline=None)
@given(
    v0=st.floats(1.0, 20.0),
    decel=st.floats(0.5, 5.0),
    dt=st.sampled_from([5e-4, 1e-3, 2e-3]),
)
def test_stop_time_does_not_depend_on_the_loop_rate(v0: float, decel: float, dt: float) -> None:
    spec = SyntheticRun(v0_mps=v0, decel_mps2=decel, dt_s=dt)
    out = compute_summary(columns(spec)[0])
    assert out["t_stop_s"] == pytest.approx((v0 - STOP_SPEED_MPS) / decel, abs=1e-6)
    assert out["s_stop_m"] == pytest.approx(spec.brake_to_stop_m(), abs=1e-5)


def test_adhesion_utilisation_from_truth() -> None:
    # the synthetic plant uses 80 % of the adhesion limit while rolling
    state, truth = columns(SyntheticRun(v0_mps=5.0, decel_mps2=2.0))
    assert adhesion_utilisation(state, truth) == pytest.approx(0.8, abs=1e-3)
    # without forces, the mu / mu_peak fallback gives the same answer
    no_forces = {k: v for k, v in truth.items() if k not in ("creep_force_n", "adhesion_limit_n")}
    assert adhesion_utilisation(state, no_forces) == pytest.approx(0.8, abs=1e-3)
    assert math.isnan(adhesion_utilisation(state, {}))
