"""The ends of the manoeuvre schema's speed and mass ranges run like any other manoeuvre.

Regressions:
- at the lowest V0 (5 km/h) the drive's spin-up overshoot is 10 % or more of V0, and a purely relative
  overspeed margin of 10 % tripped the run on a healthy spin-up;
- the overshoot grows with the load's inertia (the simulated drive's plain PI loop: 0.07–0.20 m/s at 12 t,
  0.10–0.36 m/s at 25 t), and the 0.2 m/s floor under that margin tripped healthy spin-ups to 15–40 km/h at
  22.5 t ("overspeed: roller 2.73 m/s > 2.73 m/s" at 20 km/h);
- at 5 km/h, 16 t, the anti-skid controller's first-application knee test fired on the encoders' noise in the
  brake's first cycle and left its force target at the observed force then (−0.008 N), from which it could
  never climb: no brake at all for 120 s, ended by the brake timeout.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from rigctl.control.manoeuvre import MAX_AXLE_LOAD_T, MIN_AXLE_LOAD_T, MIN_SPEED_KMH, Manoeuvre
from rigctl.control.runner import RunResult


@pytest.mark.parametrize(
    ("v0_kmh", "axle_load_t"),
    [
        (MIN_SPEED_KMH, MIN_AXLE_LOAD_T),
        (MIN_SPEED_KMH, 12.0),
        (MIN_SPEED_KMH, 16.0),
        (MIN_SPEED_KMH, MAX_AXLE_LOAD_T),
        (20.0, 22.5),
        (30.0, MAX_AXLE_LOAD_T),
    ],
)
def test_low_speeds_at_any_load_brake_and_end_ok(
    run_lockstep: Callable[..., RunResult],
    manoeuvre: Callable[..., Manoeuvre],
    v0_kmh: float,
    axle_load_t: float,
) -> None:
    m = manoeuvre(v0_kmh=v0_kmh, axle_load_t=axle_load_t)
    s = run_lockstep(m, "dry").summary
    assert s["result"] == "ok" and s["exit_code"] == 0, s["cause"]
    assert s["s_stop_m"] > 0.0 and s["wheel_lock_s"] <= 0.1
    # braked, not crept to a stop: a dry stop from these speeds takes 0.3-2.5 s with the 1 s ramp
    assert s["t_stop_s"] < 4.0, s["t_stop_s"]
