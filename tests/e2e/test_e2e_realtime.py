"""Wall-clock runs: the plant in a thread on the in-process bus here; two processes over vcan0 where it exists."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rigctl.base.paths import configs_dir
from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
from rigctl.sim.scenario import load_scenario

MANOEUVRE = configs_dir() / "manoeuvres" / "paper-50kmh-12t.yaml"
HAS_VCAN = Path("/sys/class/net/vcan0").exists()


def test_realtime_run_on_virtual_bus(tmp_path: Path, tolerant_rig_yaml: Path) -> None:
    rig = load_rig_config(tolerant_rig_yaml)
    m = load_manoeuvre(MANOEUVRE)
    res = run_manoeuvre(m, rig, RunOptions(clock="realtime", scenario=load_scenario(None), log_dir=tmp_path))
    s = res.summary
    assert s["result"] == "ok", s
    assert s["clock"] == "realtime"
    assert s["wheel_lock_s"] <= 0.1
    assert s["s_stop_m"] > 0 and res.log_path is not None and res.log_path.exists()
    assert s["loop"]["cycles"] > 1000


@pytest.mark.vcan
@pytest.mark.skipif(not HAS_VCAN, reason="no vcan0 interface (see drivers/setup-vcan0.sh)")
def test_two_processes_over_vcan(tmp_path: Path) -> None:
    sim = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rigctl",
            "sim",
            "--interface",
            "socketcan",
            "--channel",
            "vcan0",
            "--axle-load-t",
            "12",
            "--duration",
            "120",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        time.sleep(1.0)
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "rigctl",
                "run",
                str(MANOEUVRE),
                "--backend",
                "can",
                "--interface",
                "socketcan",
                "--channel",
                "vcan0",
                "--json",
                "--log-dir",
                str(tmp_path),
            ],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0, proc.stderr
        summary = json.loads(proc.stdout)
        assert summary["result"] == "ok" and summary["backend"] == "can"
    finally:
        sim.terminate()
        sim.wait(timeout=10)
