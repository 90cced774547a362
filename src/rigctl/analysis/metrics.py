"""The run summary's metrics, from ``/rig/state`` columns: one function for the runner and for ``rigctl report``.

Why one function: ``rigctl run --json`` computes the summary from the samples it holds in memory, ``rigctl
report`` from the samples it reads back from the MCAP file; both call ``compute_summary`` on the same columns,
so the two agree exactly (JSON floats round-trip exactly).

Counting convention (the issue's "from brake application to roller stop"):
- brake application is the first sample whose ``phase`` is ``"brake"``;
- roller stop is the first sample after it with ``roller_speed_mps < STOP_SPEED_MPS``; the stop instant and
  distance are interpolated linearly between that sample and the one before, so they do not depend on the
  loop rate;
- ``mean_decel_mps2`` is the roller speed lost from brake application to stop over ``t_stop_s``;
- ``max_creepage`` and ``wheel_lock_s`` are taken over the samples from brake application to stop (or to the
  end of the log if the roller never stopped; then ``t_stop_s``, ``s_stop_m`` and ``mean_decel_mps2`` are NaN);
- ``v0_actual_kmh`` is the roller speed at brake application, at full scale: the speed the stop really began
  from (the drive's spin-up lands within a band around V0);
- ``s_stop_norm_m`` is ``s_stop_m`` normalised to the nominal V0 as CEN/TR 17315 does for WSP tests,
  s·(V0/V0_actual)² (the distance scales with V² at a given deceleration), given the nominal V0.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from rigctl.model.similitude import rig_mps_to_kmh

STOP_SPEED_MPS = 0.05
"""Roller speed below which the rig counts as stopped (the runner's stop detection uses it too)."""
LOCK_SPEED_RATIO = 0.1
"""A wheel turning slower than this fraction of the roller speed counts as locked..."""
LOCK_MIN_ROLLER_MPS = 0.5
"""...while the roller turns faster than this (near standstill the ratio means nothing)."""

SUMMARY_KEYS = (
    "t_stop_s",
    "s_stop_m",
    "mean_decel_mps2",
    "max_creepage",
    "wheel_lock_s",
    "v0_actual_kmh",
    "s_stop_norm_m",
)

STATE_FIELDS_USED = ("t_s", "phase", "roller_speed_mps", "wheel_speed_mps", "creepage", "distance_m")
"""The ``/rig/state`` fields ``compute_summary`` reads (and ``adhesion_utilisation``'s brake window)."""
TRUTH_FIELDS_USED = ("creep_force_n", "adhesion_limit_n", "mu", "mu_peak")
"""The ``/sim/truth`` fields ``adhesion_utilisation`` reads."""
METRIC_FIELDS = (*STATE_FIELDS_USED, *TRUTH_FIELDS_USED)
"""What a report needs from a log's record topics: ``read_run(path, fields=METRIC_FIELDS)`` reads only these
(less memory and time on a big log)."""

Columns = Mapping[str, np.ndarray]


def _nan_summary() -> dict[str, float]:
    return dict.fromkeys(SUMMARY_KEYS, math.nan)


def brake_window(cols: Columns) -> tuple[int, int, bool] | None:
    """(first brake sample, last sample counted, stopped) or None if the run never reached the brake phase."""
    phase = np.asarray(cols["phase"])
    braking = np.flatnonzero(phase == "brake")
    if braking.size == 0:
        return None
    i0 = int(braking[0])
    roller = np.asarray(cols["roller_speed_mps"], dtype=float)
    below = np.flatnonzero(roller[i0:] < STOP_SPEED_MPS)
    if below.size == 0:
        return i0, roller.size - 1, False
    return i0, i0 + int(below[0]), True


def compute_summary(cols: Columns, v0_nominal_mps: float | None = None) -> dict[str, float]:
    """``t_stop_s``, ``s_stop_m``, ``mean_decel_mps2``, ``max_creepage``, ``wheel_lock_s``, ``v0_actual_kmh``
    and ``s_stop_norm_m`` (see module doc; the last needs the nominal ``v0_nominal_mps``, rig scale).

    ``cols`` holds the ``/rig/state`` fields as equal-length arrays, at least ``t_s``, ``phase``,
    ``roller_speed_mps``, ``wheel_speed_mps``, ``creepage`` and ``distance_m``. Values are plain floats.
    """
    window = brake_window(cols)
    if window is None:
        return _nan_summary()
    i0, i_end, stopped = window
    t = np.asarray(cols["t_s"], dtype=float)
    roller = np.asarray(cols["roller_speed_mps"], dtype=float)
    wheel = np.asarray(cols["wheel_speed_mps"], dtype=float)
    creep = np.asarray(cols["creepage"], dtype=float)
    dist = np.asarray(cols["distance_m"], dtype=float)

    out = _nan_summary()
    if stopped:
        if i_end > i0:
            v_a, v_b = roller[i_end - 1], roller[i_end]
            frac = (v_a - STOP_SPEED_MPS) / (v_a - v_b) if v_a != v_b else 1.0
            frac = min(max(frac, 0.0), 1.0)
            t_stop = t[i_end - 1] + frac * (t[i_end] - t[i_end - 1])
            s_stop = dist[i_end - 1] + frac * (dist[i_end] - dist[i_end - 1])
        else:  # braking began below the stop speed
            t_stop, s_stop = t[i0], dist[i0]
        out["t_stop_s"] = float(t_stop - t[i0])
        out["s_stop_m"] = float(s_stop - dist[i0])
        out["mean_decel_mps2"] = (
            float((roller[i0] - STOP_SPEED_MPS) / out["t_stop_s"]) if out["t_stop_s"] > 0 else math.nan
        )
    sl = slice(i0, i_end + 1)
    window_creep = creep[sl]
    finite = window_creep[np.isfinite(window_creep)]
    out["max_creepage"] = float(finite.max()) if finite.size else math.nan
    # only samples whose inputs were valid: a failed wheel encoder reads 0 and is not a locked wheel
    valid = np.asarray(cols["valid"], dtype=bool)[sl] if "valid" in cols else np.ones(len(t[sl]), dtype=bool)
    out["wheel_lock_s"] = wheel_lock_s(t[sl], roller[sl], wheel[sl], valid)
    v0_actual = float(roller[i0])
    out["v0_actual_kmh"] = rig_mps_to_kmh(v0_actual)
    if v0_nominal_mps is not None and v0_actual > 0.0:
        out["s_stop_norm_m"] = normalised_stop_m(out["s_stop_m"], v0_nominal_mps, v0_actual)
    return out


def normalised_stop_m(s_stop_m: float, v0_nominal_mps: float, v0_actual_mps: float) -> float:
    """Stop distance carried to the nominal V0: s·(V0/V0_actual)² (CEN/TR 17315's normalisation)."""
    return s_stop_m * (v0_nominal_mps / v0_actual_mps) ** 2


def sample_durations(t_s: np.ndarray) -> np.ndarray:
    """Time each sample stands for: the gap to the next sample (the last one gets the median gap)."""
    if t_s.size == 0:
        return np.zeros(0)
    if t_s.size == 1:
        return np.zeros(1)
    gaps = np.diff(t_s)
    return np.append(gaps, float(np.median(gaps)))


def wheel_lock_s(
    t_s: np.ndarray, roller_mps: np.ndarray, wheel_mps: np.ndarray, valid: np.ndarray | None = None
) -> float:
    """Time the wheel spent below ``LOCK_SPEED_RATIO`` of the roller speed while the roller was above
    ``LOCK_MIN_ROLLER_MPS``, counting only samples whose inputs were ``valid`` (when given)."""
    locked = (roller_mps > LOCK_MIN_ROLLER_MPS) & (wheel_mps < LOCK_SPEED_RATIO * roller_mps)
    if valid is not None:
        locked &= valid
    return float(np.sum(sample_durations(t_s)[locked]))


def adhesion_utilisation(state: Columns, truth: Columns) -> float:
    """How much of the available adhesion the braking used, from brake application to stop, in 0..1.

    ∫ F_creep dt / ∫ F_limit dt over the brake window, with ``creep_force_n`` and ``adhesion_limit_n`` from
    ``/sim/truth`` (the true creep force and the adhesion limit at this instant); if the truth has no forces,
    the mean of ``mu / mu_peak`` instead. NaN when there is no truth or no brake window. Truth samples are
    matched to state samples by ``log_time_ns`` (the runner writes both in the same cycle).
    """
    if "log_time_ns" not in truth or len(truth["log_time_ns"]) == 0:
        return math.nan
    window = brake_window(state)
    if window is None:
        return math.nan
    i0, i_end, _ = window
    t_lo = int(state["log_time_ns"][i0])
    t_hi = int(state["log_time_ns"][i_end])
    tt = np.asarray(truth["log_time_ns"])
    sel = (tt >= t_lo) & (tt <= t_hi)
    if not np.any(sel):
        return math.nan
    dt = sample_durations(tt[sel].astype(float) * 1e-9)
    if "creep_force_n" in truth and "adhesion_limit_n" in truth:
        used = np.abs(np.asarray(truth["creep_force_n"], dtype=float)[sel])
        limit = np.asarray(truth["adhesion_limit_n"], dtype=float)[sel]
        ok = np.isfinite(used) & np.isfinite(limit) & (limit > 0)
        den = float(np.sum(limit[ok] * dt[ok]))
        return float(np.sum(used[ok] * dt[ok]) / den) if den > 0 else math.nan
    if "mu" in truth and "mu_peak" in truth:
        ratio = (
            np.abs(np.asarray(truth["mu"], dtype=float)[sel]) / np.asarray(truth["mu_peak"], dtype=float)[sel]
        )
        ok = np.isfinite(ratio)
        return float(np.average(ratio[ok], weights=dt[ok])) if np.any(ok) and dt[ok].sum() > 0 else math.nan
    return math.nan
