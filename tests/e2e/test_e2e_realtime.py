"""Wall-clock runs: the plant in a thread on the in-process bus. (Two processes over vcan0, the HIL path:
tests/vcan/test_vcan_hil.py.)"""

from __future__ import annotations

from pathlib import Path

from rigctl.base.paths import configs_dir
from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
from rigctl.sim.scenario import load_scenario

MANOEUVRE = configs_dir() / "manoeuvres" / "paper-50kmh-12t.yaml"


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
