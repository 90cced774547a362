"""The ends of the manoeuvre schema's speed and mass ranges run like any other manoeuvre.

Regression: at the lowest V0 (5 km/h) the drive's spin-up overshoot (~0.06 m/s, the same in m/s at any V0)
is 10 % of V0, and a purely relative overspeed margin of 10 % tripped the run on a healthy spin-up.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from rigctl.control.manoeuvre import MIN_AXLE_LOAD_T, MIN_SPEED_KMH, Manoeuvre
from rigctl.control.runner import RunResult


@pytest.mark.parametrize("axle_load_t", [MIN_AXLE_LOAD_T, 12.0])
def test_the_lowest_speed_brakes_and_ends_ok(
    run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre], axle_load_t: float
) -> None:
    m = manoeuvre(v0_kmh=MIN_SPEED_KMH, axle_load_t=axle_load_t)
    s = run_lockstep(m, "dry").summary
    assert s["result"] == "ok" and s["exit_code"] == 0, s["cause"]
    assert s["s_stop_m"] > 0.0 and s["wheel_lock_s"] <= 0.1
