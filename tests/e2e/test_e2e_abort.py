"""Operator abort (Ctrl-C, SIGTERM) and invalid input, through the CLI as an operator uses it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from vcan_helpers import held_up, unless_stalled

from rigctl.base.outcome import EXIT_ABORTED, EXIT_INVALID_INPUT
from rigctl.base.paths import configs_dir
from rigctl.control.loop import ControlLoop
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.runner import RunResult
from rigctl.runlog.reader import read_run

MANOEUVRE = configs_dir() / "manoeuvres" / "paper-50kmh-12t.yaml"


def test_abort_request_goes_to_safe_state_next_cycle(
    run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre]
) -> None:
    requested: list[int] = []

    def on_cycle(loop: ControlLoop) -> None:
        if loop.seq.phase.value == "brake" and not requested:
            requested.append(loop.cycle_index)
            loop.request_abort("operator abort (test)")

    res = run_lockstep(manoeuvre(), "dry", on_cycle=on_cycle)
    assert res.summary["result"] == "aborted" and res.exit_code == EXIT_ABORTED
    assert res.summary["cause"] == "operator abort (test)"
    assert res.loop.trip_cycle == requested[0]  # cycle_index after a cycle is the next cycle's index


def _rigctl(*args: str) -> list[str]:
    return [sys.executable, "-m", "rigctl", *args]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_aborts_a_realtime_run(tmp_path: Path, tolerant_rig_yaml: Path, sig: signal.Signals) -> None:
    def attempt(k: int) -> tuple[int, dict[str, Any], str]:
        log_dir = tmp_path / f"try{k}"
        log_dir.mkdir()
        proc = subprocess.Popen(
            _rigctl(
                "run",
                str(MANOEUVRE),
                "--clock",
                "realtime",
                "--json",
                "--log-dir",
                str(log_dir),
                "--rig",
                str(tolerant_rig_yaml),
            ),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        # the handshake: signal once the loop is under way, i.e. its first /rig/state rows are in the log
        # (the writer flushes every flush_s); earlier the signal would find no loop to stop. (The limit is a
        # guard.)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            logs = list(log_dir.glob("*.mcap"))
            if logs and len(read_run(logs[0]).state.get("t_s", ())) > 0:
                break
            time.sleep(0.05)
        os.kill(proc.pid, sig)
        out, err = proc.communicate(timeout=60)
        return proc.returncode, json.loads(out), err

    # a host stall longer than the run's wall-clock tolerances trips it before the signal, as it must; such
    # a run is run again when (and only when) the stall is measured (vcan_helpers.unless_stalled)
    code, summary, err = unless_stalled(
        attempt,
        lambda r: r[0] == EXIT_ABORTED,
        f"realtime run aborted by {sig.name}",
        explained=lambda r, watch: held_up(r[1], watch),
    )
    assert code == EXIT_ABORTED, (summary, err)
    assert summary["result"] == "aborted"
    assert summary["cause"] == f"operator abort ({sig.name})"
    assert summary["log"] and Path(summary["log"]).exists()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("v0_kmh: 100\naxle_load_t: 40\n", "axle_load_t"),
        ("v0_kmh: 100\naxle_load_t: 12\nbrake: {pressure_bar: 12}\n", "brake.pressure_bar"),
        ("v0_kmh: 100\naxle_load_t: 12\nantiskid: {enabled: true, controller: nosuch}\n", "nosuch"),
    ],
)
def test_invalid_manoeuvre_file_is_exit_2_naming_the_field(tmp_path: Path, text: str, field: str) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    proc = subprocess.run(
        _rigctl("run", str(bad), "--clock", "lockstep", "--json"), capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == EXIT_INVALID_INPUT
    assert proc.stdout == ""
    assert field in proc.stderr


def test_lockstep_cli_json_is_the_only_stdout(tmp_path: Path) -> None:
    proc = subprocess.run(
        _rigctl("run", str(MANOEUVRE), "--clock", "lockstep", "--json", "--log-dir", str(tmp_path)),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    for key in ("t_stop_s", "s_stop_m", "mean_decel_mps2", "max_creepage", "wheel_lock_s", "overruns", "log"):
        assert key in summary
    assert summary["wheel_lock_s"] <= 0.1
    assert Path(summary["log"]).parent == tmp_path


def test_a_failing_controller_trips_the_safe_state(
    run_lockstep: Callable[..., RunResult],
    manoeuvre: Callable[..., Manoeuvre],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from rigctl.antiskid import adhesion

    calls = {"n": 0}
    orig = adhesion.AdhesionSeeker.update

    def broken(self: adhesion.AdhesionSeeker, state: object, demand_bar: float) -> object:
        calls["n"] += 1
        if calls["n"] > 100:
            raise ZeroDivisionError("bug")
        return orig(self, state, demand_bar)  # type: ignore[arg-type]

    monkeypatch.setattr(adhesion.AdhesionSeeker, "update", broken)
    res = run_lockstep(manoeuvre(antiskid={"enabled": True, "controller": "adhesion"}), "dry")
    assert res.summary["result"] == "fault" and res.exit_code == 1
    assert "anti-skid controller" in res.summary["cause"] and "ZeroDivisionError" in res.summary["cause"]
