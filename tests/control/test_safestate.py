"""The safe state's protected brake below the valve's minimum pressure (fast: fed readings, no plant)."""

from __future__ import annotations

import itertools
import math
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
        safety=SimpleNamespace(stale=False, valid=True, estop=False, exhaust_open=False),
    )


def _run(safe: SafeStop, t0: float, n: int, slide_mps: float, v: float = 5.0) -> list[float]:
    """``n`` cycles of 1 ms at roller speed ``v`` with the wheel sliding by ``slide_mps``; the commands."""
    out = []
    for k in range(n):
        t = t0 + k * 1e-3
        st = SimpleNamespace(slide_velocity_mps=slide_mps, roller_speed_mps=v, pressure_cmd_bar=0.0)
        out.append(safe.command(_readings(v, v - slide_mps, 0.5), st, t).demand.pressure_bar)  # type: ignore[arg-type]
    return out


def _protected(pulsed: bool) -> tuple[SafeStop, list[float], list[float]]:
    """The drive gone, both speeds trusted; seven slides in a row: the applications and the last commands."""
    # (the climb above the minimum off: this is the back-off's test; the climb has its own below)
    p = SafeStopParams(stop_speed_mps=0.05, vented_bar=0.3, pulsed_below_min=pulsed, climb_high_bar_per_s=0.0)
    safe = SafeStop(p)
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
        st = SimpleNamespace(slide_velocity_mps=0.0, roller_speed_mps=v, pressure_cmd_bar=0.0)
        safe.command(_readings(v, v, 0.5), st, t)  # type: ignore[arg-type]
        if t < 6.99:
            assert safe.escalated is None, (t, safe.escalated)
        t += 1e-3
        v -= 0.1 * 1e-3
    assert safe.escalated is not None and "has not ended in 7 s" in safe.escalated
    assert not safe.finished(t)  # past max_s, still moving: held
    v = 0.0
    for _ in range(3000):  # the e-stop's drive stop brought it to rest: confirmed by both encoders
        st = SimpleNamespace(slide_velocity_mps=0.0, roller_speed_mps=0.0, pressure_cmd_bar=0.0)
        safe.command(_readings(0.0, 0.0, 0.0), st, t)  # type: ignore[arg-type]
        t += 1e-3
    assert safe.finished(t) and safe.rest_confirmed

    quiet = SafeStop(p)  # no trusted speed at all: the limit ends it as before (nothing to wait for)
    quiet.enter(Trip(TripKind.STALE, "drive", "drive stale"), 0.0, 0)
    assert quiet.finished(10.0)


def _drive_stop_readings(v: float, v_wheel: float, valve: SimpleNamespace) -> SimpleNamespace:
    """The drive fresh and in charge (the brake commanded vented); the valve as given."""
    r = _readings(v, v_wheel, 0.0)
    r.valve = valve
    r.drive = SimpleNamespace(stale=False, valid=True, frames=10, speed_mps=v, fault=False)
    return r


def _valve(pressure_bar: float, stale: bool = False) -> SimpleNamespace:
    return SimpleNamespace(stale=stale, valid=not stale, pressure_bar=pressure_bar)


def test_a_distrusted_valves_pressure_still_escalates() -> None:
    """A reboot's trip blames the valve, whose numbers the safe stop then ignores — but a reading of pressure
    where vent was commanded is a brake that may be on, whichever of spool and sensor is wrong: e-stop. (A
    valve stuck at 6 bar 2 s after its reboot locked the wheel 0.32 s, until the wheel's lock escalated.)"""
    p = SafeStopParams(stop_speed_mps=0.05, vented_bar=0.3)
    safe = SafeStop(p)
    safe.enter(Trip(TripKind.COUNTER, "valve", "valve stale"), 0.0, 0)
    st = SimpleNamespace(slide_velocity_mps=0.0, roller_speed_mps=4.0, pressure_cmd_bar=0.0)
    t = 0.0
    for _ in range(500):  # vented, reading 0: nothing to say
        assert safe.command(_drive_stop_readings(4.0, 4.0, _valve(0.01)), st, t).mode == "drive stop"  # type: ignore[arg-type]
        t += 1e-3
    assert safe.escalated is None
    safe.command(_drive_stop_readings(4.0, 4.0, _valve(6.0)), st, t)  # type: ignore[arg-type]
    assert safe.escalated is not None and "6.00 bar with the brake vented" in safe.escalated


