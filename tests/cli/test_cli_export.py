"""``rigctl export RUN.mcap --format log|asc|blf|mf4``: python-can's writers, read back by python-can and by
``cantools decode``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can
import pytest

from rigctl.base import paths
from rigctl.base.errors import RigctlError
from rigctl.can.export import export_frames
from rigctl.cli.main import main
from rigctl.runlog.reader import read_run


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("export")
    code = main(
        [
            "run",
            "paper-50kmh-12t",
            "--clock",
            "lockstep",
            "--log-dir",
            str(d),
            "--json",
            "--rig",
            str(paths.default_rig_config()),
        ]
    )
    assert code == 0
    return next(d.glob("*.mcap"))


@pytest.mark.parametrize("fmt", ["log", "asc", "blf", "mf4"])
def test_export_reads_back_with_python_can(
    fmt: str, run_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    if fmt == "mf4":
        pytest.importorskip("asammdf")
    out = tmp_path / f"run.{fmt}"
    assert main(["export", str(run_log), "--format", fmt, "-o", str(out)]) == 0
    frames = read_run(run_log).frames
    back = list(can.LogReader(out))
    assert len(back) == len(frames) > 1000
    for i in (0, len(back) // 2, len(back) - 1):
        assert back[i].arbitration_id == int(frames.arbitration_id[i])
        assert bytes(back[i].data) == frames.data[i]
        assert back[i].timestamp == pytest.approx(float(frames.bus_timestamp_s[i]), abs=1e-5)
    assert {m.is_rx for m in back[:200]} == {True, False}  # both directions kept


def test_export_log_decodes_with_cantools(run_log: Path, tmp_path: Path) -> None:
    out = tmp_path / "run.log"
    assert main(["export", str(run_log), "-o", str(out)]) == 0
    res = subprocess.run(
        [sys.executable, "-m", "cantools", "decode", "--single-line", str(paths.dbc_path())],
        input=out.read_text(),
        capture_output=True,
        text=True,
        check=True,
    )
    names = {line.split(" :: ")[1].split("(")[0] for line in res.stdout.splitlines() if " :: " in line}
    assert {"WHEEL_ENC", "ROLLER_ENC", "VALVE_CMD", "RIGCTL_HEARTBEAT"} <= names


def test_export_default_output_is_beside_the_log(run_log: Path) -> None:
    assert main(["export", str(run_log), "--format", "asc"]) == 0
    assert run_log.with_suffix(".asc").is_file()


def test_export_rejects_a_suffix_that_is_not_the_format(tmp_path: Path) -> None:
    with pytest.raises(RigctlError, match=r"\.blf"):
        export_frames([], tmp_path / "x.log", "blf")
    with pytest.raises(RigctlError, match="expected one of"):
        export_frames([], tmp_path / "x.trc", "trc")


def test_export_of_a_missing_log_is_an_input_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["export", str(tmp_path / "none.mcap")]) == 2
    assert "no such run log" in capsys.readouterr().err
