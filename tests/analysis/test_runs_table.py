"""`rigctl runs LOGDIR` without --json/--parquet: one table row per log, a broken file marked, not a crash."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from rigctl.runlog.synthetic import SyntheticRun, write_log

Cli = Callable[[list[str]], int]


def test_the_runs_table_rounds_its_figures_and_marks_an_unreadable_log(
    tmp_path: Path, cli: Cli, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # wide enough that no cell wraps: the error names the file's whole path (long under xdist's tmp folders)
    monkeypatch.setenv("COLUMNS", "400")
    spec = SyntheticRun(v0_mps=6.0, decel_mps2=3.0)
    summary = {"result": "ok", "manoeuvre": "m1", "controller": "default", "s_stop_m": 6.123456789}
    write_log(tmp_path / "a.mcap", spec, 1_700_000_000_000_000_000, summary=summary, frames=False)
    (tmp_path / "b.mcap").write_bytes(b"not a log")
    assert cli(["runs", str(tmp_path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    row_a = next(line for line in lines if "a.mcap" in line)
    assert "m1" in row_a and "6.123" in row_a and "6.123456789" not in row_a
    row_b = next(line for line in lines if "b.mcap" in line)
    assert "unreadable" in row_b and "not an MCAP run log" in row_b
