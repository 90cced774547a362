"""Fixtures for control tests that need a whole lockstep run with its transmitted frames."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import can
import pytest

from rigctl.base.paths import sim_dir
from rigctl.can.dbc import load_dbc
from rigctl.config import load_rig_config
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.runner import RunOptions, RunResult, run_manoeuvre
from rigctl.sim.scenario import load_scenario


@pytest.fixture
def run_lockstep_frames(
    monkeypatch: pytest.MonkeyPatch,
) -> Callable[..., tuple[RunResult, list[dict[str, Any]]]]:
    """Run a short manoeuvre and return the decoded RIGCTL_HEARTBEAT frames rigctl sent."""

    def _run(scenario: str) -> tuple[RunResult, list[dict[str, Any]]]:
        db = load_dbc()
        hb = db.get_message_by_name("RIGCTL_HEARTBEAT")
        sent: list[dict[str, Any]] = []
        from rigctl.drivers import hardware

        orig = hardware.RigHardware._send

        def spy(self: hardware.RigHardware, msg: can.Message) -> bool:
            if msg.arbitration_id == hb.frame_id:
                sent.append(dict(hb.decode(msg.data, decode_choices=False)))
            return orig(self, msg)

        monkeypatch.setattr(hardware.RigHardware, "_send", spy)
        m = Manoeuvre.model_validate(
            {"name": "t", "v0_kmh": 50, "axle_load_t": 12, "spinup": {"settle_s": 0.2, "coast_s": 0.05}}
        )
        path = sim_dir() / "scenarios" / f"{scenario}.yaml"
        res = run_manoeuvre(m, load_rig_config(), RunOptions(clock="lockstep", scenario=load_scenario(path)))
        return res, sent

    return _run
