"""Wall-clock runs: the plant in a thread on the in-process bus. (Two processes over vcan0, the HIL path:
tests/vcan/test_vcan_hil.py.)

A loaded machine can stop this process for longer than the run's wall-clock tolerances (a 1 s stale floor:
"wheel_encoder stale" after a >1 s host stall was seen); the run then trips, as it must. Such a run is run
again when, and only when, the stall is measured (``vcan_helpers.unless_stalled``: the test process's own
sleeps woke late, or rigctl's loop measured a cycle that long); a run that goes wrong without a stall fails
at once. The safety logic is not loosened for it."""

from __future__ import annotations

from pathlib import Path

from vcan_helpers import held_up, unless_stalled

from rigctl.base.paths import configs_dir
from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import load_manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre
from rigctl.sim.scenario import load_scenario

MANOEUVRE = configs_dir() / "manoeuvres" / "paper-50kmh-12t.yaml"


def test_realtime_run_on_virtual_bus(tmp_path: Path, tolerant_rig_yaml: Path) -> None:
    rig = load_rig_config(tolerant_rig_yaml)
    m = load_manoeuvre(MANOEUVRE)
    res = unless_stalled(
        lambda k: run_manoeuvre(
            m, rig, RunOptions(clock="realtime", scenario=load_scenario(None), log_dir=tmp_path / f"try{k}")
        ),
        lambda r: r.summary["result"] == "ok",
        "realtime run",
        explained=lambda r, watch: held_up(r.summary, watch),
    )
    s = res.summary
    assert s["result"] == "ok", s
    assert s["clock"] == "realtime"
    assert s["wheel_lock_s"] <= 0.1
    assert s["s_stop_m"] > 0 and res.log_path is not None and res.log_path.exists()
    assert s["loop"]["cycles"] > 1000
