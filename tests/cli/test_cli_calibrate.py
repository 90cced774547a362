"""Calibration results go to the rig folder's file; a simulated calibration writes nothing unless told."""

from __future__ import annotations

import hashlib
import json
import subprocess
from pathlib import Path

import pytest

from rigctl.base import paths
from rigctl.can.calibration import load_calibration
from rigctl.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def _no_user_rig(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(paths.ENV_RIG, raising=False)
    monkeypatch.delenv("RIGCTL_BACKEND", raising=False)
    paths.set_rig(None)


def _git_status() -> str:
    return subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=all"], cwd=ROOT, capture_output=True, text=True
    ).stdout


def _digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.mark.parametrize(
    "what", [["force", "--load-n", "500"], ["valve", "--steps", "1,4,8", "--settle-s", "0.2"]]
)
def test_simulated_calibration_leaves_every_tracked_file_unchanged(
    what: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    before, shipped = _git_status(), _digest(paths.default_calibration())
    assert main(["calibrate", *what, "--clock", "lockstep", "--json"]) == 0
    out = capsys.readouterr()
    res = json.loads(out.out)
    assert res["file"] is None and res["backend"] == "sim"
    assert "nothing written" in out.err
    assert _digest(paths.default_calibration()) == shipped
    assert _git_status() == before  # in a clean checkout (CI): still clean
    assert list(tmp_path.iterdir()) == []


def test_write_needs_a_rig_folder_and_never_touches_the_shipped_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    shipped = _digest(paths.default_calibration())
    assert main(["calibrate", "force", "--clock", "lockstep", "--write"]) == 2
    err = capsys.readouterr().err
    assert "rigctl init" in err and "--output" in err
    assert _digest(paths.default_calibration()) == shipped


def test_write_updates_the_rig_folders_calibration_with_a_header(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    rig = tmp_path / "rig"
    assert main(["init", str(rig)]) == 0
    code = main(
        [
            "calibrate",
            "force",
            "--clock",
            "lockstep",
            "--load-n",
            "500",
            "--rig",
            str(rig),
            "--write",
            "--json",
        ]
    )
    res = json.loads(capsys.readouterr().out)
    assert code == 0 and res["file"] == str(rig / "calibration.yaml")
    text = (rig / "calibration.yaml").read_text()
    assert text.startswith("# Calibration") and "MACHINE-WRITTEN" in text
    assert load_calibration(rig / "calibration.yaml").force_beam.reference_load_n == 500.0


def test_output_writes_anywhere_on_any_backend(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "c.yaml"
    assert main(["calibrate", "force", "--clock", "lockstep", "--output", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["file"] == str(out)
    assert load_calibration(out).force_beam.date is not None


def test_the_rig_without_a_rig_folder_is_refused_before_the_bus_opens(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # on the real bus the result is the rig's: with only the shipped (read-only) calibration there is
    # nowhere to put it, which must be said before the operator hangs a load, not after
    assert main(["calibrate", "force", "--backend", "can", "--interface", "virtual", "--channel", "x"]) == 2
    err = capsys.readouterr().err
    assert "read-only" in err and "rigctl init" in err
