"""Scenario files: every shipped one loads; bad input names the field and the rule; μ0 along the distance."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigctl.base.errors import ConfigError
from rigctl.base.yamlio import validate_data
from rigctl.sim.scenario import SENSOR_TARGETS, Scenario, load_scenario, scenarios_dir

SHIPPED = sorted(scenarios_dir().glob("*.yaml"))


def test_shipped_scenarios_cover_the_issue() -> None:
    names = {p.stem for p in SHIPPED}
    for required in ("dry", "wet", "contaminated", "very-low-adhesion", "sudden-drop", "low-adhesion-patch"):
        assert required in names
    kinds = {f.kind for p in SHIPPED for f in load_scenario(p).faults}
    from typing import get_args

    from rigctl.sim.scenario import FaultKind

    assert kinds == set(get_args(FaultKind)), "every fault kind has a shipped scenario"
    assert kinds >= {
        "sensor_dropout",
        "frozen_value",
        "noise_burst",
        "spike",
        "counter_reset",
        "stuck_valve",
        "slow_valve",
        "unknown_id_flood",
        "estop",
        "rogue_command",
        "rogue_estop_clear",
    }
    dropout_targets = {
        f.target for p in SHIPPED for f in load_scenario(p).faults if f.kind == "sensor_dropout"
    }
    assert dropout_targets == set(SENSOR_TARGETS)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_each_shipped_scenario_loads(path: Path) -> None:
    sc = load_scenario(path)
    assert 0.0 < sc.mu0 <= 1.0


def test_rail_conditions_have_the_papers_mu0() -> None:
    assert load_scenario().mu0 == 0.4  # default = dry
    assert load_scenario("wet").mu0 == 0.2
    assert load_scenario("contaminated").mu0 == 0.14
    assert load_scenario("very-low-adhesion").mu0 == 0.07


def test_mu0_along_the_roller_distance() -> None:
    sc = load_scenario("low-adhesion-patch")
    assert sc.mu0_at(None) == 0.4
    assert sc.mu0_at(19.99) == 0.4
    assert sc.mu0_at(20.0) == 0.07
    assert sc.mu0_at(44.9) == 0.07
    assert sc.mu0_at(45.0) == 0.4
    drop = load_scenario("sudden-drop")
    assert drop.mu0_at(1e6) == 0.07


def _mu0_by_scan(sc: Scenario, distance_m: float) -> float:
    """The rule as docs/sim.md states it: the last change in file order that covers the distance wins."""
    mu0 = sc.mu0
    for c in sc.adhesion:
        if distance_m >= c.from_m and (c.to_m is None or distance_m < c.to_m):
            mu0 = c.mu0
    return mu0


@given(
    changes=st.lists(
        st.tuples(
            st.sampled_from([0.0, 0.5, 1.0, 2.0, 2.5, 4.0]),
            st.one_of(st.none(), st.sampled_from([0.25, 0.5, 1.0, 3.0])),
            st.sampled_from([0.03, 0.07, 0.2, 0.3]),
        ),
        max_size=7,
    )
)
@settings(max_examples=300, deadline=None)
def test_mu0_lookup_equals_the_rule_with_overlaps(changes: list[tuple[float, float | None, float]]) -> None:
    sc = Scenario(
        mu0=0.4,
        adhesion=[{"from_m": a, "to_m": None if d is None else a + d, "mu0": m} for a, d, m in changes],
    )
    for x in [-1.0, *[i * 0.25 for i in range(30)], 1e4]:
        assert sc.mu0_at(x) == _mu0_by_scan(sc, x), x
    assert sc.mu0_at(None) == 0.4
    assert sc.mu0_at(math.nan) == _mu0_by_scan(sc, math.nan) == 0.4
    # a copy with another μ0 (model_copy skips validation) resolves afresh
    assert sc.model_copy(update={"mu0": 0.5}).mu0_at(1e4) == _mu0_by_scan(
        sc.model_copy(update={"mu0": 0.5}), 1e4
    )


def test_profiles_expand_into_adhesion_changes() -> None:
    sc = load_scenario("fluctuating-adhesion")
    assert sc.profiles == [] and len(sc.adhesion) > 30
    assert sc.adhesion[0].from_m == 0.0 and sc.adhesion[-1].to_m == 150.0
    assert all(0.05 <= c.mu0 <= 0.3 for c in sc.adhesion)
    assert all(a.to_m == b.from_m for a, b in zip(sc.adhesion, sc.adhesion[1:], strict=False))
    assert sc.mu0_at(200.0) == 0.2
    # the dump (what a log's config records) loads back to the same scenario, not expanded twice
    assert Scenario.model_validate(sc.model_dump()) == sc
    # own changes first, then each profile's steps: a later profile wins where they overlap
    mixed = Scenario(
        mu0=0.4,
        adhesion=[{"from_m": 0.0, "to_m": 100.0, "mu0": 0.1}],
        profiles=[
            {"kind": "repeat", "from_m": 2.0, "to_m": 20.0, "mu0": 0.05, "length_m": 1.0, "period_m": 5.0}
        ],
    )
    assert [mixed.mu0_at(x) for x in (1.0, 2.5, 4.0, 7.5, 50.0, 150.0)] == [0.1, 0.05, 0.1, 0.05, 0.1, 0.4]
    # another seed is another rail; the same seed the same one
    other = validate_data(Scenario, {"profiles": [{**sc_profile(), "seed": 2}]}, "x.yaml")
    again = validate_data(Scenario, {"profiles": [sc_profile()]}, "x.yaml")
    assert other.adhesion != again.adhesion
    assert again.adhesion == validate_data(Scenario, {"profiles": [sc_profile()]}, "x.yaml").adhesion


def sc_profile() -> dict[str, object]:
    return {"kind": "random", "from_m": 0, "to_m": 50, "mu0_min": 0.05, "mu0_max": 0.3, "seed": 1}


@pytest.mark.parametrize(
    ("data", "pattern"),
    [
        (
            {"profiles": [{"kind": "random", "from_m": 0, "to_m": 5, "mu0_min": 0.1}]},
            r"profiles\.0: .*needs mu0_max",
        ),
        ({"profiles": [{"kind": "wavy", "from_m": 0, "to_m": 5}]}, r"profiles\.0\.kind: "),
        (
            {
                "profiles": [
                    {"kind": "ramp", "from_m": 0, "to_m": 1e5, "mu0_from": 0.1, "mu0_to": 0.2, "step_m": 0.5}
                ]
            },
            r"x\.yaml: profiles\.0: .*expands to up to 200000 adhesion changes.*step_m",
        ),
        (
            {
                "profiles": [
                    {
                        "kind": "random",
                        "from_m": 0,
                        "to_m": 10,
                        "mu0_min": 0.1,
                        "mu0_max": 0.2,
                        "segment_min_m": 1e-12,
                    }
                ]
            },
            r"profiles\.0: .*segment_min_m",
        ),
        (
            {
                "profiles": [
                    {"kind": "repeat", "from_m": 0, "to_m": 6e4, "mu0": 0.1, "length_m": 0.1, "period_m": 1}
                ]
                * 2
            },
            r"x\.yaml: .*profiles expand to up to 120000 adhesion changes",
        ),
        ({"mu0": 1.5}, r"x\.yaml: mu0: .*less than or equal to 1"),
        ({"friction_law": "coulomb"}, r"x\.yaml: friction_law: .*unknown friction law"),
        (
            {"adhesion": [{"from_m": 10, "to_m": 5, "mu0": 0.1}]},
            r"adhesion\.0: .*to_m .* greater than from_m",
        ),
        ({"faults": [{"at_s": 1, "kind": "sensor_dropout"}]}, r"faults\.0: .*needs target"),
        ({"faults": [{"at_s": 1, "kind": "estop", "target": "valve"}]}, r"faults\.0: .*takes no target"),
        ({"faults": [{"at_s": 1, "kind": "meltdown"}]}, r"faults\.0\.kind: "),
        ({"faults": [{"at_s": -1, "kind": "estop"}]}, r"faults\.0\.at_s: .*greater than or equal to 0"),
        ({"fault": []}, r"x\.yaml: fault: unknown field"),
    ],
)
def test_bad_scenarios_name_field_and_rule(data: dict[str, object], pattern: str) -> None:
    with pytest.raises(ConfigError, match=pattern):
        validate_data(Scenario, data, "x.yaml")


def test_bare_name_and_missing_file(tmp_path: Path) -> None:
    assert load_scenario("wet") == load_scenario(scenarios_dir() / "wet.yaml")
    with pytest.raises(ConfigError, match="file not found"):
        load_scenario(tmp_path / "nope.yaml")


def test_sim_section_of_the_rig_config_is_validated() -> None:
    from rigctl.config import RigConfig, load_rig_config

    sim = load_rig_config().sim
    assert sim.frame_s == 0.001 and sim.valve.failsafe in ("vent", "hold")
    with pytest.raises(ConfigError, match=r"sim\.force_beam\.noise_nn: unknown field"):
        validate_data(RigConfig, {"sim": {"force_beam": {"noise_nn": 1}}}, "rig.yaml")
    with pytest.raises(ConfigError, match=r"sim\.valve\.failsafe: "):
        validate_data(RigConfig, {"sim": {"valve": {"failsafe": "apply"}}}, "rig.yaml")
    with pytest.raises(ConfigError, match=r"sim\.timing\.jitter_s: .*less than or equal"):
        validate_data(RigConfig, {"sim": {"timing": {"jitter_s": 0.5}}}, "rig.yaml")


def test_frame_that_does_not_divide_a_cycle_time_is_refused() -> None:
    from rigctl.config import RigConfig, load_rig_config
    from rigctl.sim.plant import make_lockstep

    rig = load_rig_config()
    bad = RigConfig.model_validate({**rig.model_dump(), "sim": {**rig.sim.model_dump(), "frame_s": 0.003}})
    with pytest.raises(ConfigError, match=r"sim\.frame_s: .* does not divide"):
        make_lockstep(bad, load_scenario(), mass_kg=96.0)


def test_a_frame_too_short_to_simulate_is_refused() -> None:
    """1 ns divides every DBC cycle time, but would take the lockstep plant ~a day per simulated second."""
    from rigctl.config import RigConfig

    with pytest.raises(ConfigError, match=r"sim\.frame_s: .*greater than or equal to 0.0001"):
        validate_data(RigConfig, {"sim": {"frame_s": 1e-9}}, "rig.yaml")
