"""Manoeuvre files: the shipped ones load; invalid ones name the field and the rule."""

from __future__ import annotations

from pathlib import Path

import pytest

from rigctl.base.errors import ConfigError
from rigctl.base.paths import configs_dir
from rigctl.control.manoeuvre import load_manoeuvre

SHIPPED = sorted((configs_dir() / "manoeuvres").glob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_manoeuvres_load(path: Path) -> None:
    m = load_manoeuvre(path)
    assert m.name == path.stem
    assert 1.0 <= m.brake.pressure_bar <= 8.0


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("axle_load_t: 12\n", r"v0_kmh: Field required"),
        ("v0_kmh: 500\naxle_load_t: 12\n", r"v0_kmh: Input should be less than or equal to 400"),
        ("v0_kmh: 100\naxle_load_t: 30\n", r"axle_load_t: Input should be less than or equal to 25"),
        ("v0_kmh: 100\naxle_load_t: 12\nbrake: {pressure_bar: 9}\n", r"brake\.pressure_bar: .*1\.0–8\.0 bar"),
        ("v0_kmh: 100\naxle_load_t: 12\nbrake: {pressure_bar: 0.5}\n", r"brake\.pressure_bar"),
        ("v0_kmh: 100\naxle_load_t: 12\nbrake: {ramp: 1}\n", r"brake\.ramp: unknown field"),
        ("v0_kmh: fast\naxle_load_t: 12\n", r"v0_kmh: Input should be a valid number"),
        ("- 1\n- 2\n", r"expected a mapping"),
    ],
)
def test_invalid_manoeuvre_names_field(tmp_path: Path, text: str, pattern: str) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=pattern) as exc:
        load_manoeuvre(p)
    assert str(p) in str(exc.value)
