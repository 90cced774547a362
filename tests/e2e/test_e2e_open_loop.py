"""A dry manoeuvre without anti-skid, through the whole stack (CAN, drivers, loop, plant), against the offline
model started from the same speed with the same pressure law."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from rigctl.config import RigConfig
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.runner import RunResult
from rigctl.model.friction import make_law
from rigctl.model.offline import simulate_brake
from rigctl.model.similitude import axle_load_t_to_rig_kg


@pytest.mark.parametrize(("v0_kmh", "pressure_bar"), [(50, 3.0), (100, 4.0)])
def test_dry_open_loop_matches_offline_model(
    run_lockstep: Callable[..., RunResult],
    manoeuvre: Callable[..., Manoeuvre],
    rig: RigConfig,
    v0_kmh: float,
    pressure_bar: float,
) -> None:
    m = manoeuvre(
        v0_kmh=v0_kmh, brake={"pressure_bar": pressure_bar, "ramp_s": 1.0}, antiskid={"enabled": False}
    )
    res = run_lockstep(m, "dry")
    s = res.summary
    assert s["result"] == "ok" and s["exit_code"] == 0, s
    assert s["wheel_lock_s"] == 0.0
    cols = {k: np.asarray(v) for k, v in res.loop.columns.items()}
    i0 = int(np.argmax(cols["phase"] == "brake"))
    v_brake = float(cols["roller_speed_mps"][i0])
    off = simulate_brake(
        rig.plant, axle_load_t_to_rig_kg(12), make_law("fingberg", 0.4), v_brake, pressure_bar=pressure_bar
    )
    assert not off.slid
    assert s["s_stop_m"] == pytest.approx(off.s_stop_from_ramp_m, rel=0.02)
    assert s["t_stop_s"] == pytest.approx(off.t_stop_from_ramp_s, rel=0.02)


def test_phases_in_order_and_brake_only_after_torque_off(
    run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre]
) -> None:
    res = run_lockstep(manoeuvre(brake={"pressure_bar": 3.0}), "dry")
    phases = [e.text for e in res.loop.events if e.text.startswith("phase")]
    assert phases == [
        "phase preflight -> spinup",
        "phase spinup -> settle",
        "phase settle -> coast",
        "phase coast -> brake",
        "phase brake -> release",
        "phase release -> done",
    ]
    cols = res.loop.columns
    for ph, p, torque in zip(cols["phase"], cols["pressure_cmd_bar"], cols["drive_torque_nm"], strict=True):
        assert p == 0.0 or 1.0 <= p <= 8.0
        if ph in ("spinup", "settle"):
            assert p == 0.0
        if p > 0.0:
            assert abs(torque) < 1e-6, "brake applied while the drive still drives"
    assert res.loop.interlocks.blocked_by_drive == 0


def test_eight_bar_without_antiskid_locks_the_wheel(
    run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre]
) -> None:
    """The reason the rig has anti-skid: 8 bar is far beyond what 0.14 adhesion carries. A deliberate sliding
    test raises the manoeuvre's wheel-lock limit; with the default limit the watchdog stops it."""
    res = run_lockstep(manoeuvre(antiskid={"enabled": False}, wheel_lock_limit_s=60.0), "contaminated")
    assert res.summary["result"] == "ok"
    assert res.summary["wheel_lock_s"] > 0.5
    assert res.summary["max_creepage"] > 0.5


def test_default_wheel_lock_limit_stops_an_unprotected_slide(
    run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre]
) -> None:
    res = run_lockstep(manoeuvre(antiskid={"enabled": False}), "contaminated")
    s = res.summary
    assert s["result"] == "fault" and s["trip"]["kind"] == "wheel_lock", s["cause"]
    assert s["rest_confirmed"]
