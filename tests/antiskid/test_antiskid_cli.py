"""``rigctl bench antiskid``: JSON only on stdout with ``--json``, and the exit code carries the verdict on
``default`` (1 when it misses the acceptance in any cell). Runs on the fast harness over two cells."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import rigctl.campaign.bench as bench
from rigctl.cli.main import main

CELLS = [
    bench.BenchCell("mu0.4 50km/h 16t", 50.0, 16.0, 0.4),
    bench.BenchCell("mu0.14 50km/h 12t", 50.0, 12.0, 0.14),
]


@pytest.fixture
def two_cells(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bench, "bench_cells", lambda which="all", quick=False, programme=None: list(CELLS))


ARGS = ["bench", "antiskid", "--plant", "model", "--jobs", "1", "--json", "--out", "-"]


@pytest.mark.usefixtures("two_cells")
def test_bench_json_only_and_exit_zero_when_default_passes(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main([*ARGS, "--controllers", "none,default"])
    out = capsys.readouterr().out
    data = json.loads(out)  # stdout is only the JSON
    assert data["plant"] == "model" and len(data["results"]) == 4
    assert data["summary"]["default"]["pass"] is True
    assert data["summary"]["none"]["pass"] is False  # `none` locks at μ0 0.14 but does not set the exit code
    assert rc == 0


@pytest.mark.usefixtures("two_cells")
def test_bench_exits_one_when_default_fails_the_acceptance(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(bench, "RATIO_LIMIT", 0.5)  # no controller can stop in half the ideal distance
    rc = main([*ARGS, "--controllers", "default"])
    data = json.loads(capsys.readouterr().out)
    assert data["summary"]["default"]["pass"] is False
    assert rc == 1


@pytest.mark.usefixtures("two_cells")
def test_quick_without_controllers_runs_the_product_and_the_service_wsp(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """``--quick`` must stay under 2 minutes on 2 cores: without ``--controllers`` it leaves out ``none`` (its
    long slides) and ``adhesion-wheelref``; an explicit list is kept."""
    main([*ARGS, "--quick"])
    data = json.loads(capsys.readouterr().out)
    assert sorted({r["controller"] for r in data["results"]}) == ["default", "wsp"]
    main([*ARGS, "--quick", "--controllers", "none"])
    data = json.loads(capsys.readouterr().out)
    assert {r["controller"] for r in data["results"]} == {"none"}


def test_bench_unknown_controller_is_invalid_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "antiskid", "--controllers", "nope"]) == 2
    assert "unknown anti-skid controller 'nope'; available:" in capsys.readouterr().err


def test_a_run_that_does_not_stop_fails_and_is_null_in_json() -> None:
    r = bench.CellResult(
        cell="c",
        controller="none",
        v0_kmh=200.0,
        axle_load_t=12.0,
        mu0=0.2,
        t_stop_s=float("nan"),
        s_stop_m=float("nan"),
        ideal_s_m=183.0,
        ratio=float("inf"),
        wheel_lock_s=60.0,
        max_creepage=1.0,
        valve_travel_bar=8.0,
        pressure_travel_bar=8.0,
        stopped=False,
    )
    assert not r.passed
    data = bench.results_json([r], "model")
    json.dumps(data, allow_nan=False)  # strict JSON: no NaN / Infinity
    assert data["results"][0]["ratio"] is None and data["results"][0]["s_stop_m"] is None
    assert data["summary"]["none"]["max_ratio"] is None and data["summary"]["none"]["pass"] is False


@pytest.mark.usefixtures("two_cells")
def test_bench_stores_its_json_and_compares_with_a_baseline(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    first = tmp_path / "old.json"
    assert main([*ARGS[:-2], "--controllers", "default", "--out", str(first)]) == 0
    capsys.readouterr()
    old = json.loads(first.read_text())
    assert {r["cell"] for r in old["results"]} == {c.name for c in CELLS}
    row = old["results"][0]
    for key in ("adhesion_utilisation_pct", "longest_release_s", "dumps", "free_air_l", "v0_actual_kmh"):
        assert row[key] is not None
    # make the baseline's first cell look much better than it was: the new run is then worse there
    old["results"][0]["ratio"] = 0.5
    first.write_text(json.dumps(old))
    rc = main([*ARGS, "--controllers", "default", "--baseline", str(first)])
    out = capsys.readouterr()
    data = json.loads(out.out)
    assert data["baseline"]["counts"]["worse"] == 1 and data["baseline"]["counts"]["same"] == 1
    assert data["baseline"]["worse_than_limit"] == [f"{CELLS[0].name} / default"]
    assert "worse" in out.err and CELLS[0].name in out.err
    assert rc == 0  # the verdict is the acceptance's, not the comparison's


def test_bench_bad_baseline_file_is_invalid_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main([*ARGS, "--baseline", str(bad)]) == 2
    assert "bad.json" in capsys.readouterr().err
