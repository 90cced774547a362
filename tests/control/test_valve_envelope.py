"""The valve-tracking envelope (``watchdog._ValveEnvelope``): where any healthy valve — the rig's valve with its
lag and its dead time each anywhere in ×0.5 … ×2 — can be after the set-points actually sent. It must contain
every such valve on any command history (no false trip: dithered vent/1 bar pulses, anti-skid dumps and
re-applications, steps, ramps), and be tight enough that a valve ten times too slow leaves it as soon as the
slowest healthy valve has moved by the sensor's noise (the late detection of ``slow_valve`` after a vented
phase, +51 cycles, came from a bound that the dithered set-points at the first touch made useless)."""

from __future__ import annotations

import random

import pytest

from rigctl.control.watchdog import _ValveEnvelope
from rigctl.model.params import ValveParams
from rigctl.model.valve import Valve

TAU_S, DEAD_S = 0.05, 0.015
CYCLE_S = 0.001


def _commands(seed: int, n: int) -> list[float]:
    """Set-point histories a rig sends: dithering between vent and 1 bar at any duty, anti-skid cycles
    (apply, dump, re-apply), steps, ramps and holds, in random order."""
    rnd = random.Random(seed)
    out: list[float] = []
    while len(out) < n:
        kind = rnd.choice(("dither", "antiskid", "step", "ramp", "hold"))
        length = rnd.randint(20, 300)
        if kind == "dither":
            duty = rnd.random()
            out += [1.0 if rnd.random() < duty else 0.0 for _ in range(length)]
        elif kind == "antiskid":
            p = rnd.uniform(1.0, 8.0)
            for _ in range(length // 40 + 1):
                out += [p] * rnd.randint(5, 40) + [0.0] * rnd.randint(3, 40)
        elif kind == "step":
            out += [rnd.choice((0.0, rnd.uniform(1.0, 8.0)))] * length
        elif kind == "ramp":
            a, b = rnd.uniform(0.0, 8.0), rnd.uniform(0.0, 8.0)
            out += [a + (b - a) * i / length for i in range(length)]
        else:
            out += [out[-1] if out else 0.0] * length
    return out[:n]


def _excursion(cmd: list[float], tau_s: float, dead_s: float) -> float:
    """How far (bar) a valve with this lag and dead time, fed ``cmd`` one per cycle, gets outside the
    envelope of the rig's valve (``TAU_S``, ``DEAD_S``), judged each cycle on the reading taken then."""
    env = _ValveEnvelope(TAU_S, DEAD_S, 1.0, 8.0, CYCLE_S)
    valve = Valve(ValveParams(time_constant_s=tau_s, dead_time_s=dead_s), CYCLE_S)
    worst = 0.0
    for k, c in enumerate(cmd):
        t = k * CYCLE_S
        lo, hi = env.bounds(t, CYCLE_S)
        p = valve.pressure_bar
        worst = max(worst, lo - p, p - hi)
        env.note_command(t, c)
        valve.step(c)
    return worst


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_healthy_valve_stays_inside(seed: int) -> None:
    """Lags and dead times at the family's corners and between the envelope's lag grid: none gets outside by
    more than 0.002 bar (measured: 0.0009 over 8 seeds × 63 valves), against a margin of 0.1 bar."""
    cmd = _commands(seed, 2500)
    worst = max(
        _excursion(cmd, TAU_S * tf, DEAD_S * df)
        for tf in (0.5, 0.6, 0.85, 1.0, 1.3, 1.75, 2.0)
        for df in (0.5, 0.75, 1.3, 2.0)
    )
    assert worst < 0.002


def test_a_ten_times_slower_valve_leaves_it_at_the_first_touch() -> None:
    """Vented for 0.3 s, then the first touch of the brake: the set-point dithered between vent and 1 bar
    (as the anti-skid controller does for the first ~60 ms), then held at 1 bar. A ×10 slow valve has not
    moved after 0.15 s; the envelope demands a rise 0.1 bar above it within 30 ms of the slowest healthy
    valve's dead time — which the old bound (the lowest set-point of a window: 0 while it dithers) never did
    until the dithering stopped."""
    rnd = random.Random(5)
    cmd = [0.0] * 300 + [1.0 if rnd.random() < 0.6 else 0.0 for _ in range(60)] + [1.0] * 100
    env = _ValveEnvelope(TAU_S, DEAD_S, 1.0, 8.0, CYCLE_S)
    slow = Valve(ValveParams(time_constant_s=10 * TAU_S, dead_time_s=10 * DEAD_S), CYCLE_S)
    slowest_healthy = Valve(ValveParams(time_constant_s=2 * TAU_S, dead_time_s=2 * DEAD_S), CYCLE_S)
    left = healthy_moved = None
    for k, c in enumerate(cmd):
        t = k * CYCLE_S
        lo, _ = env.bounds(t, CYCLE_S)
        if left is None and slow.pressure_bar < lo - 0.1:
            left = t
        if healthy_moved is None and slowest_healthy.pressure_bar > 0.1:
            healthy_moved = t
        env.note_command(t, c)
        slow.step(c)
        slowest_healthy.step(c)
    assert healthy_moved is not None and left is not None
    assert 0.3 < left < 0.36  # while the set-point still dithers
    # no later than a few cycles after any healthy valve is 0.1 bar above the slow one's 0.000 bar
    assert left <= healthy_moved + 0.015


def test_before_the_first_command_the_valve_was_vented() -> None:
    env = _ValveEnvelope(TAU_S, DEAD_S, 1.0, 8.0, CYCLE_S)
    assert env.bounds(0.0, CYCLE_S) == (0.0, 0.0)
    env.note_command(0.0, 8.0)
    lo, hi = env.bounds(0.002, CYCLE_S)
    assert lo == 0.0 and hi == 0.0  # the fastest healthy valve's dead time (7.5 ms) has not passed
    lo, hi = env.bounds(0.03, CYCLE_S)
    assert lo == 0.0 and hi > 4.0  # the fastest one is well on its way, the slowest has not started


def test_an_ideal_valve_config() -> None:
    """``time_constant_s: 0`` and ``dead_time_s: 0`` are valid: the pressure is the set-point at once."""
    env = _ValveEnvelope(0.0, 0.0, 1.0, 8.0, CYCLE_S)
    env.note_command(0.0, 0.0)
    env.note_command(0.001, 5.0)
    lo, hi = env.bounds(0.0015, CYCLE_S)
    assert lo <= 5.0 <= hi
    assert lo <= 0.0  # the reading may be a cycle old


@pytest.mark.parametrize(
    ("tau_s", "dead_s", "mu0"),
    [(0.07, 0.02, 0.4), (0.1, 0.0075, 0.07), (0.025, 0.03, 0.4), (0.025, 0.0075, 0.07)],
)
def test_healthy_valves_of_the_family_brake_without_a_trip(tau_s: float, dead_s: float, mu0: float) -> None:
    """The whole stack with the simulated valve anywhere in the healthy family (its lag and dead time
    ×0.5 … ×2 of the rig config's, which rigctl's checks assume): the manoeuvre ends ``ok``, anti-skid
    pulsing included. (The first of these also ended in a false "drive implausible (frozen)" at the stop:
    the drive read 0 while the encoder's window still averaged the last 0.02 m/s of the deceleration.)"""
    from rigctl.config import load_rig_config
    from rigctl.control.manoeuvre import Manoeuvre
    from rigctl.control.runner import RunOptions, run_manoeuvre
    from rigctl.sim.scenario import Scenario

    m = Manoeuvre.model_validate(
        {"name": "spread", "v0_kmh": 50, "axle_load_t": 12, "spinup": {"settle_s": 0.2, "coast_s": 0.05}}
    )
    rig = load_rig_config()
    valve = rig.sim.valve.model_copy(update={"time_constant_s": tau_s, "dead_time_s": dead_s})
    rig = rig.model_copy(update={"sim": rig.sim.model_copy(update={"valve": valve})})
    res = run_manoeuvre(m, rig, RunOptions(backend="sim", clock="lockstep", scenario=Scenario(mu0=mu0)))
    assert res.summary["result"] == "ok", res.summary.get("cause")
