"""The watchdog's valve-pressure rate check (``watchdog._ValveRateCheck``) is a hot path (every valve frame,
eleven lags): its fast judgement must give the verdicts of the plain scan as first written
(``valve_rate_reference.py``), frame for frame and word for word (the trip text names the band), on the
runs a rig makes and on inputs no rig makes. Healthy and faulty valves (stuck, slow, vented by the e-stop,
spikes, noise bursts, frozen readings, dropped and bunched frames), a wall clock's stalls, set-points out of
time order or not finite (where the check falls back to the plain scan), and runs long enough that the
set-point lists are cut at their front. And the brake-force cross-check's highest recent pressure, a sliding
maximum, against ``max()`` of the window."""

from __future__ import annotations

import bisect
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


def _run(
    seed: int, cycles: int, disorder: bool = False, cls: type[_ValveRateCheck] = _ValveRateCheck
) -> tuple[int, int, _ValveRateCheck]:
    """Drive both checks with one random rig run; every verdict must be equal. Returns (frames judged,
    trips, the fast check)."""
    rng = random.Random(seed)
    p = _params(rng)
    ref, fast = ReferenceValveRateCheck(p), cls(p)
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


class _CheckedInputs(_ValveRateCheck):
    """The fast check with its pre-check band's inputs (seventh speed pass) held to the plain windows after
    every call: the sliding extremes to ``min``/``max`` of the readings ``hist`` keeps, and the run of equal
    set-points to the list itself — every set-point from its start equals the newest, and the one before it
    does not (the run is as long as it can be: a shorter one would only be slower, so the verdicts alone
    would not show it)."""

    checked = 0
    passed = 0
    lags_run = 0

    class _Counted(dict[float, tuple[float, float, float]]):
        """The lag fractions kept by Δt, counting the look-ups: one per lag judged (after the pre-check)."""

        def get(self, dt: float, default: object = None) -> object:  # type: ignore[override]
            _CheckedInputs.lags_run += 1
            return super().get(dt, default)

    def __init__(self, p: WatchdogParams) -> None:
        super().__init__(p)
        self._fractions = self._Counted()

    def _judge(self, t_s: float, p_bar: float, frames: int, exhaust_possible: bool) -> Trip | None:
        # the pre-check band as first written (the plain windows' min/max): the fast one must let the same
        # readings through without a lag, and judge the others lag by lag
        pp, hist, base = self.p, self.hist, self._cmd_base
        i_end = bisect.bisect_right(self.cmd_t, t_s - self.dead_fast)
        i1 = max(hist[-1][3] - base, 0)
        inside = False
        if i_end > i1:
            w = self.cmd_p[i1:i_end]
            w_lo, w_hi = min(w), min(max(w), pp.valve_max_bar)
            readings = [h[1] for h in hist]
            p_lo, p_hi = min(readings), max(readings)
            up = p_lo if p_lo < w_hi else w_hi
            down = p_hi if exhaust_possible or p_hi > w_lo else w_lo
            if exhaust_possible and down < 0.0:
                down = 0.0
            slack = 1e-9 * (1.0 + max(abs(p_lo), abs(p_hi), abs(w_lo), abs(w_hi)))
            inside = up - slack + pp.valve_noise_bar >= p_bar >= down + slack - pp.valve_noise_bar
        any_lag = any(
            max(t_s - hist[-lag][0], (frames - hist[-lag][2]) * pp.valve_frame_s) > 0.0
            for lag in self.LAGS
            if lag <= len(hist)
        )
        before = type(self).lags_run
        out = super()._judge(t_s, p_bar, frames, exhaust_possible)
        if inside:
            assert out is None and type(self).lags_run == before
            type(self).passed += 1
        elif any_lag:
            assert type(self).lags_run > before
        return out

    def check(self, t_s: float, p_bar: float, frames: int, exhaust_possible: bool) -> Trip | None:
        out = super().check(t_s, p_bar, frames, exhaust_possible)
        readings = [h[1] for h in self.hist]
        if readings:
            assert self._p_lo_q[0][1] == min(readings) and self._p_hi_q[0][1] == max(readings)
            assert [n for n, _ in self._p_lo_q] == sorted({n for n, _ in self._p_lo_q})
            type(self).checked += 1
        else:
            assert not self._p_lo_q and not self._p_hi_q
        return out

    def note_command(self, t_s: float, pressure_cmd_bar: float) -> None:
        super().note_command(t_s, pressure_cmd_bar)
        cp, k = self.cmd_p, self._cmd_run_from - self._cmd_base
        assert all(x == cp[-1] for x in cp[max(k, 0) :])
        assert k <= 0 or cp[k - 1] != cp[-1]
        assert k < len(cp)


