"""Each controller on a few bench cells in lockstep on the full stack (simulated plant on the virtual bus).

Assertions are on what the bench judges: stop distance against the oracle's ideal stop, and wheel-lock time
(wheel below 10 % of the roller speed while the roller is above 0.5 m/s, as the run summary counts it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from rigctl.campaign.bench import BenchCell, patch_cell, run_cell
from rigctl.campaign.harness import AdhesionStep

DRY_50 = BenchCell("mu0.4 50km/h 12t", 50.0, 12.0, 0.4)
WET_100 = BenchCell("mu0.2 100km/h 16t", 100.0, 16.0, 0.2)
LOW_50 = BenchCell("mu0.07 50km/h 12t", 50.0, 12.0, 0.07)
PATCH_100 = patch_cell(100.0, 16.0)


@pytest.mark.slow
@pytest.mark.parametrize("cell", [WET_100, LOW_50, PATCH_100], ids=lambda c: c.name)
def test_default_brakes_near_the_ideal_without_locking(cell: BenchCell) -> None:
    """The acceptance on three cells: wet rail, very low adhesion, and the dry rail with a μ0 0.07 patch
    (the controller must learn the low peak on the patch and climb back fast when it ends)."""
    r = run_cell(cell, "default", plant="stack")
    assert r.stopped
    assert r.wheel_lock_s <= 0.1
    assert r.ratio <= 1.10
    assert r.ratio >= 0.999  # the oracle is a bound: nothing stops shorter


@pytest.mark.slow
def test_adhesion_without_roller_signal_brakes_without_locking() -> None:
    r = run_cell(WET_100, "adhesion-wheelref", plant="stack")
    assert r.stopped and r.wheel_lock_s <= 0.1
    assert r.ratio <= 1.20


@pytest.mark.slow
def test_wsp_prevents_lock_but_brakes_further_than_the_adhesion_seeker() -> None:
    wsp = run_cell(DRY_50, "wsp", plant="stack")
    best = run_cell(DRY_50, "default", plant="stack")
    assert wsp.stopped and wsp.wheel_lock_s <= 0.1
    assert wsp.ratio <= 1.6
    assert best.s_stop_m < wsp.s_stop_m


@pytest.mark.slow
def test_no_antiskid_locks_the_wheel_at_low_adhesion() -> None:
    r = run_cell(BenchCell("mu0.14 50km/h 12t", 50.0, 12.0, 0.14), "none", plant="stack")
    assert r.wheel_lock_s > 1.0
    assert r.ratio > 1.5


@pytest.mark.slow
def test_first_application_stops_at_the_knee_on_dry_rail_at_low_speed() -> None:
    """Dry rail at 50 km/h, 12 t: the peak creepage (0.23 %) is below the prior's knee, so before the stiffness
    knee the first application slid over the peak (1.048 x ideal on the stack); σ under ``follow_sigma_knee``
    now stops the demand at the force reached, without a slide."""
    r = run_cell(DRY_50, "default", plant="stack")
    assert r.stopped and r.wheel_lock_s == 0.0
    assert r.ratio <= 1.03


@pytest.mark.slow
def test_wet_rail_at_low_speed_does_not_slide_on_a_stiffness_read_from_noise() -> None:
    """μ0 0.14 at 50 km/h, 22.5 t: below ~3 m/s the encoders' slide noise is larger than the steep part's slide,
    σ read 'steep' on the flat top and the controller climbed into a slide every 0.35 s (1.094 x ideal, 8
    dumps); with σ unknown there, one slide and ≤ 1.07."""
    r = run_cell(BenchCell("mu0.14 50km/h 22.5t", 50.0, 22.5, 0.14), "default", plant="stack")
    assert r.stopped and r.wheel_lock_s <= 0.1
    assert r.ratio <= 1.07
    assert r.dumps <= 3


@pytest.mark.slow
def test_a_peak_learned_on_low_rail_is_probed_away_when_the_rail_recovers_at_low_speed() -> None:
    """μ0 0.1 → 0.4 at 8 m, 50 km/h, 22.5 t, 0.3 s ramp. At 5 m/s and 25 % of the dry peak the stack reads σ
    0.45–0.5 on the (linear) dry contact: neither the steep part (0.7) nor a top, so the "curve has changed"
    test never fired and the μ0 0.1 rail's peak was held on the dry rail (1.41 × ideal). The periodic probe
    finds that the force follows past that peak, forgets it and climbs to the demand (1.107 × ideal); since issue
    12's eighth round the creepage falling at the learned peak's force (0.50 → 0.23 of ξ* within 50 ms of the
    rail's recovery, ``creep_fall``) says so at once: 1.053."""
    cell = BenchCell(
        "recovery 0.1-0.4 50km/h 22.5t ramp0.3",
        50.0,
        22.5,
        0.1,
        adhesion=(AdhesionStep(8.0, None, 0.4),),
        ramp_s=0.3,
        kind="recovery",
    )
    r = run_cell(cell, "default", plant="stack")
    assert r.stopped and r.wheel_lock_s <= 0.1
    assert r.ratio <= 1.08


def test_the_last_centimetres_of_a_low_adhesion_stop_do_not_lock_the_wheel(tmp_path: Path) -> None:
    """Below its minimum speed the controller cannot read creepage; passing the full demand there locked the
    wheel for the stop's last 0.3 m/s (1.15 s of a sliding wheel at μ0 0.03 by the plant's truth, while the
    summary's lock time, counted above 0.5 m/s, said 0). After a slide it now holds F*'s torque."""

    from rigctl.testing import run_lockstep

    manoeuvre = {
        "name": "low-speed-end",
        "v0_kmh": 50,
        "axle_load_t": 12,
        "brake": {"pressure_bar": 8.0, "ramp_s": 1.0},
        "antiskid": {"enabled": True, "controller": "default"},
    }
    run = run_lockstep(manoeuvre, {"friction_law": "fingberg", "mu0": 0.03}, log_dir=tmp_path)
    assert run.result == "ok", run.cause
    assert _truth_lock_s(run, above_mps=0.05) <= 0.05


@pytest.mark.parametrize(
    ("release", "hold"),
    [(True, True), (False, True), (False, False)],
    ids=["release", "hold-only", "neither"],
)
def test_a_lock_beginning_below_the_minimum_speed_lets_the_brake_go(
    tmp_path: Path, release: bool, hold: bool
) -> None:
    """Below ``min_speed_mps`` the controller holds F*'s torque; at μ0 0.02 that torque (0.45 bar mean, made by
    1-bar pulses) locked the wheel from 0.24 m/s to the stop — 0.32 s above the fault campaign's 0.2 m/s, and
    at 50 km/h 0.65 s, which the campaign judges unsafe (`rigctl bench faults --mu0 0.02`). A lock beginning
    there now vents until the wheel turns again and takes F* down (``low_speed_release_ratio``). Issue 12's
    seventh round made the hold itself keep the torque trim and last to the end of the brake
    (``low_speed_hold_trim``, ``low_speed_hold_latch``; the lock came from the trim dropped at 0.3 m/s and a
    cycle of full demand when the speed dithered back above it): with either safeguard the wheel turns; with
    both off the lock is back (0.46 s), which is what this test guards against."""

    from rigctl.testing import run_lockstep

    params: dict[str, object] = {} if release else {"low_speed_release_ratio": 0.0}
    if not hold:
        params.update(low_speed_hold_trim=False, low_speed_hold_latch=False)
    manoeuvre = {
        "name": "low-speed-lock",
        "v0_kmh": 20,
        "axle_load_t": 12,
        "spinup": {"settle_s": 0.2, "coast_s": 0.05},
        "antiskid": {"enabled": True, "controller": "default", "params": params},
    }
    run = run_lockstep(manoeuvre, {"friction_law": "fingberg", "mu0": 0.02}, log_dir=tmp_path)
    assert run.result == "ok", run.cause
    lock_s = _truth_lock_s(run, above_mps=0.2)
    if release or hold:
        assert lock_s <= 0.05
    else:
        assert lock_s > 0.2


def _truth_lock_s(run: Any, above_mps: float) -> float:
    """The plant's truth: seconds of a locked wheel while the roller turns faster than ``above_mps``."""
    import numpy as np

    truth = run.log().truth
    moving = np.asarray(truth["roller_speed_mps"]) > above_mps
    locked = np.asarray(truth["wheel_locked"], dtype=bool)
    dt_s = float(np.median(np.diff(np.asarray(truth["t_s"]))))
    return float((locked & moving).sum() * dt_s)
