"""The run log of real manoeuvres on the simulated plant (the issue's acceptance tests).

A lockstep run's MCAP has every topic with schemas; every /can/frames message decodes with drivers/rig.dbc;
`rigctl report` equals the run summary; `identify` recovers the law and μ0 of the plant from a sliding run;
a SIGKILLed realtime run's file is read by `rigctl report`.
"""

from __future__ import annotations

import glob
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cantools
import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from rigctl.analysis.identify import identify_runs
from rigctl.base.paths import configs_dir, dbc_path
from rigctl.runlog.reader import read_run

pytestmark = pytest.mark.slow
MANOEUVRE = "paper-50kmh-12t.yaml"


def lockstep_run(
    log_dir: Path,
    scenario: dict[str, Any] | None = None,
    controller: str | None = None,
    truth_rate_hz: float | None = None,
) -> Any:
    from rigctl.base.yamlio import validate_data
    from rigctl.config import load_rig_config
    from rigctl.control.manoeuvre import load_manoeuvre
    from rigctl.control.runner import RunOptions, run_manoeuvre
    from rigctl.sim.scenario import Scenario

    sc = validate_data(Scenario, scenario, "test scenario") if scenario else None
    opts = RunOptions(
        clock="lockstep",
        log_dir=log_dir,
        seed=1,
        scenario=sc,
        controller=controller,
        truth_rate_hz=truth_rate_hz,
    )
    m = load_manoeuvre(configs_dir() / "manoeuvres" / MANOEUVRE)
    if controller == "none":  # a deliberate sliding run: the wheel-lock watchdog must not stop it
        m = m.model_copy(update={"wheel_lock_limit_s": 600.0})
    return run_manoeuvre(m, load_rig_config(), opts)


@pytest.fixture(scope="module")
def dry_run(tmp_path_factory: pytest.TempPathFactory) -> Any:
    return lockstep_run(tmp_path_factory.mktemp("dry"))


def test_every_topic_is_there_with_a_schema(dry_run: Any) -> None:
    path = dry_run.log_path
    checked: dict[str, int] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        topics = {ch.topic for ch in summary.channels.values()}
        assert {"/can/frames", "/rig/state", "/sim/truth", "/events"} <= topics
        assert any(t.startswith("/control/") for t in topics)
        for schema, channel, message in reader.iter_messages():
            assert (
                schema is not None and schema.encoding == "jsonschema" and channel.message_encoding == "json"
            )
            if checked.get(channel.topic, 0) < 20:
                jsonschema.validate(json.loads(message.data), json.loads(schema.data))
                checked[channel.topic] = checked.get(channel.topic, 0) + 1
        names = {rec.name for rec in reader.iter_metadata()}
    assert {"manoeuvre", "rig_config", "scenario", "calibration", "summary"} <= names
    state = read_run(path).state
    for field in (
        "t_s",
        "phase",
        "roller_speed_mps",
        "wheel_speed_mps",
        "creepage",
        "distance_m",
        "brake_force_n",
        "pressure_cmd_bar",
        "pressure_bar",
        "antiskid_active",
    ):
        assert field in state


def test_every_can_frame_decodes_with_the_dbc(dry_run: Any) -> None:
    db = cantools.database.load_file(str(dbc_path()))
    frames = read_run(dry_run.log_path).frames
    assert len(frames) > 1000
    assert set(frames.direction) == {"rx", "tx"}
    for arb_id, data in zip(frames.arbitration_id, frames.data, strict=True):
        db.decode_message(int(arb_id), data)


