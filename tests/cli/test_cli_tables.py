"""Tables printed to a pipe or a file keep their rows whole (rich would squeeze them to 80 columns)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from rigctl.base.console import PIPED_WIDTH, table_console
from rigctl.cli.console import print_summary


def test_a_piped_summary_keeps_long_values_whole(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("COLUMNS", raising=False)
    cause = "valve not tracking: 4.20 bar measured against 0.00 bar commanded for 20 ms (limit 0.5 bar beyond the healthy valve)"
    print_summary({"manoeuvre": "paper-150kmh-12t", "result": "fault", "cause": cause})
    out = capsys.readouterr().out
    assert cause in out, out


def test_the_piped_width_and_columns_override(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("COLUMNS", raising=False)
    assert table_console().width == PIPED_WIDTH  # pytest's stdout is not a terminal
    monkeypatch.setenv("COLUMNS", "100")
    assert table_console().width == 100


def test_a_piped_bench_table_names_its_controllers_whole() -> None:
    """The anti-skid bench's summary through a real pipe: every controller and group name whole."""
    code = (
        "from rigctl.campaign.benchplot import print_tables\n"
        "print_tables([], {'adhesion-wheelref': {'cells': 1, 'max_ratio': 1.0, 'mean_ratio': 1.0, 'max_wheel_lock_s': 0.0,"
        " 'max_release_s': 0.0, 'mean_utilisation_pct': 90.0, 'cells_passed': 1, 'pass': True, 'max_v0_error': 0.0,"
        " 'free_air_l': 0.1}}, 'stack')\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    ).stdout
    assert "adhesion-wheelref" in out, out


def test_the_run_summary_shows_the_speed_reached_and_the_normalised_distance(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Issue 12's two figures an operator checks beside s_stop: V0 actually reached and s·(V0/V0_actual)²;
    left out (not "None") for a run that never braked."""
    monkeypatch.delenv("COLUMNS", raising=False)
    print_summary({"result": "ok", "s_stop_m": 29.75, "v0_actual_kmh": 100.03, "s_stop_norm_m": 29.73})
    out = capsys.readouterr().out
    assert "v0_actual_kmh" in out and "100" in out and "s_stop_norm_m" in out and "29.73" in out
    print_summary({"result": "fault", "cause": "e-stop", "v0_actual_kmh": None, "s_stop_norm_m": None})
    out = capsys.readouterr().out
    assert "v0_actual_kmh" not in out and "s_stop_norm_m" not in out
