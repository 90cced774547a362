"""The default controller on adhesion that changes (issue 12), on the fast harness: an adhesion drop is told
from over-braking, a short patch does not leave a low learned peak behind, a wheel that did not recover is
vented again, and the causal reference (true adhesion, same valve) is a bound the oracle is not."""

from __future__ import annotations

import pytest

from rigctl.antiskid import get_controller
from rigctl.campaign.bench import BenchCell, run_cell
from rigctl.campaign.harness import AdhesionStep, run_brake
from rigctl.campaign.oracle import ideal_stop


class _Internals:
    """Wraps a controller and keeps its last internals."""

    def __init__(self, name: str) -> None:
        self.inner = get_controller(name)
        self.name = name
        self.last: dict[str, float] = {}

    def reset(self, ctx):  # type: ignore[no-untyped-def]
        self.inner.reset(ctx)

    def update(self, state, demand_bar):  # type: ignore[no-untyped-def]
        out = self.inner.update(state, demand_bar)
        self.last = out.internals
        return out


SHORT_PATCH = BenchCell("short", 100.0, 16.0, 0.4, adhesion=(AdhesionStep(8.0, 9.0, 0.05),))


def test_a_short_patch_is_an_adhesion_drop_and_leaves_no_low_peak_behind() -> None:
    ctrl = _Internals("default")
    ideal = ideal_stop(SHORT_PATCH.case())
    m, _ = run_brake(SHORT_PATCH.case(), ctrl)
    assert ctrl.last["drops"] >= 1  # the slide on the patch was told from over-braking
    assert ctrl.last["f_peak_n"] == -1.0  # and taught no peak (the old controller kept 230 N: 1.57 x ideal)
    assert m["wheel_lock_s"] == 0.0
    assert m["s_stop_m"] / ideal.s_stop_m < 1.10


def test_over_braking_on_dry_rail_is_not_a_drop() -> None:
    ctrl = _Internals("default")
    run_brake(BenchCell("dry", 100.0, 12.0, 0.4).case(), ctrl)
    assert ctrl.last["slides"] >= 1 and ctrl.last["drops"] == 0
    assert ctrl.last["f_peak_n"] > 0.0


def test_recovery_to_high_adhesion_is_found() -> None:
    cell = BenchCell("rec", 150.0, 12.0, 0.05, adhesion=(AdhesionStep(60.0, None, 0.3),))
    r = run_cell(cell, "default", "model")
    assert r.ratio < 1.10 and r.wheel_lock_s == 0.0  # the old controller: 2.46 x ideal


def test_a_wheel_that_did_not_recover_is_vented_again() -> None:
    """A 2x slow valve and a drop to very low adhesion at 200 km/h: the wheel slides deep and needs more than
    the old 1 s dump to spin back up; re-applying on it locked it for the rest of the stop."""
    cell = BenchCell(
        "slow-valve drop",
        200.0,
        16.0,
        0.4,
        adhesion=(AdhesionStep(35.0, None, 0.07),),
        valve_lag_factor=2.0,
        valve_dead_time_factor=2.0,
    )
    r = run_cell(cell, "default", "model")
    assert r.stopped and r.wheel_lock_s < 0.1 and r.longest_release_s < 2.0


@pytest.mark.parametrize("cell", [SHORT_PATCH, BenchCell("wet", 100.0, 16.0, 0.14)])
def test_causal_reference_is_a_bound_for_the_stop_but_not_below_the_oracle(cell: BenchCell) -> None:
    ref = run_cell(cell, "reference", "model")
    assert ref.controller == "reference" and ref.stopped and ref.wheel_lock_s == 0.0
    assert 1.0 <= ref.ratio < 1.06


REPEATED = BenchCell(
    "repeated",
    100.0,
    16.0,
    0.4,
    adhesion=tuple(AdhesionStep(3.0 + 5.0 * k, 5.0 + 5.0 * k, 0.07) for k in range(8)),
)


