"""The loaders' limits, one rule each: size, aliases, depth, UTF-8, binary, NaN/inf, duplicate keys, odd files,
and the range rules for values that were accepted and then crashed or hung the plant (issue 11)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from rigctl.base.errors import ConfigError
from rigctl.base.yamlio import MAX_FILE_BYTES, read_yaml, validate_data
from rigctl.cli.main import main
from rigctl.config import RigConfig, load_rig_config
from rigctl.control.manoeuvre import Manoeuvre, load_manoeuvre
from rigctl.model.contact import hertz_contact
from rigctl.sim.scenario import Scenario, load_scenario

GOOD = "v0_kmh: 100\naxle_load_t: 12\n"
BOMB = (
    'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    "b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\n"
    "c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
    "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\n"
    "e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n"
    "f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\n"
    "g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]\n"
    "h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]\n"
    "i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]\n"
)


def _write(tmp_path: Path, data: str | bytes, name: str = "m.yaml") -> Path:
    p = tmp_path / name
    if isinstance(data, str):
        p.write_text(data, encoding="utf-8")
    else:
        p.write_bytes(data)
    return p


def _error(loader: object, path: Path) -> str:
    with pytest.raises(ConfigError) as info:
        loader(path)  # type: ignore[operator]
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    return message


def test_alias_bomb_is_rejected(tmp_path: Path) -> None:
    assert len(BOMB.encode()) < 430  # the issue's 424-byte file, give or take the strings' spelling
    msg = _error(load_manoeuvre, _write(tmp_path, BOMB))
    assert "alias" in msg


def test_few_aliases_that_expand_hugely_are_rejected(tmp_path: Path) -> None:
    # 2 aliases per level, 20 levels: 40 aliases (under the alias count) standing for 2^20 nodes
    lines = ["l0: &l0 [x, x]"] + [f"l{i}: &l{i} [*l{i - 1}, *l{i - 1}]" for i in range(1, 21)]
    msg = _error(load_manoeuvre, _write(tmp_path, "\n".join(lines) + "\n"))
    assert "alias" in msg or "deeper" in msg


def test_a_few_aliases_are_fine(tmp_path: Path) -> None:
    data = read_yaml(_write(tmp_path, "a: &x {p: 1}\nb: *x\nc: {<<: *x, q: 2}\n"))
    assert data == {"a": {"p": 1}, "b": {"p": 1}, "c": {"p": 1, "q": 2}}


def test_recursive_alias(tmp_path: Path) -> None:
    assert "recursive alias" in _error(load_manoeuvre, _write(tmp_path, "a: &r [1, *r]\n"))


@pytest.mark.parametrize(
    "text", ["v0_kmh: " + "[" * 5000 + "]" * 5000, "a:\n" + "".join(" " * i + "b:\n" for i in range(1, 200))]
)
def test_deep_nesting(tmp_path: Path, text: str) -> None:
    assert "nested deeper than" in _error(load_manoeuvre, _write(tmp_path, text))


def test_invalid_utf8_names_the_byte(tmp_path: Path) -> None:
    msg = _error(load_manoeuvre, _write(tmp_path, b"name: caf\xe9\n" + GOOD.encode()))
    assert "byte 9: not valid UTF-8" in msg


def test_binary_file(tmp_path: Path) -> None:
    assert "binary file" in _error(load_rig_config, _write(tmp_path, b"\x89PNG\r\n\x1a\n\x00\x00"))


def test_control_character(tmp_path: Path) -> None:
    assert "unacceptable character #x0007" in _error(load_manoeuvre, _write(tmp_path, "v0_kmh: 1\x07\n"))


def test_too_large(tmp_path: Path) -> None:
    msg = _error(load_manoeuvre, _write(tmp_path, GOOD + "#" * MAX_FILE_BYTES))
    assert "too large" in msg


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("v0_kmh: .nan\naxle_load_t: 12\n", "v0_kmh"),
        ("v0_kmh: -.inf\naxle_load_t: 12\n", "v0_kmh"),
        ("v0_kmh: !!float nan\naxle_load_t: 12\n", "v0_kmh"),
        ("v0_kmh: 1.0e999\naxle_load_t: 12\n", "v0_kmh"),
        ("v0_kmh: 'nan'\naxle_load_t: 12\n", "v0_kmh"),
        (GOOD + "brake: {pressure_bar: .inf}\n", "brake.pressure_bar"),
        (GOOD + "extra: [1, [2, .nan]]\n", "extra.1.1"),
    ],
)
def test_nan_and_inf_are_rejected_with_their_path(tmp_path: Path, text: str, field: str) -> None:
    msg = _error(load_manoeuvre, _write(tmp_path, text))
    assert f": {field}: must be a finite number" in msg


def test_nan_in_a_list_of_faults(tmp_path: Path) -> None:
    text = "faults:\n  - {at_s: 1.0, kind: spike, target: wheel_encoder, amplitude: .nan}\n"
    assert "faults.0.amplitude: must be a finite number" in _error(load_scenario, _write(tmp_path, text))


def test_nan_built_in_code_is_rejected_by_the_model() -> None:
    with pytest.raises(ConfigError, match="v0_kmh: must be a finite number"):
        validate_data(Manoeuvre, {"v0_kmh": float("nan"), "axle_load_t": 12}, "code")


def test_duplicate_key(tmp_path: Path) -> None:
    msg = _error(load_manoeuvre, _write(tmp_path, GOOD + "brake: {ramp_s: 1}\nv0_kmh: 50\n"))
    assert "v0_kmh: duplicate key (first at line 1)" in msg
    nested = _error(load_rig_config, _write(tmp_path, "loop:\n  rate_hz: 1000\n  rate_hz: 500\n", "r.yaml"))
    assert "loop.rate_hz: duplicate key" in nested


@pytest.mark.parametrize(
    ("text", "rule"),
    [
        ("v0_kmh: !!python/object/apply:os.system [echo hi]\n", "could not determine a constructor"),
        ("a: 1\n---\nb: 2\n", "expected a single document"),
        ("v0_kmh: 2025-02-30\n", "day is out of range"),
        ("- 1\n- 2\n", "expected a mapping"),
        ("1: x\n", "a field name must be text"),
        ("a: [1, 2\n", "not valid YAML"),
    ],
)
def test_odd_yaml(tmp_path: Path, text: str, rule: str) -> None:
    assert rule in _error(load_manoeuvre, _write(tmp_path, text))


@pytest.mark.parametrize(
    "value",
    [
        "!!float ''",
        "!!float",
        "!!float _",
        "!!int +",
        "!!int ''",
        "!!bool maybe",
        "!!timestamp x",
        "!!binary 'A'",
    ],
)
def test_a_scalar_its_tag_cannot_be_names_the_field(tmp_path: Path, value: str) -> None:
    """PyYAML's constructors raise IndexError/KeyError/AttributeError (not a YAMLError) on these; random
    fuzzing found ``? !!float`` crashing `rigctl run --scenario` with a traceback."""
    msg = _error(load_scenario, _write(tmp_path, f"mu0: 0.4\nadhesion: []\nnoise:\n  wheel: {value}\n"))
    assert "noise.wheel: " in msg and "is not a valid !!" in msg, msg
    assert "not a valid !!" in _error(load_scenario, _write(tmp_path, "mu0: 0.4\n? !!float \n"))


def test_not_a_regular_file(tmp_path: Path) -> None:
    assert "not a regular file" in _error(load_manoeuvre, tmp_path)
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # reading it would block forever
    assert "not a regular file" in _error(load_manoeuvre, fifo)


def test_dangling_symlink_is_not_followed(tmp_path: Path) -> None:
    link = tmp_path / "link.yaml"
    link.symlink_to(tmp_path / "gone.yaml")
    assert "file not found" in _error(load_manoeuvre, link)


@pytest.mark.parametrize(
    ("model", "data", "field"),
    [
        (Manoeuvre, {"v0_kmh": 1e-12, "axle_load_t": 12}, "v0_kmh"),  # tripped 'overspeed' at 0 m/s
        (Manoeuvre, {"v0_kmh": 100, "axle_load_t": 1e-12}, "axle_load_t"),  # could never stop
        (Manoeuvre, {"v0_kmh": 100, "axle_load_t": 12, "brake": {"ramp_s": -1}}, "brake.ramp_s"),
        (Manoeuvre, {"v0_kmh": 100, "axle_load_t": 12, "spinup": {"tolerance": 1e-9}}, "spinup.tolerance"),
        (RigConfig, {"plant": {"geometry": {"wheel_radius_m": 0}}}, "plant.geometry.wheel_radius_m"),
        (RigConfig, {"plant": {"geometry": {"roller_radius_m": 1e-12}}}, "plant.geometry.roller_radius_m"),
        (
            RigConfig,
            {"plant": {"contact": {"roller_crown_radius_m": 1e12}}},
            "plant.contact.roller_crown_radius_m",
        ),
        (RigConfig, {"plant": {"contact": {"f11_override_n": 1e-12}}}, "plant.contact.f11_override_n"),
        (RigConfig, {"plant": {"contact": {"gravity_mps2": 1e-12}}}, "plant.contact.gravity_mps2"),
        (RigConfig, {"loop": {"realtime": {"cpu_affinity": [-1]}}}, "loop.realtime.cpu_affinity.0"),
        (Scenario, {"faults": [{"at_s": -1, "kind": "estop"}]}, "faults.0.at_s"),
        (
            Scenario,
            {"faults": [{"at_s": 1, "kind": "noise_burst", "target": "drive", "amplitude": -2}]},
            "faults.0",
        ),
        (
            Scenario,
            {"faults": [{"at_s": 1, "kind": "spike", "target": "valve", "amplitude": 1e300}]},
            "faults.0.amplitude",
        ),
        (Scenario, {"faults": [{"at_s": 1, "kind": "estop", "amplitude": 3}]}, "faults.0"),
    ],
)
def test_nonsense_values_are_rejected(model: type, data: dict[str, object], field: str) -> None:
    with pytest.raises(ConfigError, match="^src: " + re.escape(field) + ": "):
        validate_data(model, data, "src")


def test_hertz_outside_its_range_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="curvature ratio"):
        hertz_contact(470.0, 0.092, 0.18, None, 1e12, 2.1e11, 0.3)


def test_every_shipped_file_still_loads() -> None:
    from rigctl.base.paths import configs_dir, sim_dir
    from rigctl.can.calibration import load_calibration
    from rigctl.model.reference import load_reference

    load_rig_config()
    load_calibration()
    load_reference()
    for p in sorted((configs_dir() / "manoeuvres").glob("*.yaml")):
        load_manoeuvre(p)
    for p in sorted((sim_dir() / "scenarios").glob("*.yaml")):
        load_scenario(p)


@pytest.mark.parametrize(
    ("args", "text", "expect"),
    [
        (["run"], "v0_kmh: .nan\naxle_load_t: 12\n", "v0_kmh: must be a finite number"),
        (["run"], BOMB, "alias"),
        (["run"], "v0_kmh: 100\naxle_load_t: 12\nbrake: {pressure_bar: 9}\n", "brake.pressure_bar"),
        (["run", "--scenario"], "mu0: 0.4\nmu0: 0.2\n", "mu0: duplicate key"),
        (["run", "--rig"], "plant: {geometry: {wheel_radius_m: -1}}\n", "plant.geometry.wheel_radius_m"),
    ],
)
def test_cli_exits_2_naming_file_and_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], text: str, expect: str
) -> None:
    bad = _write(tmp_path, text, "bad.yaml")
    good = _write(tmp_path, GOOD, "good.yaml")
    argv = [*args, str(bad), str(good)] if len(args) > 1 else [*args, str(bad)]
    if len(args) > 1:  # the bad file is the option's value; the manoeuvre is the good one
        argv = ["run", str(good), args[1], str(bad), "--clock", "lockstep", "--no-log", "--json"]
    else:
        argv += ["--clock", "lockstep", "--no-log", "--json"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and expect in err, err
    assert "Traceback" not in err
