"""A healthy valve anywhere in the family the watchdog accepts (lag and dead time ×0.5 to ×2) brakes a whole
manoeuvre without a fault — neither rigctl's watchdog nor the simulated valve board's own tracking diagnosis
may call it broken. The board used to judge the pressure against the raw set-point: a ×2 slow valve then
stood > 1 bar behind a 1 s ramp to 8 bar for > 0.5 s and reported FaultTracking on an ordinary brake."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rigctl.base.paths import configs_dir
from rigctl.config import load_rig_config
from rigctl.testing import run_lockstep


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_a_healthy_valve_of_the_family_brakes_to_8_bar_without_a_fault(tmp_path: Path, factor: float) -> None:
    data = yaml.safe_load((configs_dir() / "rig.yaml").read_text())
    valve = data["plant"]["valve"]
    data["sim"]["valve"]["time_constant_s"] = factor * valve["time_constant_s"]
    data["sim"]["valve"]["dead_time_s"] = factor * valve["dead_time_s"]
    data["can"]["calibration"] = str(configs_dir() / "calibration.yaml")
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data))
    manoeuvre = {
        "name": f"valve-x{factor}",
        "v0_kmh": 100,
        "axle_load_t": 22.5,
        "brake": {"pressure_bar": 8.0, "ramp_s": 1.0},
        "antiskid": {"enabled": True, "controller": "default"},
    }
    run = run_lockstep(manoeuvre, {"friction_law": "fingberg", "mu0": 0.4}, rig=load_rig_config(path))
    assert run.result == "ok", run.cause
    assert run.summary["wheel_lock_s"] == 0.0
