"""Shared set-up of the whole-manoeuvre tests: lockstep runs on the simulated plant, in-process."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from rigctl.base.paths import default_rig_config, sim_dir
from rigctl.config import RigConfig, load_rig_config
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.runner import RunOptions, RunResult, run_manoeuvre
from rigctl.sim.scenario import load_scenario

SCENARIOS = sim_dir() / "scenarios"


@pytest.fixture(scope="session")
def rig() -> RigConfig:
    return load_rig_config()


def make_manoeuvre(**kw: Any) -> Manoeuvre:
    base: dict[str, Any] = {
        "name": "test",
        "v0_kmh": 50,
        "axle_load_t": 12,
        "spinup": {"settle_s": 0.2, "coast_s": 0.05},
    }
    base.update(kw)
    return Manoeuvre.model_validate(base)


@pytest.fixture
def manoeuvre() -> Callable[..., Manoeuvre]:
    """A short manoeuvre (50 km/h, 12 t) with the given fields changed."""
    return make_manoeuvre


@pytest.fixture
def tolerant_rig_yaml(tmp_path: Path) -> Path:
    """The shipped rig config with wall-clock tolerances widened for shared, loaded CI machines: realtime
    tests check the mechanism (signals, threads, the bus), not this machine's scheduling latency."""
    data = yaml.safe_load(default_rig_config().read_text())
    data.setdefault("loop", {})["overrun_trip_s"] = 1.0
    data.setdefault("safety", {})["stale_floor_realtime_s"] = 1.0
    data.setdefault("sim", {}).setdefault("timing", {})["heartbeat_timeout_s"] = 2.0
    out = tmp_path / "rig-tolerant.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


@pytest.fixture
def run_lockstep(rig: RigConfig) -> Callable[..., RunResult]:
    def _run(
        m: Manoeuvre, scenario: str | Path = "dry", *, log_dir: Path | None = None, **opts: Any
    ) -> RunResult:
        path = Path(scenario) if Path(scenario).suffix else SCENARIOS / f"{scenario}.yaml"
        return run_manoeuvre(
            m,
            opts.pop("rig", rig),
            RunOptions(
                clock="lockstep", scenario=load_scenario(path), scenario_path=path, log_dir=log_dir, **opts
            ),
        )

    return _run
