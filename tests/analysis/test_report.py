"""`rigctl report` and `rigctl compare`: metrics from the log equal the run's summary; plots and CSV."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from rigctl.analysis.metrics import compute_summary
from rigctl.analysis.plots import PLOT_FILES
from rigctl.analysis.report import REPORT_KEYS
from rigctl.runlog.reader import records_to_columns
from rigctl.runlog.synthetic import SyntheticRun, write_log

T0_NS = 1_700_000_000_000_000_000
Cli = Callable[[list[str]], int]


def runner_summary(spec: SyntheticRun, path: Path) -> dict[str, object]:
    """What a runner does: compute_summary on its in-memory samples (with the nominal V0), plus overruns and log."""
    cycles = list(spec.cycles())
    cols = records_to_columns([0] * len(cycles), [s for s, _ in cycles])
    return {**compute_summary(cols, spec.v0_mps), "overruns": 3, "log": str(path)}


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Path, SyntheticRun, dict[str, object]]]:
    d = tmp_path_factory.mktemp("report")
    out = []
    for name, spec in {
        "dry": SyntheticRun(v0_mps=6.0, decel_mps2=3.0),
        "slide": SyntheticRun(v0_mps=6.0, decel_mps2=1.5, lock_from_s=0.5, lock_to_s=1.5, law="periard"),
    }.items():
        path = d / f"{name}.mcap"
        summary = runner_summary(spec, path)
        write_log(path, spec, T0_NS, summary=summary, frames=False)
        out.append((path, spec, summary))
    return out


def test_report_json_equals_the_run_summary_exactly(
    logs: list, cli: Cli, capsys: pytest.CaptureFixture[str]
) -> None:
    for path, _, summary in logs:
        assert cli(["report", str(path), "--json"]) == 0
        captured = capsys.readouterr()
        report = json.loads(captured.out)  # stdout holds only the JSON
        assert list(report)[: len(REPORT_KEYS)] == list(REPORT_KEYS)
        expected = json.loads(json.dumps(summary))
        assert {k: report[k] for k in expected} == expected
        assert report["adhesion_utilisation"] is not None


def test_report_table_plots_and_csv(
    logs: list, cli: Cli, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path, spec, _ = logs[1]
    csv_path = tmp_path / "state.csv"
    assert cli(["report", str(path), "--plots", str(tmp_path / "plots"), "--csv", str(csv_path)]) == 0
    out = capsys.readouterr().out
    assert "t_stop_s" in out and "wheel_lock_s" in out
    for name in PLOT_FILES:
        png = tmp_path / "plots" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    cycles = list(spec.cycles())
    assert len(rows) == len(cycles)
    np.testing.assert_array_equal(
        [float(r["roller_speed_mps"]) for r in rows], [s["roller_speed_mps"] for s, _ in cycles]
    )
    assert rows[0]["phase"] == "coast"


def test_compare_side_by_side(
    logs: list, cli: Cli, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    paths = [str(p) for p, _, _ in logs]
    assert cli(["compare", *paths, "--json", "--plots", str(tmp_path)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert [r["log"] for r in result["runs"]] == paths
    dry, slide = result["runs"]
    assert dry["wheel_lock_s"] == 0.0 and slide["wheel_lock_s"] == pytest.approx(1.0, abs=2e-3)
    assert slide["t_stop_s"] > dry["t_stop_s"]
    assert all((tmp_path / name).is_file() for name in PLOT_FILES)
    assert cli(["compare", *paths]) == 0
    assert "dry" in capsys.readouterr().out


def test_a_nested_summary_record_is_one_table_row_per_field(
    tmp_path: Path, cli: Cli, capsys: pytest.CaptureFixture[str]
) -> None:
    """The loop's timing and the interlocks' counts read as rows (`loop.overruns`), not a dict's repr
    wrapped through one cell; the JSON keeps them nested."""
    from rigctl.analysis.report import flat_rows

    assert flat_rows({"a": 1, "loop": {"cycles": 5, "x": {"y": 2}}, "empty": {}}) == {
        "a": 1,
        "loop.cycles": 5,
        "loop.x.y": 2,
        "empty": {},
    }
    spec = SyntheticRun(v0_mps=6.0, decel_mps2=3.0)
    path = tmp_path / "nested.mcap"
    summary = {**runner_summary(spec, path), "loop": {"cycles": 1234.0, "overruns": 7.0}}
    write_log(path, spec, T0_NS, summary=summary, frames=False)
    assert cli(["report", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any("loop.cycles" in line and "1234" in line for line in lines), lines
    assert not any("{'cycles'" in line for line in lines)
    assert cli(["report", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["loop"] == {"cycles": 1234.0, "overruns": 7.0}
    assert cli(["compare", str(path), str(path)]) == 0
    assert "loop.overruns" in capsys.readouterr().out
