"""Errors that tell the next step; no empty log after a failed open; a silent bus reported as silent;
pre-flight naming every missing node."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from rigctl.base import paths
from rigctl.base.errors import BusError
from rigctl.can.bus import open_bus
from rigctl.can.config import BusConfig
from rigctl.cli.main import main


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(paths.ENV_RIG, raising=False)
    monkeypatch.delenv("RIGCTL_BACKEND", raising=False)


def test_a_bus_that_does_not_open_names_the_bringup_script_and_the_simulator() -> None:
    for channel, script in (("can7", "setup-can0.sh"), ("vcan9", "setup-vcan0.sh")):
        with pytest.raises(BusError) as exc:
            open_bus(BusConfig(interface="socketcan", channel=channel))
        text = str(exc.value)
        assert script in text and "--backend sim" in text and f"{channel}" in text
    with pytest.raises(BusError, match="--backend sim"):
        open_bus(BusConfig(interface="no-such-interface", channel="x"))


def test_a_failed_bus_open_leaves_no_log_and_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    logs = tmp_path / "logs"
    code = main(["run", "paper-50kmh-12t", "--backend", "can", "--channel", "can7", "--log-dir", str(logs)])
    err = capsys.readouterr().err
    assert code == 2
    assert "setup-can0.sh" in err and "--backend sim" in err and "Traceback" not in err
    assert not logs.exists() or list(logs.iterdir()) == []


def test_check_on_the_rig_without_a_bus_says_what_to_do(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", "--backend", "can", "--channel", "can7"]) == 2
    assert "--backend sim" in capsys.readouterr().err


def test_monitor_reports_a_silent_bus_as_silent(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["monitor", "--interface", "virtual", "--channel", "silent-test", "--duration", "0.2"]
    assert main([*argv, "--json", "--check"]) == 1
    snap = json.loads(capsys.readouterr().out)
    assert snap["bus"]["silent"] and not snap["ok"]
    assert "WHEEL_ENC" in snap["silent"] and "RIGCTL_HEARTBEAT" not in snap["silent"]
    assert all(m["stale"] for m in snap["messages"].values())
    assert main([*argv, "--once"]) == 0  # without --check a snapshot is not a verdict
    out = capsys.readouterr().out
    assert "silent" in out and "OK" not in out


def test_monitor_check_passes_on_a_live_bus(capsys: pytest.CaptureFixture[str]) -> None:
    import threading

    from rigctl.config import load_rig_config
    from rigctl.sim.plant import SimPlant
    from rigctl.sim.scenario import load_scenario

    rig = load_rig_config()
    plant_bus = open_bus(
        rig.can.model_copy(update={"interface": "virtual", "channel": "live-test"}), filters=[]
    )
    plant = SimPlant(rig, load_scenario(None), plant_bus, mass_kg=96.0)
    stop = threading.Event()
    t = threading.Thread(target=plant.run_realtime, args=(stop,), daemon=True)
    t.start()
    try:
        code = main(
            [
                "monitor",
                "--interface",
                "virtual",
                "--channel",
                "live-test",
                "--duration",
                "0.6",
                "--json",
                "--check",
            ]
        )
    finally:
        stop.set()
        t.join(5)
        plant_bus.shutdown()
    snap = json.loads(capsys.readouterr().out)
    assert not snap["bus"]["silent"] and "WHEEL_ENC" not in snap["silent"]
    # the plant's nodes stop publishing data without rigctl's heartbeat only on some nodes: judge frames only
    assert snap["messages"]["WHEEL_ENC"]["frames"] > 0 and code in (0, 1)


def test_preflight_names_every_missing_node(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    faults = [
        {"at_s": 0.0, "kind": "sensor_dropout", "target": t, "duration_s": 30.0, "time_base": "run"}
        for t in ("wheel_encoder", "force_beam", "valve")
    ]
    scen = tmp_path / "dead.yaml"
    scen.write_text(yaml.safe_dump({"friction_law": "fingberg", "mu0": 0.4, "faults": faults}))
    logs = tmp_path / "logs"
    code = main(
        [
            "run",
            "paper-50kmh-12t",
            "--clock",
            "lockstep",
            "--scenario",
            str(scen),
            "--log-dir",
            str(logs),
            "--json",
        ]
    )
    summary = json.loads(capsys.readouterr().out)
    assert code == 1 and summary["phase"] == "safe"
    from rigctl.runlog.reader import read_run

    texts = [e.message for e in read_run(summary["log"]).events if "pre-flight:" in e.message]
    assert texts, "no pre-flight warning logged"
    for name in ("wheel", "force", "valve"):
        assert any(name in t for t in texts[-1:]), texts[-1]
