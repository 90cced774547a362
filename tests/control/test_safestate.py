"""The safe state's protected brake below the valve's minimum pressure (fast: fed readings, no plant)."""

from __future__ import annotations

from types import SimpleNamespace

from rigctl.base.trips import Trip, TripKind
from rigctl.control.safestate import SafeStop, SafeStopParams


def _readings(v_roller: float, v_wheel: float, pressure_bar: float) -> SimpleNamespace:
    enc = lambda v: SimpleNamespace(stale=False, valid=True, speed_mps=v)  # noqa: E731
    return SimpleNamespace(
        roller=enc(v_roller),
        wheel=enc(v_wheel),
        valve=SimpleNamespace(stale=False, valid=True, pressure_bar=pressure_bar),
        drive=SimpleNamespace(stale=True, valid=False, frames=0, speed_mps=0.0, fault=False),
        force=SimpleNamespace(stale=True, valid=False, force_n=0.0),
    )


def _run(safe: SafeStop, t0: float, n: int, slide_mps: float, v: float = 5.0) -> list[float]:
    """``n`` cycles of 1 ms at roller speed ``v`` with the wheel sliding by ``slide_mps``; the commands."""
    out = []
    for k in range(n):
        t = t0 + k * 1e-3
        st = SimpleNamespace(slide_velocity_mps=slide_mps, roller_speed_mps=v)
        out.append(safe.command(_readings(v, v - slide_mps, 0.5), st, t).demand.pressure_bar)  # type: ignore[arg-type]
    return out


def _protected(pulsed: bool) -> tuple[SafeStop, list[float], list[float]]:
    """The drive gone, both speeds trusted; seven slides in a row: the applications and the last commands."""
    safe = SafeStop(SafeStopParams(stop_speed_mps=0.05, vented_bar=0.3, pulsed_below_min=pulsed))
    safe.enter(Trip(TripKind.STALE, "drive", "drive stale"), 0.0, 0)
    t, applied = 0.0, []
    for _ in range(7):
        cmds = _run(safe, t, 300, 0.0)  # rolling: the application
        applied.append(max(cmds))
        t += 0.3
        _run(safe, t, 50, 2.0)  # a slide (creepage 0.4): vented, backed off
        t += 0.05
        assert safe.mode == "protected brake" and safe.last_pressure_cmd_bar == 0.0
    return safe, applied, _run(safe, t, 1000, 0.0)


def test_protected_brake_backs_off_below_the_valves_minimum_in_pulses() -> None:
    """Backing off stopped at the valve's minimum 1 bar, which at μ0 0.02 carries more than the rail: every
    application slid the wheel and, below ~0.26 m/s, locked it for 40–60 ms within the valve's reaction time.
    Once 1 bar has slid, the next applications back off further as a mean pressure of 1-bar pulses (the
    anti-skid's shaper), never a command between vent and 1 bar."""
    _, applied, last = _protected(pulsed=True)
    assert [round(a, 2) for a in applied[:5]] == [3.0, 2.1, 1.47, 1.03, 1.0]
    assert applied[5:] == [1.0, 1.0]  # the pulses' level …
    assert set(last) <= {0.0, 1.0}
    mean = sum(last[200:500]) / 300  # … and their mean after the fill: 0.7³ of 1 bar (3 slides at ≤ 1 bar)
    assert abs(mean - 0.343) < 0.02, mean

    _, applied, last = _protected(pulsed=False)  # as before: 1 bar, however often it slides
    assert [round(a, 2) for a in applied] == [3.0, 2.1, 1.47, 1.03, 1.0, 1.0, 1.0]
    assert set(last) == {1.0}


def test_protected_brake_pulses_no_lower_than_its_floor_and_climbs_back() -> None:
    """Below 1 bar the mean backs off to ``min_mean_bar`` at the lowest; after ``climb_after_s`` without a
    slide it climbs again (at 0.1 bar/s), up to the first pulsed level (0.7 bar): what the rail carries grows
    as the stop slows, and a mean kept at its lowest made a stop 17 % longer than the 1 bar slides had."""
    safe, _, _ = _protected(pulsed=True)
    t = 10.0
    for _ in range(10):
        _run(safe, t, 50, 2.0)
        _run(safe, t + 0.05, 50, 0.0)
        t += 0.1
    last = _run(safe, t, 8000, 0.0)
    assert set(last) <= {0.0, 1.0}
    mean = sum(last[200:500]) / 300
    assert abs(mean - safe.p.min_mean_bar) < 0.02, mean
    mean = sum(last[2800:3000]) / 200  # 2.5 s climbing: +0.25 bar
    assert abs(mean - 0.5) < 0.03, mean
    mean = sum(last[-1000:]) / 1000
    assert abs(mean - 0.7) < 0.02, mean


def test_the_safe_state_never_lets_go_of_a_moving_rig() -> None:
    """The protected brake on rail below what 1 bar carries progresses, but slowly: from 200 km/h at μ0 0.02
    (``sensor_dropout:drive @brake``) the roller still turned at 6.3 m/s when the safe state's 180 s ran out,
    and rigctl let go of it. Now a stop not at rest ``stop_reserve_s`` before the limit escalates to the e-stop
    (whose drive stop ends it), and at the limit rigctl holds while a trusted source reads motion."""
    p = SafeStopParams(stop_speed_mps=0.05, vented_bar=0.3, max_s=10.0, stop_reserve_s=3.0)
    safe = SafeStop(p)
    safe.enter(Trip(TripKind.STALE, "drive", "drive stale"), 0.0, 0)
    t = 0.0
    v = 8.0
    while t < 12.0:  # slow, but progressing: the progress check stays quiet
        st = SimpleNamespace(slide_velocity_mps=0.0, roller_speed_mps=v)
        safe.command(_readings(v, v, 0.5), st, t)  # type: ignore[arg-type]
        if t < 6.99:
            assert safe.escalated is None, (t, safe.escalated)
        t += 1e-3
        v -= 0.1 * 1e-3
    assert safe.escalated is not None and "has not ended in 7 s" in safe.escalated
    assert not safe.finished(t)  # past max_s, still moving: held
    v = 0.0
    for _ in range(3000):  # the e-stop's drive stop brought it to rest: confirmed by both encoders
        st = SimpleNamespace(slide_velocity_mps=0.0, roller_speed_mps=0.0)
        safe.command(_readings(0.0, 0.0, 0.0), st, t)  # type: ignore[arg-type]
        t += 1e-3
    assert safe.finished(t) and safe.rest_confirmed

    quiet = SafeStop(p)  # no trusted speed at all: the limit ends it as before (nothing to wait for)
    quiet.enter(Trip(TripKind.STALE, "drive", "drive stale"), 0.0, 0)
    assert quiet.finished(10.0)
