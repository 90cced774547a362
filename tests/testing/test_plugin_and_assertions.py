"""``rigctl.testing``: failure messages that name the cell, the ratio, the lock time and a plot; the plugin's
registration; run outcomes that match ``rigctl run --json``."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from rigctl.campaign.bench import BenchCell
from rigctl.cli.main import main
from rigctl.testing import (
    RigctlAssertionError,
    assert_cell_passes,
    assert_run_ok,
    assert_stops_within,
    bench_cells,
    parametrize_cells,
    run_cell,
    run_lockstep,
)

REPO = Path(__file__).resolve().parents[2]
WET_CELL = BenchCell("mu0.14 50km/h 12t", 50.0, 12.0, 0.14)


def test_failing_cell_message_names_cell_ratio_lock_and_plot(tmp_path: Path) -> None:
    outcome = run_cell(WET_CELL, "none", plant="model")  # no anti-skid at μ0 0.14: the wheel locks
    with pytest.raises(RigctlAssertionError) as info:
        assert_cell_passes(outcome, plot_dir=tmp_path)
    msg = str(info.value)
    r = outcome.result
    assert msg.startswith("bench cell 'mu0.14 50km/h 12t' × controller 'none' misses the acceptance:")
    assert f"ratio {r.ratio:.3f} > 1.100" in msg
    assert f"wheel lock {r.wheel_lock_s:.3f} s > 0.100 s" in msg
    assert info.value.plot is not None and f"plot: {info.value.plot}" in msg
    assert info.value.plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_passing_cell_and_custom_limits() -> None:
    outcome = run_cell(WET_CELL, "default", plant="model")
    assert_cell_passes(outcome)  # the default controller passes this cell
    with pytest.raises(RigctlAssertionError, match=r"ratio [0-9.]+ > 0\.500"):
        assert_cell_passes(outcome, ratio_limit=0.5)


def test_run_outcome_agrees_with_rigctl_run_json(capsys: pytest.CaptureFixture[str]) -> None:
    m = REPO / "configs" / "manoeuvres" / "paper-50kmh-12t.yaml"
    out = run_lockstep(m, seed=3)
    assert main(["run", str(m), "--clock", "lockstep", "--json", "--no-log", "--seed", "3"]) == 0
    cli = json.loads(capsys.readouterr().out)
    for k in ("s_stop_m", "t_stop_s", "wheel_lock_s", "max_creepage", "cycles", "controller"):
        assert out.summary[k] == cli[k], k
    assert out.columns["t_s"].dtype.kind == "f" and len(out.columns["t_s"]) == out.summary["cycles"]
    assert set(out.brake_columns()["phase"]) == {"brake"}
    assert_run_ok(out)


def test_run_failures_carry_the_cause_and_log(tmp_path: Path) -> None:
    m = {"v0_kmh": 50, "axle_load_t": 12, "name": "tiny", "antiskid": {"enabled": False}}
    out = run_lockstep(m, {"mu0": 0.14}, log_dir=tmp_path)
    with pytest.raises(RigctlAssertionError) as info:
        assert_stops_within(out, 1.0, plot_dir=tmp_path)
    msg = str(info.value)
    assert "tiny × controller 'none': stop distance" in msg and "> 1.00 m" in msg
    assert f"log: {out.log_path}" in msg and "plot: " in msg
    assert out.log().state["roller_speed_mps"].shape == out.columns["roller_speed_mps"].shape


def test_controller_override_and_bad_input() -> None:
    from rigctl.base.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown anti-skid controller 'nope'"):
        run_lockstep({"v0_kmh": 50, "axle_load_t": 12}, controller="nope")
    with pytest.raises(ConfigError, match=r"manoeuvre: v0_kmh: Input should be greater than or equal to 5"):
        run_lockstep({"v0_kmh": -1, "axle_load_t": 12})


def test_cell_selection_and_parametrisation() -> None:
    assert [c.name for c in bench_cells(select="drop*")] == ["drop 100km/h 16t", "drop 200km/h 16t"]
    mark = parametrize_cells(quick=True, select="patch*", controllers=["a", "b"])
    assert mark.kwargs["ids"] == ["patch-100km/h-16t[a]", "patch-100km/h-16t[b]"]
    with pytest.raises(ValueError, match="no bench cell matches"):
        parametrize_cells(select="nothing*")


def test_plugin_is_registered_and_loaded(pytestconfig: pytest.Config) -> None:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    ep = project["entry-points"]["pytest11"]
    assert ep == {"rigctl.testing.plugin": "rigctl.testing.plugin"}
    assert pytestconfig.pluginmanager.has_plugin("rigctl.testing.plugin")


def test_docs_example_is_this_suites_test_file() -> None:
    """docs/testing.md shows the complete example file, verbatim: the documentation cannot drift."""
    doc = (REPO / "docs" / "testing.md").read_text()
    example = (REPO / "tests" / "testing" / "test_example_ci.py").read_text().rstrip("\n")
    assert f"```python\n{example}\n```" in doc
