"""``rigctl model`` and ``rigctl paper``: JSON contract keys, nothing but JSON on stdout, input errors."""

from __future__ import annotations

import json

import pytest

from rigctl.cli.main import main


def test_brake_json_keys(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["model", "brake", "--v0-kmh", "100", "--axle-load-t", "12", "--torque-nm", "29", "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    data = json.loads(out)
    assert {"t_stop_s", "s_stop_m", "decel_mps2", "slid", "t_stop_paper_s", "s_stop_paper_m"} <= set(data)
    assert data["slid"] is False
    assert 5.0 < data["t_stop_paper_s"] < 5.6


def test_brake_t_stop_counts_from_brake_application_as_run_does(capsys: pytest.CaptureFixture[str]) -> None:
    """``t_stop_s`` starts at the ramp's start (``rigctl run``'s brake application), not 0.76 s before it
    (the paper's count): the two differ by 0.76 s plus the little time from 0.05 m/s (run's stop speed) to
    1 mm/s (the paper's)."""
    rc = main(["model", "brake", "--v0-kmh", "100", "--axle-load-t", "12", "--torque-nm", "29", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert rc == 0
    gap = data["t_stop_paper_s"] - data["t_stop_s"]
    assert 0.76 < gap < 0.76 + 0.1
    assert data["s_stop_paper_m"] - data["s_stop_m"] > 0.0


def test_brake_rig_scale_flags_and_sliding(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["model", "brake", "--v0-mps", "12.42", "--mass-kg", "96", "--torque-nm", "36", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert rc == 0 and data["slid"] is True


def test_optimum_json_keys(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(
        [
            "model",
            "optimum",
            "--v0-kmh",
            "100",
            "--axle-load-t",
            "12",
            "--law",
            "fingberg",
            "--mu0",
            "0.4",
            "--json",
        ]
    )
    data = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert set(data) == {"torque_nm", "creepage_pct", "creep_force_n", "force_ratio"}
    assert 30 < data["torque_nm"] < 35


def test_unknown_law_is_invalid_input(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["model", "optimum", "--v0-kmh", "100", "--law", "coulomb", "--json"])
    captured = capsys.readouterr()
    assert rc == 2
    assert captured.out == ""
    assert "fingberg" in captured.err


def test_bad_numbers_are_invalid_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "brake", "--v0-kmh", "-5", "--torque-nm", "10"]) == 2
    assert main(["model", "optimum", "--v0-kmh", "100", "--mu0", "0"]) == 2
    assert capsys.readouterr().out == ""


def test_paper_single_table_json(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["paper", "--table", "5", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert rc == 0
    (table,) = data["tables"]
    assert table["table"] == 5
    withheld = [r for r in table["rows"] if r["withheld"]]
    assert len(withheld) == 2
    assert all("paper" not in c for r in withheld for c in r["cells"])


def test_paper_human_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["paper", "--table", "1"]) == 0
    assert "Table 1" in capsys.readouterr().out


def test_help_texts_format(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (
        ["--help"],
        ["paper", "--help"],
        ["model", "brake", "--help"],
        ["model", "optimum", "--help"],
    ):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 0
    assert "optimum" in capsys.readouterr().out
