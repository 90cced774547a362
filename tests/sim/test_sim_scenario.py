"""Scenario files: every shipped one loads; bad input names the field and the rule; μ0 along the distance."""

from __future__ import annotations

from pathlib import Path

import pytest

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


@pytest.mark.parametrize(
    ("data", "pattern"),
    [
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