def test_repeated_patches_do_not_ratchet_the_force_down() -> None:
    """A 2 m patch of μ0 0.07 every 5 m on dry rail: the dry stretches between patches must be braked near the
    dry rail's force again, not at what the first patch taught. The 'curve has changed' test waited for the
    observed force to reach 97 % of F* (the valve's lag: > 100 ms on a small step, the whole dry stretch);
    at 85 % it climbs in time. Before: 1.44 x ideal (the causal reference: 1.22)."""
    ctrl = _Internals("default")
    forces: list[tuple[float, float]] = []
    inner_update = ctrl.update

    def update(state, demand_bar):  # type: ignore[no-untyped-def]
        out = inner_update(state, demand_bar)
        forces.append((state.distance_m, out.internals["force_est_n"]))
        return out

    ctrl.update = update  # type: ignore[method-assign]
    ideal = ideal_stop(REPEATED.case())
    m, _ = run_brake(REPEATED.case(), ctrl)
    assert m["wheel_lock_s"] < 0.1
    assert m["s_stop_m"] / ideal.s_stop_m < 1.34
    # the dry stretch after the 5th and 6th patches is braked well above the patch's force (~85 N)
    for k in (5, 6):
        a = 5.0 + 5.0 * k
        dry = [f for s, f in forces if a + 0.5 < s - forces[0][0] < a + 3.0]
        assert dry and max(dry) > 200.0


@pytest.mark.parametrize("drop_return_seen", [0.6, 0.0])
def test_after_a_patch_the_refill_aims_at_the_pre_drop_force_at_once(drop_return_seen: float) -> None:
    """The same 2 m patches every 5 m. The wheel that slid on a patch spins back up on the dry rail after it,
    pushed by 250–300 N of the 360 N it carried before: the rail carries at least that again. The refill then
    aims at the force carried before the drop at once (``drop_return_seen``, issue 12's eighth round), not at
    0.95 × the force seen at recovery and then, once σ reads steep 30–50 ms into the refill, at the pre-drop
    force. Harness: 1.260 → 1.229 × ideal (the causal reference: 1.22). Without the twelfth round's cap on rail of
    repeated patches (``patch_cap_after_drops``), which holds the dry stretches below ~7 m/s under what the wheel
    survives the next patch with (1.326 with it): this test is about the refill."""
    ctrl = _Internals("default")
    ctrl.inner = get_controller("default", {"drop_return_seen": drop_return_seen, "patch_cap_after_drops": 0})
    aims: list[tuple[float, float]] = []  # (F* at the re-application after a drop, F* just before the slide)
    inner_update = ctrl.update
    last = {"mode": 0.0, "target": -1.0, "drops": 0.0}

    def update(state, demand_bar):  # type: ignore[no-untyped-def]
        out = inner_update(state, demand_bar)
        i = out.internals
        if i["mode"] == 2.0 and last["mode"] != 2.0:
            last["before"] = last["target"]
        if last["mode"] == 2.0 and i["mode"] == 1.0 and i["drops"] > last["drops"]:
            aims.append((i["force_target_n"], last["before"]))
            last["drops"] = i["drops"]
        last["mode"], last["target"] = i["mode"], i["force_target_n"]
        return out

    ctrl.update = update  # type: ignore[method-assign]
    ideal = ideal_stop(REPEATED.case())
    m, _ = run_brake(REPEATED.case(), ctrl)
    ratio = m["s_stop_m"] / ideal.s_stop_m
    assert len(aims) >= 4 and m["wheel_lock_s"] < 0.1
    at_once = [a >= 0.85 * b for a, b in aims[1:]]  # (the first patch comes during the demand ramp)
    if drop_return_seen > 0.0:
        assert sum(at_once) >= len(at_once) - 1
        assert ratio < 1.24
    else:
        assert not any(at_once)
        assert ratio > 1.24


