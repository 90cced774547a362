"""`rigctl check` and `rigctl calibrate` against the simulated plant (lockstep: deterministic, no rig)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from rigctl.can.calibration import load_calibration
from rigctl.cli.main import main
from rigctl.config import load_rig_config


def _json_out(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, dict]:
    code = main(argv)
    return code, json.loads(capsys.readouterr().out)


def test_check_reports_every_node_at_its_rate(capsys: pytest.CaptureFixture[str]) -> None:
    code, rep = _json_out(capsys, ["check", "--backend", "sim", "--clock", "lockstep", "--json"])
    assert code == 0 and rep["ok"], rep["problems"]
    names = {m["name"] for m in rep["messages"]}
    assert {"WHEEL_ENC", "ROLLER_ENC", "FORCE_BEAM", "VALVE_STATUS", "DRIVE_STATUS", "SAFETY_ESTOP"} <= names
    assert all(m["ok"] for m in rep["messages"])
    wheel = next(m for m in rep["messages"] if m["name"] == "WHEEL_ENC")
    assert wheel["measured_hz"] == pytest.approx(1000.0, rel=0.02)
    assert all(rep["values"]["heartbeats"].values())


def test_check_fails_when_a_node_is_silent(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    scen = tmp_path / "silent.yaml"
    scen.write_text(
        yaml.safe_dump(
            {
                "friction_law": "fingberg",
                "mu0": 0.4,
                "faults": [
                    {
                        "at_s": 0.0,
                        "kind": "sensor_dropout",
                        "target": "force_beam",
                        "duration_s": 10.0,
                        "time_base": "run",
                    }
                ],
            }
        )
    )
    code, rep = _json_out(
        capsys, ["check", "--backend", "sim", "--clock", "lockstep", "--scenario", str(scen), "--json"]
    )
    assert code == 1 and not rep["ok"]
    assert any("FORCE_BEAM" in p for p in rep["problems"])


def test_calibrate_valve_records_the_characteristic(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "cal.yaml"
    code, res = _json_out(
        capsys,
        [
            "calibrate",
            "valve",
            "--backend",
            "sim",
            "--clock",
            "lockstep",
            "--out",
            str(out),
            "--steps",
            "1,3,5,8",
            "--json",
        ],
    )
    assert code == 0 and res["file"] == str(out)
    pts = load_calibration(out).valve.characteristic
    assert [p.setpoint_bar for p in pts] == [1.0, 3.0, 5.0, 8.0]
    for p in pts:
        assert p.measured_bar == pytest.approx(p.setpoint_bar, abs=0.05)


def test_calibrate_force_zero_and_span(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rig = load_rig_config()
    out = tmp_path / "cal.yaml"
    code, res = _json_out(
        capsys,
        [
            "calibrate",
            "force",
            "--backend",
            "sim",
            "--clock",
            "lockstep",
            "--load-n",
            "500",
            "--out",
            str(out),
            "--json",
        ],
    )
    assert code == 0 and res["file"] == str(out)
    fb = load_calibration(out).force_beam
    # the simulated amplifier: offset_n of the sim config at the nominal 1 mN/count span
    assert fb.span_n_per_count == pytest.approx(0.001 * (1 + rig.sim.force_beam.span_error), rel=0.01)
    assert fb.offset_counts * 0.001 == pytest.approx(rig.sim.force_beam.offset_n, abs=0.5)
    assert fb.reference_load_n == 500.0