def _slide_after_vent(valve: SimpleNamespace, wheel_blamed: bool) -> tuple[SafeStop, float | None]:
    """The drive stopping the roller, vent commanded 0.5 s, then the wheel falls to 0.7 × the roller: the safe
    state and the time from the slide's start to the escalation (None: none within 0.3 s)."""
    safe = SafeStop(SafeStopParams(stop_speed_mps=0.05, vented_bar=0.3))
    first = "valve" if valve.stale else "force_beam"  # the valve gone, or a trusted valve reading
    safe.enter(Trip(TripKind.STALE, first, f"{first} stale"), 0.0, 0)
    if wheel_blamed:  # the watchdog's "a wheel standing on a turning roller, unbraked": blames the encoder
        safe.enter(Trip(TripKind.IMPLAUSIBLE, "wheel_encoder", "wheel stands unbraked"), 0.4, 400)
    st = SimpleNamespace(slide_velocity_mps=0.0, roller_speed_mps=4.0, pressure_cmd_bar=0.0)
    t = 0.0
    for _ in range(500):
        safe.command(_drive_stop_readings(4.0, 4.0, valve), st, t)  # type: ignore[arg-type]
        t += 1e-3
    assert safe.escalated is None
    for k in range(300):
        safe.command(_drive_stop_readings(4.0, 2.8, valve), st, t + k * 1e-3)  # type: ignore[arg-type]
        if safe.escalated is not None:
            return safe, k * 1e-3
    return safe, None


def test_a_wheel_that_slides_with_no_valve_reading_escalates() -> None:
    """With no valve reading to say the brake is vented (its frames gone), a wheel that rolled while vented and
    then slides is held by the brake: e-stop within ``vented_slide_limit_s`` — from the wheel's encoder even
    where the watchdog has blamed it for the standing wheel (a valve stuck after its drop-out: 1.19 s locked,
    nothing escalated). A valve reading that vouches for the vent leaves the slide to the encoder's checks."""
    for wheel_blamed in (False, True):
        safe, after = _slide_after_vent(_valve(0.0, stale=True), wheel_blamed)
        assert after is not None and after <= 0.025, (wheel_blamed, after)
        assert safe.escalated is not None and "slides with the brake vented" in safe.escalated
    _, after = _slide_after_vent(_valve(0.0), wheel_blamed=True)  # the trusted valve reads 0 bar
    assert after is None


def _pulsed_stop(backoff: bool, f_max_n: float) -> tuple[float, float, SafeStop]:
    """No wheel speed, no drive: the pulsed brake, watching the roller, stops a small plant from 2 m/s — a
    roller (98 kg at its surface) and a wheel (3.7 kg at its rim) coupled by a rail that carries ``f_max_n``,
    the valve with its dead time (15 ms) and lag (50 ms). The wheel's true lock (s, counted as the campaign
    does: below 0.1 × the roller, the roller above 0.2 m/s), the stop's length (s)."""
    p = SafeStopParams(
        stop_speed_mps=0.05,
        vented_bar=0.3,
        roller_mass_kg=98.3,
        wheel_mass_kg=3.71,
        brake_lever=0.788,
        rim_force_per_bar_n=50.7,
        pulse_backoff=backoff,
    )
    safe = SafeStop(p)
    safe.enter(Trip(TripKind.STALE, "wheel_encoder", "wheel_encoder stale"), 0.0, 0)
    safe.enter(Trip(TripKind.COUNTER, "drive", "drive counter"), 0.0, 0)
    dt, v_r, v_w, caliper, t, locked = 1e-3, 2.0, 2.0, 0.0, 0.0, 0.0
    dead = [0.0] * 15
    while t < 40.0 and v_r > 0.06:
        r = _readings(v_r, math.nan, caliper)
        r.wheel = SimpleNamespace(stale=True, valid=False, speed_mps=math.nan)
        st = SimpleNamespace(slide_velocity_mps=math.nan, roller_speed_mps=v_r, pressure_cmd_bar=0.0)
        dead.append(safe.command(r, st, t).demand.pressure_bar)  # type: ignore[arg-type]
        caliper += (dead.pop(0) - caliper) * (1.0 - math.exp(-dt / 0.05))
        f_b = p.rim_force_per_bar_n * caliper
        f_c = f_max_n * max(-1.0, min(1.0, (v_r - v_w) / 0.02))
        v_w = 0.0 if v_w <= 0.0 and f_b >= f_c else max(0.0, v_w + (f_c - f_b) / p.wheel_mass_kg * dt)
        v_r -= f_c / p.roller_mass_kg * dt
        locked += dt if v_w < 0.1 * v_r and v_r > 0.2 else 0.0  # the campaign's lock: roller above 0.2 m/s
        t += dt
    return locked, t, safe