def test_a_slide_with_little_sliding_force_is_unlearned_as_a_drop() -> None:
    """A 2x slow valve runs onto a μ0 0.07 patch while the caliper is still filling: the torque is rising, so
    the slide was taken for over-braking and the dry rail's force learned as the peak; the wheel was then
    re-applied at that force on the patch and slid again (1.15 x ideal). While it was dumped the sliding wheel
    was pushed by a small part of that 'peak' (on the same rail a slide keeps about half): the slide is
    unlearned as a drop and re-applied from the force seen."""
    cell = BenchCell(
        "valve-slow patch",
        100.0,
        16.0,
        0.4,
        adhesion=(AdhesionStep(5.0, 15.0, 0.07),),
        valve_lag_factor=2.0,
        valve_dead_time_factor=2.0,
    )
    ideal = ideal_stop(cell.case())
    ratios = {}
    # "off" without the ninth round's exit push too: it is another way to unlearn that peak (off alone: 1.108)
    for name, params in (("default", None), ("off", {"slide_force_drop": 0.0, "exit_push": 0.0})):
        ctrl = _Internals("default")
        if params:
            ctrl.inner = get_controller("default", params)
        m, _ = run_brake(cell.case(), ctrl)
        ratios[name] = m["s_stop_m"] / ideal.s_stop_m
        assert m["wheel_lock_s"] < 0.1
    assert ratios["default"] < 1.11
    assert ratios["default"] < ratios["off"] - 0.02


class _TrendWatch(_Internals):
    """Also keeps the most negative falling-adhesion trend the controller followed."""

    def __init__(self, name: str, params: dict[str, float] | None = None) -> None:
        super().__init__(name)
        if params:
            self.inner = get_controller(name, params)
        self.min_trend = 0.0

    def update(self, state, demand_bar):  # type: ignore[no-untyped-def]
        out = super().update(state, demand_bar)
        self.min_trend = min(self.min_trend, out.internals.get("trend_rate_per_s", 0.0))
        return out


def _staircase(mu_from: float, mu_to: float, to_m: float, step_m: float) -> tuple[AdhesionStep, ...]:
    n = round(to_m / step_m)
    return tuple(
        AdhesionStep(
            i * step_m, (i + 1) * step_m if i < n - 1 else None, mu_from + (mu_to - mu_from) * (i + 1) / n
        )
        for i in range(n)
    )


def test_slowly_falling_adhesion_is_followed_down_not_found_by_a_slide_each_step() -> None:
    """0.4 → 0.07 over 40 m: learn-then-hold slid every 0.25 s (1.36 × ideal); two falling peaks in a row now
    arm a trend that F* and the known peak follow down."""
    cell = BenchCell("slow", 100.0, 16.0, 0.4, adhesion=_staircase(0.4, 0.07, 40.0, 0.5))
    ideal = ideal_stop(cell.case()).s_stop_m
    with_trend = _TrendWatch("default")
    m_on, _ = run_brake(cell.case(), with_trend)
    without = _TrendWatch("default", {"trend_window_s": 0.0})
    m_off, _ = run_brake(cell.case(), without)
    assert with_trend.min_trend < -0.1 and without.min_trend == 0.0
    assert with_trend.last["slides"] < without.last["slides"]
    assert m_on["s_stop_m"] / ideal < m_off["s_stop_m"] / ideal - 0.05
    assert m_on["wheel_lock_s"] == 0.0


@pytest.mark.parametrize(
    "cell",
    [
        BenchCell("dry", 150.0, 12.0, 0.4),
        BenchCell("patch", 100.0, 16.0, 0.4, adhesion=(AdhesionStep(5.6, 16.9, 0.07),)),
    ],
    ids=["dry", "patch"],
)
def test_one_lower_peak_is_not_a_trend(cell: BenchCell) -> None:
    """Over-braking on dry rail, or one patch among dry rail, must not start a falling trend."""
    ctrl = _TrendWatch("default")
    run_brake(cell.case(), ctrl)
    assert ctrl.min_trend == 0.0


