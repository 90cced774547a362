"""The watchdog's valve-pressure rate check (``watchdog._ValveRateCheck``) is a hot path (every valve frame,
eleven lags): its fast judgement must give the verdicts of the plain scan as first written
(``valve_rate_reference.py``), frame for frame and word for word (the trip text names the band), on the
runs a rig makes and on inputs no rig makes. Healthy and faulty valves (stuck, slow, vented by the e-stop,
spikes, noise bursts, frozen readings, dropped and bunched frames), a wall clock's stalls, set-points out of
time order or not finite (where the check falls back to the plain scan), and runs long enough that the
set-point lists are cut at their front. And the brake-force cross-check's highest recent pressure, a sliding
maximum, against ``max()`` of the window."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import pytest
from valve_rate_reference import ReferenceValveRateCheck

from rigctl.base.trips import Trip
from rigctl.control.watchdog import WatchdogParams, _ValveRateCheck


def _params(rng: random.Random) -> WatchdogParams:
    p = WatchdogParams(overspeed_mps=60.0)
    return replace(
        p,
        valve_time_constant_s=rng.choice((0.05, 0.05, 0.02, 0.2, 0.0)),
        valve_dead_time_s=rng.choice((0.015, 0.015, 0.0, 0.06)),
        reading_delay_s=rng.choice((0.0, 0.0, 0.003)),
        valve_noise_bar=rng.choice((0.1, 0.1, 0.02)),
        valve_max_bar=rng.choice((8.0, 8.0, 5.0)),
        valve_frame_s=rng.choice((0.002, 0.002, 0.001, 0.005)),
    )


def _run(seed: int, cycles: int, disorder: bool = False) -> tuple[int, int, _ValveRateCheck]:
    """Drive both checks with one random rig run; every verdict must be equal. Returns (frames judged,
    trips, the fast check)."""
    rng = random.Random(seed)
    p = _params(rng)
    ref, fast = ReferenceValveRateCheck(p), _ValveRateCheck(p)
    frame_every = max(1, round(p.valve_frame_s / 0.001))
    speed = rng.choice((1.0, 1.0, 0.7, 1.6, 0.3, 4.0))  # the plant's valve against the rig config's
    tau = max(p.valve_time_constant_s * speed, 1e-4)
    dead = p.valve_dead_time_s * speed
    t = 0.0
    cmd = 0.0
    p_true = 0.0
    cmds: list[tuple[float, float]] = []
    frames = 0
    judged = trips = 0
    exhaust = False
    fault = None
    fault_until = 0.0
    for k in range(cycles):
        # the clock: 1 ms, with a wall clock's jitter and stalls now and then
        dt = 0.001
        if rng.random() < 0.02:
            dt = rng.choice((0.0015, 0.004, 0.03, 0.25))
        if disorder and rng.random() < 0.01:
            dt = -rng.choice((0.0005, 0.01, 0.05))
        t += dt
        # the set-point: steps, ramps, an anti-skid's modulation, nothing
        r = rng.random()
        if r < 0.01:
            cmd = rng.choice((0.0, -0.0, 0.5, 2.0, 4.0, 8.0, 9.0, rng.uniform(0.0, 8.0)))
        elif r < 0.3 and cmd > 0.0:
            cmd = max(0.0, cmd + rng.uniform(-0.3, 0.3))
        if disorder and rng.random() < 0.002:
            cmd = rng.choice((math.nan, math.inf, -0.0))
        cmds.append((t, cmd))
        # the plant's valve (its own speed), the exhaust, the faults
        target = 0.0
        for tc, pc in reversed(cmds):
            if tc <= t - dead:
                target = min(pc, p.valve_max_bar) if math.isfinite(pc) else 0.0
                break
        if rng.random() < 0.002:
            exhaust = not exhaust
        if exhaust:
            target = 0.0
        p_true += (target - p_true) * (1.0 - math.exp(-max(dt, 0.0) / tau))
        if fault is None and rng.random() < 0.004:
            fault, fault_until = (
                rng.choice(("spike", "burst", "frozen", "stuck", "nan", "drop")),
                t + rng.uniform(0.002, 0.2),
            )
            frozen_at = p_true
        if fault is not None and t > fault_until:
            fault = None
        # a frame now and then (dropped, or two at once)
        if k % frame_every == 0 and fault != "drop":
            frames += rng.choice((1, 1, 1, 1, 1, 1, 1, 2)) if rng.random() < 0.05 else 1
            reading = round(p_true + rng.gauss(0.0, 0.01), 3)
            if fault == "spike" and rng.random() < 0.3:
                reading += rng.choice((-1.0, 1.0)) * rng.uniform(0.2, 5.0)
            elif fault == "burst":
                reading += rng.gauss(0.0, 0.3)
            elif fault in ("frozen", "stuck"):
                reading = frozen_at
            elif fault == "nan" and rng.random() < 0.5:
                reading = math.nan
            ex_possible = exhaust or rng.random() < 0.01
            a = ref.check(t, reading, frames, ex_possible)
            b = fast.check(t, reading, frames, ex_possible)
            assert _same(a, b), (seed, k, t, a, b)
            judged += 1
            trips += a is not None
        elif rng.random() < 0.05:  # the same frame judged again (no new frame this cycle)
            assert ref.check(t, 0.0, frames, False) is None
            assert fast.check(t, 0.0, frames, False) is None
        ref.note_command(t, cmd)
        fast.note_command(t, cmd)
        if len(cmds) > 200:
            del cmds[:100]
    return judged, trips, fast


def _same(a: Trip | None, b: Trip | None) -> bool:
    return a == b and (a is None or (a.kind, a.source, a.detail) == (b.kind, b.source, b.detail))  # type: ignore[union-attr]


@pytest.mark.parametrize("seed", range(24))
def test_fast_check_equals_the_plain_scan(seed: int) -> None:
    judged, trips, fast = _run(seed, 3000)
    assert judged > 500
    assert 0 < trips < judged  # not vacuous: both verdicts are made
    assert not fast._plain  # in time order the fast judgement ran throughout


def test_long_run_cuts_the_set_point_lists() -> None:
    judged, _, fast = _run(1234, 12_000)
    assert fast._cmd_base >= 4096  # the lists were cut twice; the stored indices followed
    assert judged > 5000


@pytest.mark.parametrize("seed", range(8))
def test_out_of_order_or_non_finite_set_points_fall_back_to_the_plain_scan(seed: int) -> None:
    _, _, fast = _run(100 + seed, 3000, disorder=True)
    assert fast._plain


@pytest.mark.parametrize("seed", range(6))
def test_highest_recent_pressure_is_the_window_maximum(seed: int) -> None:
    """The brake-force cross-check's highest recent valve reading is kept as a sliding maximum: it must be
    ``max()`` of the readings kept (the first of equals: 0.0 and -0.0 print differently), whatever the
    readings do (NaN, repeats, time running backwards on a wall clock)."""
    from types import SimpleNamespace

    from rigctl.control.watchdog import Watchdog

    rng = random.Random(seed)
    wd = Watchdog(replace(WatchdogParams(overspeed_mps=60.0), brake_force_per_bar_n=0.0))
    safety = SimpleNamespace(exhaust_open=False, estop=False, stale=False)
    force = SimpleNamespace(force_n=0.0)
    t = 0.0
    seen = 0
    for frames in range(4000):
        t += rng.choice((0.001, 0.001, 0.001, 0.0, 0.03, -0.004))
        x = rng.choice((0.0, -0.0, 1.0, 2.5, math.nan, round(rng.uniform(-0.1, 8.0), 1)))
        valve = SimpleNamespace(pressure_bar=x, frames=frames)
        wd._valve_checks(SimpleNamespace(valve=valve, safety=safety, force=force), t)  # type: ignore[arg-type]
        rec = wd._p_recent
        if rec:
            top = wd._p_recent_top[0][1]
            want = max(v for _, v in rec)
            assert top == want and math.copysign(1.0, top) == math.copysign(1.0, want), (frames, top, want)
            seen += 1
    assert seen > 3000