@pytest.mark.parametrize("seed", range(6))
def test_pre_check_inputs_equal_the_plain_windows(seed: int) -> None:
    _CheckedInputs.checked = _CheckedInputs.passed = _CheckedInputs.lags_run = 0
    judged, trips, fast = _run(300 + seed, 3000, cls=_CheckedInputs)
    assert judged > 500 and 0 < trips < judged
    assert _CheckedInputs.checked > 500
    assert 0 < _CheckedInputs.passed < judged and _CheckedInputs.lags_run > 0  # both ways taken
    if seed == 0:
        _, _, fast = _run(1234, 12_000, cls=_CheckedInputs)  # the lists cut: the run's start follows
        assert fast._cmd_base >= 4096


@pytest.mark.parametrize("seed", range(6))
def test_highest_recent_pressure_is_the_window_maximum(seed: int) -> None:
    """The brake-force cross-check's highest recent valve reading is kept as a sliding maximum over runs of
    the same reading (``Watchdog._p_recent``): the window of runs must give what the window of readings, one a
    cycle, gave — non-empty at the same cycles, the same newest reading, and a highest equal to ``max()`` of
    the readings kept (the first of equals: 0.0 and -0.0 print differently) — whatever the readings do (the
    same float object again, equal values as new objects, NaN, time standing or running backwards on a wall
    clock)."""
    from collections import deque
    from types import SimpleNamespace

    from rigctl.control.watchdog import _P_RECENT_S, Watchdog

    rng = random.Random(seed)
    wd = Watchdog(replace(WatchdogParams(overspeed_mps=60.0), brake_force_per_bar_n=0.0))
    safety = SimpleNamespace(exhaust_open=False, estop=False, stale=False)
    force = SimpleNamespace(force_n=0.0)
    plain: deque[tuple[float, float]] = deque()  # the window as first written: every cycle's reading
    t = 0.0
    x = 0.0
    seen = merged = 0
    for frames in range(4000):
        t += rng.choice((0.001, 0.001, 0.001, 0.0, 0.03, -0.004))
        if rng.random() < 0.6:  # else the same object again (the cycles between two valve frames)
            x = rng.choice((0.0, -0.0, 1.0, 2.5, math.nan, round(rng.uniform(-0.1, 8.0), 1), float("2.5")))
        # one valve frame throughout: the rate check judges the first call only (a trip of it returns before
        # the window is fed), so every call feeds the window
        valve = SimpleNamespace(pressure_bar=x, frames=0)
        last = wd._p_recent[-1] if wd._p_recent else None
        wd._valve_checks(SimpleNamespace(valve=valve, safety=safety, force=force), t)  # type: ignore[arg-type]
        if math.isfinite(x):
            plain.append((t, x))
        while plain and plain[0][0] < t - _P_RECENT_S:
            plain.popleft()
        rec = wd._p_recent
        merged += math.isfinite(x) and last is not None and bool(rec) and rec[-1] is last  # the run went on
        assert bool(rec) == bool(plain), frames
        if rec:
            top = wd._p_recent_top[0][1]
            want = max(v for _, v in plain)
            assert top == want and math.copysign(1.0, top) == math.copysign(1.0, want), (frames, top, want)
            assert max(v for _, v, _ in rec) == want
            newest, want_newest = rec[-1][1], plain[-1][1]
            assert newest == want_newest and math.copysign(1.0, newest) == math.copysign(1.0, want_newest)
            seen += 1
    assert seen > 3000
    assert merged > 500  # runs were extended (not one run a reading)


@pytest.mark.parametrize("seed", range(4))
def test_min_max_is_the_builtins(seed: int) -> None:
    """``_min_max`` (the rate check's windows; written out in the envelope's step) is ``(min(xs), max(xs))``
    to the bit: the first of equals (0.0 and -0.0), NaN and infinities where the builtins put them."""
    from rigctl.control.watchdog import _min_max

    rng = random.Random(seed)
    pool = (0.0, -0.0, 1.0, -1.0, 2.5, math.inf, -math.inf, math.nan)
    for _ in range(3000):
        xs = [
            rng.choice(pool) if rng.random() < 0.5 else rng.uniform(-2.0, 9.0)
            for _ in range(rng.randint(1, 9))
        ]
        got, want = _min_max(xs), (min(xs), max(xs))
        for g, w in zip(got, want, strict=True):
            assert (g == w or (g != g and w != w)) and math.copysign(1.0, g) == math.copysign(1.0, w), (
                xs,
                got,
            )
            assert g is w  # the same item, not an equal one
