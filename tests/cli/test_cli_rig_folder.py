"""Shipped data found from anywhere; a rig folder (``--rig DIR`` / ``RIGCTL_RIG``) over it; ``rigctl init``;
manoeuvres and scenarios by name or path."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from rigctl.base import paths
from rigctl.base.errors import ConfigError
from rigctl.cli.main import main
from rigctl.config import load_rig_config


@pytest.fixture(autouse=True)
def _no_user_rig(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(paths.ENV_RIG, raising=False)
    monkeypatch.delenv("RIGCTL_BACKEND", raising=False)
    paths.set_rig(None)


def test_shipped_data_is_found_whatever_the_working_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    assert paths.default_rig_config().is_file()
    assert paths.dbc_path().is_file()
    assert (paths.shipped_scenarios_dir() / "dry.yaml").is_file()
    assert (paths.sim_dir() / "reference" / "paper_tables.yaml").is_file()
    assert paths.bringup_script("setup-can0.sh").is_file()
    assert paths.resolve_manoeuvre("paper-100kmh-12t").is_file()
    assert load_rig_config().can.dbc is None


def test_names_and_paths_resolve_and_a_bad_name_lists_the_good_ones(tmp_path: Path) -> None:
    assert paths.resolve_manoeuvre("paper-50kmh-12t").name == "paper-50kmh-12t.yaml"
    assert paths.resolve_manoeuvre("paper-50kmh-12t.yaml").name == "paper-50kmh-12t.yaml"
    assert paths.resolve_scenario("wet").name == "wet.yaml"
    mine = tmp_path / "m.yaml"
    mine.write_text("v0_kmh: 50\n")
    assert paths.resolve_manoeuvre(mine) == mine
    with pytest.raises(ConfigError, match="paper-100kmh-12t"):
        paths.resolve_manoeuvre("paper-100kmh-12")
    with pytest.raises(ConfigError, match="wet"):
        paths.resolve_scenario("wett")


def test_init_writes_a_rig_folder_and_refuses_to_overwrite(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = tmp_path / "myrig"
    assert main(["init", str(rig)]) == 0
    assert (rig / "rig.yaml").read_text() == paths.default_rig_config().read_text()  # comments kept
    assert (rig / "calibration.yaml").is_file()
    shipped = sorted(p.name for p in paths.shipped_manoeuvres_dir().glob("*.yaml"))
    assert sorted(p.name for p in (rig / "manoeuvres").glob("*.yaml")) == shipped
    assert (rig / "scenarios").is_dir()
    capsys.readouterr()
    (rig / "rig.yaml").write_text("loop: {rate_hz: 500}\n")
    assert main(["init", str(rig)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert (rig / "rig.yaml").read_text() == "loop: {rate_hz: 500}\n"
    assert main(["init", str(rig), "--force"]) == 0
    assert (rig / "rig.yaml").read_text() == paths.default_rig_config().read_text()


def _rig_folder(tmp_path: Path) -> Path:
    rig = tmp_path / "rig"
    assert main(["init", str(rig)]) == 0
    data = yaml.safe_load((rig / "rig.yaml").read_text())
    data["sim"]["seed"] = 7
    (rig / "rig.yaml").write_text(yaml.safe_dump(data))
    m = yaml.safe_load((rig / "manoeuvres" / "paper-50kmh-12t.yaml").read_text())
    (rig / "manoeuvres" / "mine.yaml").write_text(yaml.safe_dump({**m, "name": "mine"}))
    (rig / "scenarios" / "icy.yaml").write_text("friction_law: fingberg\nmu0: 0.05\n")
    return rig


def test_rig_folder_overrides_the_shipped_config_calibration_and_names(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rig = _rig_folder(tmp_path)
    for how in ("flag", "env"):
        if how == "flag":
            paths.set_rig(rig)
        else:
            paths.set_rig(None)
            monkeypatch.setenv(paths.ENV_RIG, str(rig))
        cfg = load_rig_config()
        assert cfg.sim.seed == 7
        assert cfg.can.calibration == rig / "calibration.yaml"
        assert paths.resolve_manoeuvre("mine") == rig / "manoeuvres" / "mine.yaml"
        assert paths.resolve_scenario("icy") == rig / "scenarios" / "icy.yaml"
        assert paths.resolve_scenario("wet") == paths.shipped_scenarios_dir() / "wet.yaml"  # shipped still
        assert paths.logs_dir() == rig / "logs"
        assert "mine" in paths.available("manoeuvres")
    # the rig file itself works too, its folder being the rig folder
    assert load_rig_config(rig / "rig.yaml").can.calibration == rig / "calibration.yaml"


def test_relative_files_in_the_rig_config_are_relative_to_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rig = tmp_path / "r"
    rig.mkdir()
    (rig / "rig.yaml").write_text("can: {dbc: contract/rig.dbc, calibration: cal/c.yaml}\n")
    monkeypatch.chdir(tmp_path)
    cfg = load_rig_config(rig)
    assert cfg.can.dbc == rig / "contract" / "rig.dbc"
    assert cfg.can.calibration == rig / "cal" / "c.yaml"


def test_a_missing_rig_folder_says_how_to_make_one(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="rigctl init"):
        load_rig_config(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="rigctl init"):
        load_rig_config(tmp_path / "empty")


def test_run_by_name_with_a_rig_folder_from_anywhere(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = _rig_folder(tmp_path)
    work = tmp_path / "empty"
    work.mkdir()
    monkeypatch.chdir(work)
    code = main(["run", "mine", "--rig", str(rig), "--clock", "lockstep", "--scenario", "icy", "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code in (0, 1)
    assert summary["manoeuvre"] == "mine"
    assert Path(summary["log"]).parent == rig / "logs"
    assert list(work.iterdir()) == []  # nothing written where the command ran
    assert paths.rig_path() is None  # main() leaves no rig behind for the next caller


def test_binary_yaml_is_an_input_error_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "m.yaml"
    bad.write_bytes(b"\xff\xfe\x00\x81binary\x00")
    assert main(["run", str(bad), "--clock", "lockstep", "--no-log"]) == 2
    err = capsys.readouterr().err
    assert "binary" in err and "Traceback" not in err
    assert main(["run", str(tmp_path), "--clock", "lockstep", "--no-log"]) == 2
    assert "not a regular file" in capsys.readouterr().err
