"""The config loader: the shipped rig config loads, and bad input names the field and the rule."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigctl.base.errors import ConfigError
from rigctl.base.yamlio import validate_data
from rigctl.config import RigConfig, load_rig_config


def test_shipped_rig_config_loads() -> None:
    cfg = load_rig_config()
    assert isinstance(cfg, RigConfig)
    assert cfg.loop.rate_hz > 0


def test_unknown_field_is_named() -> None:
    with pytest.raises(ConfigError, match=r"loop\.rate_hzz: unknown field"):
        validate_data(RigConfig, {"loop": {"rate_hzz": 5}}, "x.yaml")


def test_out_of_range_value_names_field_and_rule() -> None:
    with pytest.raises(ConfigError, match=r"x.yaml: loop\.rate_hz: .*greater than or equal to 10.*got -1"):
        validate_data(RigConfig, {"loop": {"rate_hz": -1}}, "x.yaml")


def test_missing_file_and_bad_yaml(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_rig_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("loop: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_rig_config(bad)


def test_a_tare_longer_than_pre_flight_allows_is_an_input_error() -> None:
    """A tare that cannot finish before the pre-flight timeout would fail every run's pre-flight (exit 1,
    "pre-flight checks did not pass"): it is the config that is wrong, so it is refused at load (exit 2)."""
    with pytest.raises(
        ConfigError, match=r"x.yaml: safety: .*tare_s 5 s does not fit in preflight_timeout_s 3 s"
    ):
        validate_data(RigConfig, {"safety": {"tare_s": 5}}, "x.yaml")
    validate_data(RigConfig, {"safety": {"tare_s": 5, "preflight_timeout_s": 6}}, "x.yaml")