def test_report_equals_the_run_summary(
    dry_run: Any, cli: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli(["report", str(dry_run.log_path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    expected = json.loads(json.dumps(dry_run.summary))
    for key, value in expected.items():  # every key, nested ones included
        assert report[key] == value, key
    assert 0.0 < report["adhesion_utilisation"] <= 1.0


def test_every_summary_key_reads_back_as_json_not_a_repr(dry_run: Any) -> None:
    summary = read_run(dry_run.log_path).summary
    expected = json.loads(json.dumps(dry_run.summary))
    assert summary.keys() == expected.keys()
    for key, value in expected.items():
        assert summary[key] == value, key
    assert isinstance(summary["loop"], dict) and summary["loop"]["cycles"] == dry_run.summary["cycles"]
    assert isinstance(summary["interlocks"], dict) and set(summary["interlocks"]) >= {"clamped_high"}
    assert summary["log_error"] is None
    with open(dry_run.log_path, "rb") as f:
        raw = {m.name: m.metadata for m in make_reader(f).iter_metadata()}["summary"]
    for key in ("loop", "interlocks"):
        assert isinstance(json.loads(raw[key]), dict), raw[key]  # JSON text of an object, no Python repr


def test_disk_full_mid_run_warns_keeps_control_and_exits_4(
    dry_run: Any,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    cli: Callable[[list[str]], int],
    capsys: pytest.CaptureFixture[str],
) -> None:
    from rigctl.base.outcome import EXIT_LOG_ERROR
    from rigctl.runlog import writer

    monkeypatch.setattr(writer, "DISK_FULL_AFTER_BYTES", 400_000)  # the log fills the "disk" early in the run
    res = lockstep_run(tmp_path / "api")
    assert res.summary["result"] == "ok" and res.exit_code == EXIT_LOG_ERROR == 4
    assert "No space left on device" in res.summary["log_error"]
    assert any(e.level == "warning" and "run log: writing failed" in e.text for e in res.loop.events)
    assert res.loop.columns == dry_run.loop.columns  # control unaffected: the same run, cycle for cycle
    assert read_run(res.log_path).truncated  # what made it to disk reads back

    code = cli(
        [
            "run",
            str(configs_dir() / "manoeuvres" / MANOEUVRE),
            "--clock",
            "lockstep",
            "--seed",
            "1",
            "--json",
            "--log-dir",
            str(tmp_path / "cli"),
        ]
    )
    out = capsys.readouterr()
    assert code == EXIT_LOG_ERROR
    summary = json.loads(out.out)  # the JSON summary is still printed
    assert summary["exit_code"] == EXIT_LOG_ERROR and "No space left" in summary["log_error"]
    assert "run log" in out.err and "No space left" in out.err


def test_identify_recovers_the_plants_law_from_a_sliding_run(tmp_path: Path) -> None:
    # no anti-skid at low adhesion: the wheel locks and slides on the roller over the whole speed range
    res = lockstep_run(tmp_path, {"friction_law": "galton", "mu0": 0.1}, controller="none")
    assert res.summary["wheel_lock_s"] > 1.0
    result = identify_runs([read_run(res.log_path)])
    assert result.best == "galton"
    assert result.fits[0].mu0 == pytest.approx(0.1, rel=0.03)
    from rigctl.model.friction import make_law

    assert result.fits[0].velocity_scale_mps == pytest.approx(
        make_law("galton", 0.1).velocity_scale_mps, rel=0.05
    )


CHILD = """
import sys
from pathlib import Path
from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
run_manoeuvre(load_manoeuvre(sys.argv[1]), load_rig_config(), RunOptions(clock="realtime", log_dir=Path(sys.argv[2])))
"""


def test_sigkilled_realtime_run_is_read_by_report(
    tmp_path: Path, cli: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    manoeuvre = configs_dir() / "manoeuvres" / MANOEUVRE
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(manoeuvre), str(tmp_path)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    states = 0
    give_up = time.monotonic() + 60.0  # a guard against a hung child, not a timing assertion
    try:
        while states < 500 and time.monotonic() < give_up and child.poll() is None:
            time.sleep(0.1)
            files = glob.glob(str(tmp_path / "*.mcap"))
            if files:
                states = len(read_run(files[0]).state.get("t_s", ()))
    finally:
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    assert states >= 500
    (path,) = glob.glob(str(tmp_path / "*.mcap"))
    run = read_run(path)
    assert run.truncated and len(run.state["t_s"]) >= states
    assert cli(["report", path, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["log"] == path and report["overruns"] is None


def test_truth_at_a_lower_rate_is_every_nth_frame_of_the_full_one(dry_run: Any, tmp_path: Path) -> None:
    full = read_run(dry_run.log_path).truth
    res = lockstep_run(tmp_path, truth_rate_hz=100.0)
    sparse = read_run(res.log_path).truth
    assert res.summary == {**dry_run.summary, "log": str(res.log_path)}  # the run itself is the same
    every = 10  # 1 kHz plant frames
    assert len(sparse["t_s"]) == (len(full["t_s"]) + every - 1) // every
    for key in full:
        if key != "log_time_ns":
            np.testing.assert_array_equal(sparse[key], full[key][::every], err_msg=key)
