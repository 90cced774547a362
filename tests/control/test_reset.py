"""``rigctl reset``: a latched e-stop is cleared only on a rig at rest, by the reset request."""

from __future__ import annotations

import json
import subprocess
import sys

from rigctl.analysis.metrics import STOP_SPEED_MPS
from rigctl.config import RigConfig, load_rig_config
from rigctl.control.backend import Backend, open_backend
from rigctl.control.reset import ResetReport, reset_estop
from rigctl.drivers.hardware import RigCommand

RIG: RigConfig = load_rig_config()


def _press_estop(b: Backend) -> None:
    b.plant.safety.press()
    for _ in b.hold(RigCommand(), 0.05, 1e-3):
        pass
    b.plant.safety.release()
    for _ in b.hold(RigCommand(), 0.05, 1e-3):
        pass
    assert b.plant.estop, "the chain latches and stays latched after the button is released"


def _reset(b: Backend) -> ResetReport:
    return reset_estop(b, rest_speed_mps=STOP_SPEED_MPS, period_s=1e-3)


def test_a_latched_e_stop_on_a_rig_at_rest_is_cleared() -> None:
    with open_backend(RIG, kind="sim", clock="lockstep") as b:
        _press_estop(b)
        rep = _reset(b)
        assert rep.was_latched and rep.at_rest and rep.cleared, rep
        assert not b.plant.estop


def test_reset_is_not_requested_while_the_roller_turns() -> None:
    with open_backend(RIG, kind="sim", clock="lockstep") as b:
        b.plant.stepper.reset(5.0, b.plant.truth.t_s)  # the roller turns at 5 m/s
        _press_estop(b)
        rep = _reset(b)
        assert not rep.cleared and not rep.at_rest and "not confirmed at rest" in rep.problem, rep
        assert b.plant.estop


def test_cli_reset_on_the_simulated_plant() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "rigctl", "reset", "--backend", "sim", "--json"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["cleared"]
