"""A programme of one's own: ``rigctl bench antiskid --programme FILE|DIR`` and ``rigctl.testing.bench_cells(
cell_set="programme", programme=...)`` bench cells written in the shipped programme's schema, and a broken
or missing file is exit 2 naming the file (and the field), never a traceback or a bench of nothing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rigctl.cli.main import main
from rigctl.testing import bench_cells

OWN = """\
description: a patch programme of the user's own
cells:
  - name: own patches 0.06x1.5m/6m 80km/h 14t
    kind: repeated_patches
    v0_kmh: 80
    axle_load_t: 14
    scenario: {mu0: 0.3}
    profiles: [{kind: repeat, from_m: 3.0, to_m: 30.0, mu0: 0.06, length_m: 1.5, period_m: 6.0}]
  - name: own very low 0.045 60km/h 13t
    kind: very_low
    quick: true
    v0_kmh: 60
    axle_load_t: 13
    scenario: {mu0: 0.045}
"""

ARGS = [
    "bench",
    "antiskid",
    "--plant",
    "model",
    "--jobs",
    "1",
    "--json",
    "--out",
    "-",
    "--controllers",
    "default",
]


def _own(tmp_path: Path) -> Path:
    path = tmp_path / "own.yaml"
    path.write_text(OWN)
    return path


def test_the_bench_runs_a_programme_file_of_ones_own(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _own(tmp_path)
    rc = main([*ARGS, "--programme", str(path), "--results", str(tmp_path / "r.jsonl")])
    data = json.loads(capsys.readouterr().out)
    names = [r["cell"] for r in data["results"]]
    assert names == ["own patches 0.06x1.5m/6m 80km/h 14t", "own very low 0.045 60km/h 13t"]  # no matrix cell
    for r in data["results"]:
        assert r["stopped"] and 1.0 <= r["ratio"] < 2.0 and r["ideal_s_m"] > 0
    assert rc in (0, 1)  # the verdict is the controller's, not asserted here


def test_a_folder_and_quick_take_its_quick_cells(tmp_path: Path) -> None:
    _own(tmp_path)
    cells = bench_cells(True, cell_set="programme", programme=tmp_path)
    assert [c.name for c in cells] == ["own very low 0.045 60km/h 13t"]
    every = bench_cells(cell_set="programme", programme=tmp_path / "own.yaml", select="own patches*")
    assert len(every) == 1 and every[0].adhesion  # the generated patches became adhesion changes
    assert len(bench_cells(cell_set="all")) > len(bench_cells())  # the shipped programme beside the matrix


def test_a_broken_programme_file_is_exit_two_naming_file_and_field(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text(OWN.replace("v0_kmh: 80", "v0_kmh: fast"))
    assert main([*ARGS, "--programme", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "v0_kmh" in err and "Traceback" not in err


@pytest.mark.parametrize("what", ["missing.yaml", "empty-folder"])
def test_a_missing_or_empty_programme_is_exit_two(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], what: str
) -> None:
    path = tmp_path / what
    if what == "empty-folder":
        path.mkdir()
    assert main([*ARGS, "--programme", str(path)]) == 2
    assert str(path) in capsys.readouterr().err