def test_pulsed_brake_backs_off_where_its_pulses_slide() -> None:
    """Where the rail carries less than the pulses' 1.5 bar (here 25 N, ~0.5 bar), the observer ends each
    pulse on its slide at speed, but below ~0.5 m/s the wheel stops within the valve's reaction time before a
    slide shows: it locked at every pulse there (0.306 s at μ0 0.027 in the campaign's stack). Each slide now
    backs the level off (below 1 bar as a mean of 1-bar pulses), climbing back only where a slide can be seen,
    and the wheel rolls to the end. Where the rail carries the pulses nothing slides and nothing changes."""
    locked, _, plain = _pulsed_stop(backoff=False, f_max_n=25.0)
    assert locked > 0.1 and plain._pulse_level == 1.5, locked
    locked, _, safe = _pulsed_stop(backoff=True, f_max_n=25.0)
    assert locked == 0.0, locked
    assert safe._pulse_level is not None and safe.p.min_mean_bar <= safe._pulse_level < 1.0
    assert _pulsed_stop(backoff=True, f_max_n=80.0)[:2] == _pulsed_stop(backoff=False, f_max_n=80.0)[:2]


def _beam_after_entry(cmd_before_bar: float) -> float | None:
    """The valve's frames gone, the drive stopping the roller; 10 ms into the safe state the force beam reads
    380 N (a spool stuck at 6 bar). The time from then to the escalation (None: none within 0.2 s)."""
    p = SafeStopParams(stop_speed_mps=0.05, vented_bar=0.3, brake_lever=0.788, rim_force_per_bar_n=50.7)
    safe = SafeStop(p)
    safe.enter(Trip(TripKind.STALE, "valve", "valve stale"), 0.0, 0)
    for k in range(210):
        r = _drive_stop_readings(20.0, 20.0, _valve(0.0, stale=True))
        r.force = SimpleNamespace(stale=False, valid=True, force_n=0.0 if k < 10 else 380.0)
        st = SimpleNamespace(slide_velocity_mps=0.0, roller_speed_mps=20.0, pressure_cmd_bar=cmd_before_bar)
        safe.command(r, st, k * 1e-3)  # type: ignore[arg-type]
        if safe.escalated is not None:
            assert "with the brake vented and no valve reading" in safe.escalated
            return (k - 10) * 1e-3
    return None


def test_a_brake_released_before_the_trip_counts_as_vented_from_before_it() -> None:
    """The safe state judged "pressure with vent commanded" only after its own vent had lasted 0.25 s; a spool
    that stuck 25 ms into the safe stop of its own drop-out (200 km/h, μ0 0.05) locked the wheel in 0.3 s, 2.57 s
    in all. Where the brake was released before the trip (vent commanded, nothing read), the vent counts from
    before it, and with no valve reading the force beam's brake force escalates within ``vented_force_s``;
    from a braking phase the 0.25 s stand (the caliper still venting)."""
    after = _beam_after_entry(0.0)
    assert after is not None and after <= 0.01, after
    assert _beam_after_entry(3.0) is None


def _rest_with_a_frozen_reading(exhaust_open: bool) -> tuple[SafeStop, float]:
    """The rig at rest (roller encoder and drive at 0) after a valve trip whose reading froze at 6.8 bar while
    the caliper vented: the e-stop requested, the chain's exhaust open or not. The safe state and the time
    (s) it took to let go (``finished``), 200 s if it had not by then."""
    p = SafeStopParams(stop_speed_mps=0.05, vented_bar=0.3)
    safe = SafeStop(p)
    safe.enter(Trip(TripKind.VALVE, "valve", "valve pressure implausible: 6.78 bar"), 0.0, 0)
    st = SimpleNamespace(slide_velocity_mps=0.0, roller_speed_mps=0.0, pressure_cmd_bar=0.0)
    for k in range(200_000):
        t = k * 1e-3
        r = _drive_stop_readings(0.0, 0.0, _valve(6.78))
        r.safety.estop = r.safety.exhaust_open = exhaust_open
        safe.command(r, st, t)  # type: ignore[arg-type]
        if safe.finished(t):
            return safe, t
    return safe, 200.0


def test_the_chains_exhaust_vents_the_brake_for_the_rest_check() -> None:
    """A valve trip leaves the valve's reading trusted, and the watchdog passes over its later checks (its
    "frozen" one too): a reading frozen at 6.8 bar while the caliper vented kept the rest check waiting for a
    vent no source could show, and rigctl held a rig at rest for the safe state's whole 180 s
    (``frozen_value:valve @release``; past the campaign's cap at 150 km/h 22.5 t μ0 0.03). The e-stop chain's
    exhaust dumps the caliper whatever the valve reads: with it open, rest is confirmed by the two speed
    sources. Without it (the chain not answering) the brake's state stays unknown and rigctl holds, as before."""
    safe, t = _rest_with_a_frozen_reading(exhaust_open=True)
    assert safe.rest_confirmed and t < 1.0, t
    assert safe.escalated is not None  # the e-stop stays requested: the valve does not follow
    safe, t = _rest_with_a_frozen_reading(exhaust_open=False)
    assert not safe.rest_confirmed and t >= safe.p.max_s