class _ClimbWatch(_Internals):
    """Also records whether F* climbed (the probe's 'yes' climb or the climb after a drop) at low speed."""

    def __init__(self, name: str, params: dict[str, object] | None = None) -> None:
        super().__init__(name)
        if params:
            self.inner = get_controller(name, params)
        self.climbed_after_drop = False

    def update(self, state, demand_bar):  # type: ignore[no-untyped-def]
        out = super().update(state, demand_bar)
        it = out.internals
        if it.get("drops", 0.0) >= 1.0 and it.get("probing", 0.0) >= 2.0 and it.get("probes", 0.0) == 0.0:
            self.climbed_after_drop = True
        return out


def test_after_a_drop_at_low_speed_the_brake_climbs_back_instead_of_creeping() -> None:
    """0.5 m patches of μ0 0.05 every 2 m on μ0 0.3 rail at 50 km/h: after a slide read as a drop, σ cannot
    read the steep part at the small force re-applied (5-6 m/s), so F* crept up at +60 %/s for the rest of the
    dry rail. It now climbs like the demand until the rail says stop (a slide or the creepage knee)."""
    patches = tuple(AdhesionStep(1.0 + 2.0 * k, 1.5 + 2.0 * k, 0.05) for k in range(4))
    cell = BenchCell("short 0.5 m", 50.0, 12.0, 0.3, adhesion=patches)
    ideal = ideal_stop(cell.case()).s_stop_m
    ratios = {}
    # "off" without the ninth round's exit push too: a wheel leaving a patch still sliding starts the same climb
    for name, params in (("on", None), ("off", {"drop_climb": False, "exit_push": 0.0})):
        ctrl = _ClimbWatch("default", params)
        m, _ = run_brake(cell.case(), ctrl)
        ratios[name] = m["s_stop_m"] / ideal
        assert ctrl.last["drops"] >= 1
        assert ctrl.climbed_after_drop == (name == "on")
        assert m["wheel_lock_s"] == 0.0
    assert ratios["on"] < ratios["off"] - 0.05  # harness: 1.39 -> 1.29


class _KnownPeakClimbWatch(_Internals):
    """Counts the cycles of a climb after a drop while a learned peak is still known."""

    def __init__(self, name: str, params: dict[str, object] | None = None) -> None:
        super().__init__(name)
        if params:
            self.inner = get_controller(name, params)
        self.climb_cycles = 0

    def update(self, state, demand_bar):  # type: ignore[no-untyped-def]
        out = super().update(state, demand_bar)
        it = out.internals
        if it["drops"] >= 1.0 and it["probing"] >= 2.0 and it["f_peak_n"] > 0.0:
            self.climb_cycles += 1
        return out


def test_after_a_drop_found_while_dumped_the_brake_climbs_back_to_the_peak_still_known() -> None:
    """A 1 m patch of μ0 0.06 met at ~3.5 m/s on μ0 0.35 rail (50 km/h, 12 t): below 3 m/s σ is not read, so the
    slide is taken for over-braking, and the small force that pushes the dumped wheel shows it was a drop
    (``slide_force_drop``), which gives back the dry peak learned before. The re-application then climbs to it
    (``drop_climb_to_peak``); without, F* crept up from the patch's force by the 97 %-reached rule (harness:
    1.249 -> 1.122 x ideal). The wheel locks on the patch either way (the caliper cannot vent before it stops)."""
    cell = BenchCell("patch at 3.5 m/s", 50.0, 12.0, 0.35, adhesion=(AdhesionStep(7.5, 8.5, 0.06),))
    ideal = ideal_stop(cell.case()).s_stop_m
    ratios = {}
    for name, params in (("on", None), ("off", {"drop_climb_to_peak": False})):
        ctrl = _KnownPeakClimbWatch("default", params)
        m, _ = run_brake(cell.case(), ctrl)
        ratios[name] = m["s_stop_m"] / ideal
        assert ctrl.last["drops"] >= 1.0
        assert (ctrl.climb_cycles > 0) == (name == "on")
    assert ratios["on"] < ratios["off"] - 0.05
