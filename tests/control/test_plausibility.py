"""Signal plausibility from the rig's physics (control/watchdog.py): the limits, the frozen-force threshold
from the tare's noise, and the safe stop's slide back-off. Each would pass a fault the old checks missed."""

from __future__ import annotations

import math

from rigctl.config import load_rig_config
from rigctl.control.watchdog import Watchdog, WatchdogParams, physical_limits


def test_physical_limits_follow_the_rig_config() -> None:
    """The wheel may change speed by hundreds of m/s² (brake torque + creep over a light wheelset), the
    roller (with its flywheel) by tens: each encoder is judged against its own shaft's physics."""
    rig = load_rig_config()
    lim = physical_limits(rig.plant, 96.0, 300.0)
    assert 300.0 < lim.wheel_accel_mps2 < 500.0
    assert 10.0 < lim.roller_accel_mps2 < 40.0
    heavier = physical_limits(rig.plant, 192.0, 300.0)
    assert heavier.roller_accel_mps2 < lim.roller_accel_mps2  # a bigger flywheel accelerates slower
    # the brake force per bar: all calipers' sliding pads, pad μ + 50 %
    assert math.isclose(lim.brake_force_per_bar_n, 1.5 * 2 * 0.4 * 8.04e-4 * 1e5, rel_tol=1e-6)


def test_frozen_force_threshold_from_the_amplifiers_noise() -> None:
    """A live amplifier with 2800 counts of frame-to-frame noise repeats a value with p ≈ 1.4e-4 per frame:
    5 identical frames in a row never happen by chance; a quiet amplifier keeps the configured 40."""
    wd = Watchdog(WatchdogParams(overspeed_mps=10.0, stuck_force_frames=40))
    wd.set_force_noise(2828.0, 0.001)
    assert wd.force_frozen_frames == 5
    wd.set_force_noise(1.0, 0.001)
    assert wd.force_frozen_frames == 40
    wd.set_force_noise(math.nan)
    assert wd.force_frozen_frames == 40


def _noiseless_beam_rig() -> object:
    rig = load_rig_config()
    beam = rig.sim.force_beam.model_copy(update={"noise_n": 0.0})
    return rig.model_copy(update={"sim": rig.sim.model_copy(update={"force_beam": beam})})


def test_a_noiseless_force_beam_is_not_a_fault() -> None:
    """``sim.force_beam.noise_n: 0`` (an ideal amplifier, a valid config): its raw value is bit-identical while
    the force is (vented, at rest, spinning up). The frozen check took its threshold from the tare's noise —
    zero — and tripped "force_beam frozen" in spin-up; only a value that stays identical while the pressure on
    sliding pads moves is frozen now. The whole manoeuvre, dry and at μ0 0.07, ends ``ok``."""
    from rigctl.campaign.faults import cell_manoeuvre
    from rigctl.control.runner import RunOptions, run_manoeuvre
    from rigctl.sim.scenario import Scenario

    rig = _noiseless_beam_rig()
    for mu0 in (0.4, 0.07):
        res = run_manoeuvre(
            cell_manoeuvre(), rig, RunOptions(backend="sim", clock="lockstep", scenario=Scenario(mu0=mu0))
        )
        assert res.summary["result"] == "ok", res.summary.get("cause")


def test_a_frozen_noiseless_force_beam_is_caught_once_the_pressure_moves() -> None:
    from rigctl.campaign import faults as fc

    cell = next(c for c in fc.campaign_matrix() if c.name == "frozen_value:force_beam @brake mu0.4")
    r = fc.run_cell(cell, rig=_noiseless_beam_rig())
    assert r.trip_kind == "implausible" and r.cause is not None
    assert r.cause.startswith("force_beam frozen") and "while the pressure moved" in r.cause
    assert r.wheel_lock_s == 0.0 and r.letgo_roller_mps is not None and abs(r.letgo_roller_mps) < 0.2


def _beam_frames(
    wd: Watchdog,
    forces: list[float],
    wheel_mps: float,
    gaps: list[int] | None = None,
    pressures: list[float] | None = None,
) -> str | None:
    """Force-beam frames into the watchdog's force check (one frame apart unless ``gaps`` says how many
    frames each one follows the last by; the valve reading 6 bar unless ``pressures`` gives it per frame);
    the first trip's detail, or None."""
    from types import SimpleNamespace

    frames = 0
    for i, force_n in enumerate(forces):
        frames += gaps[i] if gaps else 1
        r = SimpleNamespace(
            force=SimpleNamespace(
                frames=frames, raw_counts=i, force_n=force_n, counter_error=False, valid=True, stale=False
            ),
            valve=SimpleNamespace(pressure_bar=pressures[i] if pressures else 6.0, stale=False),
            wheel=SimpleNamespace(speed_mps=wheel_mps, valid=True, stale=False),
        )
        trip = wd._force(r)  # type: ignore[arg-type]
        if trip is not None:
            return f"frame {i}: {trip.detail}"
    return None


def _wd() -> Watchdog:
    return Watchdog(WatchdogParams(overspeed_mps=60.0, force_jump_n=40.0, brake_force_per_bar_n=96.0))


def test_a_force_step_on_a_fast_wheel_is_implausible_unless_the_pressure_made_it() -> None:
    """A noise burst on the beam whose first draws all fell one way (−138 N, then changes under the jump
    limit for six frames) was caught only at its first reversal beyond the limit, 4.5 cycles past the
    campaign's allowance. The one step a brake force makes beyond what the pressure can do in a frame is where
    the pads stick or slip again — at a wheel that stops or starts turning. On a wheel turning fast at both
    frames such a step is now implausible by itself once the valve's reading (a frame period and one) has not
    shown the pressure step that would explain it; a stuck valve's own step (0 → 6 bar at once) stays the
    valve's checks' to judge. At a slow wheel, or across a gap of frames, a step still waits for its
    reversal."""
    steady = [396.0 + 0.5 * (k % 3) for k in range(10)]
    burst = [258.0, 290.0, 280.0, 255.0, 285.0]  # one step of −138 N, then changes under the 40 N limit
    detail = _beam_frames(_wd(), steady + burst, wheel_mps=18.0)
    assert detail is not None and detail.startswith("frame 13: ") and "-138 N in one frame" in detail, detail
    # a wheel that may stick (slow) or a reading two frames after the last: the step alone is no evidence
    assert _beam_frames(_wd(), steady + burst, 2.0) is None
    assert _beam_frames(_wd(), steady + burst, 18.0, gaps=[1] * 10 + [2] + [1] * 4) is None
    # a genuine change at the pressure's fastest rate, on the fast wheel: no trip
    assert _beam_frames(_wd(), [396.0 - 39.0 * k for k in range(10)], 18.0) is None
    # the caliper's pressure stepped (its reading two frames behind the beam): the force followed it
    forces = [3.0] * 10 + [264.0] * 6
    pressures = [0.0] * 12 + [6.0] * 4
    assert _beam_frames(_wd(), forces, 18.0, pressures=pressures) is None
    # … but not by enough, or the other way: the beam's step is its own
    assert _beam_frames(_wd(), forces, 18.0, pressures=[0.0] * 12 + [1.0] * 4) is not None
    assert _beam_frames(_wd(), [300.0] * 10 + [39.0] * 6, 18.0, pressures=[3.0] * 12 + [6.0] * 4) is not None
