"""Plant parameters: the shipped config is the documented defaults; bad values give named errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigctl.base.errors import ConfigError
from rigctl.base.yamlio import load_yaml, validate_data
from rigctl.config import RigConfig, load_rig_config
from rigctl.model.params import PlantParams
from rigctl.model.plant import rig_constants


def test_shipped_plant_section_equals_defaults() -> None:
    assert load_rig_config().plant == PlantParams()


def test_negative_radius_names_field_and_rule() -> None:
    with pytest.raises(
        ConfigError,
        match=r"rig.yaml: plant\.geometry\.wheel_radius_m: .*greater than or equal to 0.02.*got -0.092",
    ):
        validate_data(RigConfig, {"plant": {"geometry": {"wheel_radius_m": -0.092}}}, "rig.yaml")


def test_typo_is_an_unknown_field() -> None:
    with pytest.raises(ConfigError, match=r"plant\.caliper\.pad_muu: unknown field"):
        validate_data(RigConfig, {"plant": {"caliper": {"pad_muu": 0.4}}}, "rig.yaml")


def test_valve_range_must_be_ordered(tmp_path: Path) -> None:
    f = tmp_path / "plant.yaml"
    f.write_text("valve:\n  min_regulated_bar: 8\n  max_regulated_bar: 1\n")
    with pytest.raises(ConfigError, match=rf"{f.name}: valve: .*max_regulated_bar must be greater"):
        load_yaml(PlantParams, f)


def test_wrong_type_is_named() -> None:
    with pytest.raises(ConfigError, match=r"plant\.contact\.saturation_exponent: .*number"):
        validate_data(RigConfig, {"plant": {"contact": {"saturation_exponent": "two"}}}, "rig.yaml")


def test_bad_mass_is_rejected() -> None:
    with pytest.raises(ConfigError, match="mass_kg"):
        rig_constants(PlantParams(), 0.0)


def test_derived_constants_match_the_paper() -> None:
    k = rig_constants(PlantParams(), 200.0)
    # eq. 1: 200 kg -> 6.48 kg m² of flywheel (referred to the roller)
    assert k.flywheel_inertia_kgm2 == pytest.approx(6.48)
    k96 = rig_constants(PlantParams(), 96.0)
    # NOTES: the lever is ≈ 0.0955 m and the effective mass ≈ 2.5 % above 96 kg
    assert k96.lever_m == pytest.approx(0.0955, abs=2e-4)
    assert k96.effective_mass_kg / 96.0 == pytest.approx(1.025, abs=0.005)
    assert k96.normal_force_n == pytest.approx(96 * 9.81 / 2)
    # an explicit flywheel overrides eq. 1, scaled by the gear ratio squared
    p = PlantParams.model_validate({"inertia": {"flywheel_inertia_kgm2": 0.0311}})
    assert rig_constants(p, 96.0).flywheel_inertia_kgm2 == pytest.approx(3.11)
