"""The EN 15595-style programme is data: every file loads, its kinds are covered, generated profiles are
deterministic, and a broken file is a ConfigError naming the file and the field. The bench figures (release,
dumps, fill travel, utilisation) on synthetic traces."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from rigctl.base.errors import ConfigError
from rigctl.campaign import figures
from rigctl.campaign.bench import bench_programme
from rigctl.campaign.programme import KINDS, Profile, load_programme


def test_programme_loads_and_covers_every_kind() -> None:
    cells = load_programme()
    assert {c.kind for c in cells} == set(KINDS)
    assert len({c.name for c in cells}) == len(cells)
    assert {c.ramp_s for c in cells} >= {0.3, 1.0}
    assert min(c.v0_kmh for c in cells) == 50 and max(c.v0_kmh for c in cells) == 200
    assert min(c.axle_load_t for c in cells) == 12 and max(c.axle_load_t for c in cells) == 22.5
    factors = {c.realism.valve_lag_factor for c in cells} | {c.realism.valve_dead_time_factor for c in cells}
    assert {0.5, 2.0} <= factors
    quick = bench_programme(quick=True)
    assert 0 < len(quick) < len(cells)


def test_generated_profiles_are_deterministic_and_within_their_band() -> None:
    prof = Profile(kind="random", from_m=0, to_m=50, mu0_min=0.05, mu0_max=0.3, seed=4)
    a, b = prof.steps(), prof.steps()
    assert a == b and a[0].from_m == 0 and a[-1].to_m == 50
    assert all(0.05 <= s.mu0 <= 0.3 for s in a)
    assert all(x.to_m == y.from_m for x, y in itertools.pairwise(a))
    other = Profile(kind="random", from_m=0, to_m=50, mu0_min=0.05, mu0_max=0.3, seed=5).steps()
    assert [s.mu0 for s in other] != [s.mu0 for s in a]
    ramp = Profile(kind="ramp", from_m=0, to_m=10, mu0_from=0.4, mu0_to=0.1, step_m=1).steps()
    mus = [s.mu0 for s in ramp]
    assert len(ramp) == 10 and mus == sorted(mus, reverse=True) and 0.1 < mus[-1] < mus[0] < 0.4
    rep = Profile(kind="repeat", from_m=2, to_m=20, mu0=0.05, length_m=1, period_m=5).steps()
    assert [(s.from_m, s.to_m) for s in rep] == [(2, 3), (7, 8), (12, 13), (17, 18)]


def test_a_broken_programme_file_names_file_and_field(tmp_path: Path) -> None:
    (tmp_path / "x.yaml").write_text(
        "cells:\n  - {name: a, kind: drop, v0_kmh: 100, axle_load_t: 16,\n"
        "     profiles: [{kind: ramp, from_m: 0, to_m: 5}]}\n"
    )
    with pytest.raises(ConfigError, match=r"x\.yaml.*profiles"):
        load_programme(tmp_path)
    (tmp_path / "x.yaml").write_text("cells:\n  - {name: a, kind: nonsense, v0_kmh: 100, axle_load_t: 16}\n")
    with pytest.raises(ConfigError, match="kind"):
        load_programme(tmp_path)


def test_release_dumps_and_fill_travel_on_a_synthetic_trace() -> None:
    t = np.arange(0.0, 6.0, 1e-3)
    demand = np.full(t.shape, 8.0)
    p = np.full(t.shape, 4.0)
    p[(t > 1.0) & (t < 1.5)] = 0.0  # a 0.5 s release
    p[(t > 3.0) & (t < 5.5)] = 0.05  # a 2.5 s release: over the limit
    rng = np.random.default_rng(0)
    noisy = p + rng.normal(0.0, 0.01, p.shape)
    assert figures.longest_release_s(t, noisy, demand) == pytest.approx(2.5, abs=0.01)
    assert figures.longest_release_s(t, noisy, np.zeros_like(t)) == 0.0  # no demand: not a release
    assert figures.dump_count(noisy) == 2
    # rises: 0 -> 4 at the start is not counted (starts at 4), then two refills of ~4 bar
    assert figures.fill_travel_bar(noisy) == pytest.approx(4.0 + 3.95, abs=0.15)
    assert figures.free_air_l(100.0) == pytest.approx(1000 * 20e-6 * 100e5 / 101325)
    f = figures.brake_figures(t, noisy, demand, np.full(t.shape, 50.0), np.full(t.shape, 100.0))
    assert f["adhesion_utilisation_pct"] == pytest.approx(50.0)


def test_a_noise_variant_configures_the_watchdogs_pressure_noise_margin_with_the_sensor() -> None:
    """A cell with the sensors 3x as noisy runs on a rig config that says so: the watchdog's valve-pressure
    plausibility and tracking margin (``safety.valve_noise_bar``) grows with the pressure sensor's noise, as
    the valve variants configure the valve they have; the nominal cells keep the config as it is."""
    from rigctl.campaign.bench import BenchCell
    from rigctl.campaign.stack import cell_rig
    from rigctl.config import load_rig_config

    rig = load_rig_config()
    noisy = cell_rig(BenchCell("n", 100.0, 16.0, 0.2, noise_factor=3.0), rig)
    assert noisy.safety.valve_noise_bar == pytest.approx(3.0 * rig.safety.valve_noise_bar)
    assert noisy.sim.valve.pressure_noise_bar == pytest.approx(3.0 * rig.sim.valve.pressure_noise_bar)
    assert cell_rig(BenchCell("v", 100.0, 16.0, 0.2, valve_lag_factor=2.0), rig).safety == rig.safety
    assert cell_rig(BenchCell("d", 100.0, 16.0, 0.2), rig) is rig