def test_protected_brake_climbs_back_once_the_rail_carries_more() -> None:
    """The protected brake's back-off only ever went down: after a low-adhesion patch (μ0 0.038 for 15 m on
    0.355, 150 km/h, 22.5 t) it stayed at the ~1 bar it had backed off to for the rest of the stop on dry rail,
    43.3 s instead of 18.5 s. Once the wheel has rolled ``climb_after_s``, the application now climbs back
    toward the fail-safe pressure at ``climb_high_bar_per_s`` — only while the roller is fast (a slide there
    is seen long before the wheel could stop); slower, the level holds."""
    p = SafeStopParams(stop_speed_mps=0.05, vented_bar=0.3)
    safe = SafeStop(p)
    safe.enter(Trip(TripKind.STALE, "drive", "drive stale"), 0.0, 0)
    t = 0.0
    for _ in range(3):  # the patch: three slides back 3 bar off to 2.1, 1.47, 1.03 bar
        _run(safe, t, 300, 0.0, v=10.0)
        t += 0.3
        _run(safe, t, 50, 2.0, v=10.0)
        t += 0.05
    slow = _run(safe, t, 5000, 0.0, v=2.0)  # rolling, but below climb_min_speed_mps: holds
    t += 5.0
    assert abs(max(slow) - 3.0 * 0.7**3) < 1e-9
    assert all(abs(c - slow[-1]) < 1e-9 for c in slow if c > 0.0)
    fast = _run(safe, t, 10_000, 0.0, v=10.0)  # fast again: climbs at 0.25 bar/s to 3 bar
    assert fast[0] < 1.1 and fast[-1] == p.fail_safe_pressure_bar
    assert all(b >= a for a, b in itertools.pairwise(fast))
    k = next(i for i, c in enumerate(fast) if c >= 2.0)
    assert abs(k * 1e-3 - (2.0 - 1.029) / p.climb_high_bar_per_s) < 0.01, k


def test_protected_brake_climbs_from_below_the_valves_minimum_while_the_roller_is_fast() -> None:
    """A patch below what 1 bar carries backs the protected brake off below the valve's minimum; its mean
    climbed back only to 0.7 bar, so the dry rail behind the patch was braked at 0.7 bar for the rest of the
    stop (μ0 0.02 for 80 m at 150 km/h, 22.5 t: 63 s to rest against 23 s). While the roller is fast the mean
    now climbs on to 1 bar and from there toward the fail-safe pressure; slow, it stops at 0.7 bar."""
    p = SafeStopParams(stop_speed_mps=0.05, vented_bar=0.3)
    for v, top in ((10.0, p.fail_safe_pressure_bar), (2.0, p.slide_backoff * p.min_apply_bar)):
        safe = SafeStop(p)
        safe.enter(Trip(TripKind.STALE, "drive", "drive stale"), 0.0, 0)
        t = 0.0
        for _ in range(5):  # 3 → 2.1 → 1.47 → 1.03 → 1.0 → 0.7 bar (a mean of 1-bar pulses)
            _run(safe, t, 50, 2.0, v=v)
            _run(safe, t + 0.05, 50, 0.0, v=v)
            t += 0.1
        assert safe._apply_bar is not None and abs(safe._apply_bar - 0.7) < 1e-9
        cmds = _run(safe, t, 20_000, 0.0, v=v)
        assert safe._apply_bar is not None and abs(safe._apply_bar - top) < 1e-9, (v, safe._apply_bar)
        # below the minimum the command is pulses of vent and 1 bar, above it the application itself
        below = [
            c for c, a in zip(cmds, itertools.accumulate(cmds, max), strict=True) if a <= p.min_apply_bar
        ]
        assert set(below) <= {0.0, p.min_apply_bar}
        if v > p.climb_min_speed_mps:
            # rolling 0.5 s since the slide (0.05 s of it before these cycles), 3 s at 0.1 bar/s to 1 bar, then
            # 8 s at 0.25 bar/s to 3 bar
            k = next(i for i, c in enumerate(cmds) if c > p.min_apply_bar)
            assert abs(k * 1e-3 - (p.climb_after_s - 0.05 + 0.3 / p.climb_bar_per_s)) < 0.01, k
            assert cmds[-1] == p.fail_safe_pressure_bar
        else:
            assert max(cmds) <= p.min_apply_bar
