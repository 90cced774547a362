"""The wheel ships the data (DBC, rig config, calibration, manoeuvres, scenarios, paper tables, bring-up
scripts) and an installed rigctl finds it from an empty directory; an editable install reads the checkout.

Slow (builds a wheel, makes two venvs without downloading anything: --no-deps over this interpreter's
site-packages)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA_FOLDERS = ("configs", "drivers", "sim")

pytestmark = pytest.mark.slow


def _tracked_data() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", *DATA_FOLDERS], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    return sorted(line for line in out.splitlines() if line)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), str(ROOT)],
        check=True,
        capture_output=True,
        timeout=600,
    )
    return next(out.glob("rigctl-*.whl"))


def test_wheel_holds_every_tracked_data_file(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    tracked = _tracked_data()
    assert tracked, "git ls-files found no data (not a checkout?)"
    missing = [f for f in tracked if f"rigctl/data/{f}" not in names]
    assert not missing, missing
    for must in (
        "rigctl/data/drivers/rig.dbc",
        "rigctl/data/configs/rig.yaml",
        "rigctl/data/configs/calibration.yaml",
        "rigctl/data/sim/reference/paper_tables.yaml",
        "rigctl/data/drivers/setup-can0.sh",
    ):
        assert must in names


def _venv(path: Path) -> Path:
    subprocess.run(
        [sys.executable, "-m", "venv", "--system-site-packages", str(path)], check=True, timeout=300
    )
    return path / "bin"


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("RIGCTL_") and k != "PYTHONPATH"}
    return env


def _run(bindir: Path, cwd: Path, *argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(bindir / "rigctl"), *argv],
        cwd=cwd,
        env=_clean_env(),
        capture_output=True,
        text=True,
        timeout=600,
    )


def _where_data(bindir: Path, cwd: Path) -> Path:
    code = "from rigctl.base.paths import data_root; print(data_root())"
    out = subprocess.run(
        [str(bindir / "python"), "-c", code],
        cwd=cwd,
        env=_clean_env(),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return Path(out.strip())


def test_installed_wheel_finds_its_data_from_an_empty_directory(wheel: Path, tmp_path: Path) -> None:
    bindir = _venv(tmp_path / "venv")
    subprocess.run(
        [str(bindir / "pip"), "install", "-q", "--no-deps", "--force-reinstall", str(wheel)],
        check=True,
        timeout=600,
        env=_clean_env(),
        capture_output=True,
    )
    empty = tmp_path / "empty"
    empty.mkdir()
    root = _where_data(bindir, empty)
    assert "site-packages" in str(root) and (root / "drivers" / "rig.dbc").is_file()
    res = _run(bindir, empty, "run", "paper-50kmh-12t", "--clock", "lockstep", "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["result"] == "ok"
    assert Path(summary["log"]).parent == empty / "logs"  # no checkout: ./logs
    res = _run(bindir, empty, "check", "--clock", "lockstep", "--json", "--duration", "0.3")
    assert res.returncode == 0, res.stderr
    res = _run(bindir, empty, "paper", "--table", "1", "--json")
    assert res.returncode == 0, res.stderr
    res = _run(bindir, empty, "check", "--backend", "can", "--channel", "can7")
    assert res.returncode == 2 and "setup-can0.sh" in res.stderr  # the installed script's path
    assert str(root) in res.stderr


def test_editable_install_reads_the_checkout(tmp_path: Path) -> None:
    bindir = _venv(tmp_path / "venv")
    subprocess.run(
        [str(bindir / "pip"), "install", "-q", "--no-deps", "--force-reinstall", "-e", str(ROOT)],
        check=True,
        timeout=600,
        capture_output=True,
        env=_clean_env(),
    )
    empty = tmp_path / "empty"
    empty.mkdir()
    assert _where_data(bindir, empty) == ROOT
    res = _run(bindir, empty, "run", "paper-50kmh-12t", "--clock", "lockstep", "--json", "--no-log")
    assert res.returncode == 0, res.stderr
