"""What rigctl's heartbeat says in the safe state: SAFE with the cause's error bit, and no e-stop request
(the fail-safe brake must stay available: an e-stop would vent the caliper)."""

from __future__ import annotations

from collections.abc import Callable

from rigctl.control.runner import RunResult
from rigctl.drivers.safety import ControllerError, ControllerState


def test_safe_state_heartbeat_bits(run_lockstep_frames: Callable[..., tuple[RunResult, list]]) -> None:
    res, frames = run_lockstep_frames("fault-sensor-dropout-wheel")
    assert res.summary["result"] == "fault"
    hb = [d for d in frames if d["State"] == int(ControllerState.SAFE)]
    assert hb, "no SAFE heartbeat sent"
    assert all(d["EstopRequest"] == 0 for d in hb)
    assert all(d["Errors"] & int(ControllerError.INPUT_STALE) for d in hb)
