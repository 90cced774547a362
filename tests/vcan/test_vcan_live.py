"""Faults on the real stack while a run is under way: ``rigctl sim`` and ``rigctl run --backend can`` as two
processes (as an operator runs them), the fault made from outside as a rig engineer would — ``ip link set
down``, ``cangen`` (can-utils' repeating ``cansend``) — and the run must end in the safe state with the right cause.

No timing: the fault is made once rigctl's own heartbeat on the bus says it is in spin-up, and the test
then waits for the heartbeat to say SAFE (or the run to end). The waits have guards against a hung process,
nothing else.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from vcan_helpers import (
    DB,
    GUARD_S,
    HEARTBEAT_ID,
    VCAN0,
    ip,
    need_can_utils,
    needs_vcan,
    open_socketcan,
    run_process,
    scratch_iface,
    short_manoeuvre_yaml,
    sim_process,
    trip_kind,
    wait_for_rigctl_state,
    wallclock_rig_yaml,
)

from rigctl.drivers.safety import ControllerState
from rigctl.runlog.reader import read_run

pytestmark = needs_vcan

SPINUP = int(ControllerState.SPINUP)
SAFE = int(ControllerState.SAFE)


@contextlib.contextmanager
def live_run(tmp_path: Path, channel: str = VCAN0) -> Iterator[tuple[subprocess.Popen[str], Any]]:
    """The plant and a run of the short manoeuvre on ``channel``; yields (run process, a socket that
    receives rigctl's heartbeat)."""
    rig = wallclock_rig_yaml(tmp_path / "rig.yaml")
    manoeuvre = short_manoeuvre_yaml(tmp_path / "vcan-short.yaml")
    with sim_process(rig, channel):
        watcher = open_socketcan(channel, {HEARTBEAT_ID})
        run = run_process(rig, manoeuvre, tmp_path, channel)
        try:
            yield run, watcher
        finally:
            if run.poll() is None:
                run.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                run.wait(timeout=GUARD_S)
            watcher.shutdown()


def finish(run: subprocess.Popen[str]) -> tuple[int, dict[str, Any], str]:
    out, err = run.communicate(timeout=GUARD_S * 2)
    assert out.strip(), f"rigctl run printed no summary (status {run.returncode}): {err}"
    return run.returncode, json.loads(out), err


@contextlib.contextmanager
def injecting(channel: str, name: str, gap_ms: int = 20, **values: float) -> Iterator[None]:
    """Message ``name`` with ``values`` (counter 0) sent by can-utils' ``cangen`` every ``gap_ms`` until the
    block ends: a fault that stays, as a held e-stop button or a rogue node does. (One C process: a Python
    loop of ``cansend`` calls costs the guest's one CPU enough to starve the plant process.)"""
    m = DB.get_message_by_name(name)
    data = m.encode({s.name: 0 for s in m.signals} | values, strict=False).hex().upper()
    gen = subprocess.Popen(
        ["cangen", channel, "-I", f"{m.frame_id:03X}", "-L", str(m.length), "-D", data, "-g", str(gap_ms)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        yield
    finally:
        gen.terminate()
        gen.wait(timeout=30)


def _assert_safe_end(rc: int, s: dict[str, Any], err: str) -> None:
    assert rc == 1, (rc, s.get("cause"), err)
    assert s["result"] == "fault" and s["phase"] == "safe" and s["trip_t_s"] is not None
    run = read_run(s["log"])
    assert not run.truncated and run.summary["cause"] == s["cause"]
    assert any(e.message == f"safe state: {s['cause']}" for e in run.events)


def test_interface_down_mid_run_ends_in_the_safe_state_with_a_clear_cause(tmp_path: Path) -> None:
    with scratch_iface() as iface, live_run(tmp_path, iface) as (run, watcher):
        wait_for_rigctl_state(watcher, {SPINUP}, run)
        ip("link", "set", iface, "down")
        rc, s, err = finish(run)
    _assert_safe_end(rc, s, err)
    assert s["cause"].startswith("bus fault: bus gone (") and "Network is down" in s["cause"]


def test_estop_frames_injected_with_cansend_trip_the_running_loop(tmp_path: Path) -> None:
    need_can_utils()
    with live_run(tmp_path) as (run, watcher):
        wait_for_rigctl_state(watcher, {SPINUP}, run)
        with injecting(VCAN0, "SAFETY_ESTOP", EstopActive=1, SrcButton=1):
            wait_for_rigctl_state(watcher, {SAFE}, run)
        rc, s, err = finish(run)
    _assert_safe_end(rc, s, err)
    assert s["cause"] == "e-stop (button)" or trip_kind(s) == "estop", s["cause"]


@pytest.mark.xfail(
    strict=True,
    reason="masquerade detection (a frame on one of rigctl's own TX IDs from another sender is a fault; "
    "issue 11, being built on branch drivers) is not on main: with its kernel filters rigctl does not even "
    "receive 0x100",
)
def test_rogue_valve_command_injected_with_cansend_is_a_masquerade_fault(tmp_path: Path) -> None:
    need_can_utils()
    with live_run(tmp_path) as (run, watcher):
        wait_for_rigctl_state(watcher, {SPINUP}, run)
        with injecting(VCAN0, "VALVE_CMD", PressureSetpoint=8.0, Vent=0):
            wait_for_rigctl_state(watcher, {SAFE}, run)
        rc, s, err = finish(run)
    _assert_safe_end(rc, s, err)
    assert trip_kind(s) == "masquerade" or "masquerade" in s["cause"], s["cause"]


def test_malformed_counter_from_a_second_sender_is_a_fault(tmp_path: Path) -> None:
    """A second SAFETY node whose counter is stuck at 5, faster than the real one (``cangen`` every 2 ms
    against the node's cycle): every SAFETY_ESTOP frame rigctl sees then repeats or breaks the sequence."""
    need_can_utils()
    with live_run(tmp_path) as (run, watcher):
        wait_for_rigctl_state(watcher, {SPINUP}, run)
        with injecting(VCAN0, "SAFETY_ESTOP", gap_ms=2, Counter=5):
            wait_for_rigctl_state(watcher, {SAFE}, run)
        rc, s, err = finish(run)
    _assert_safe_end(rc, s, err)
    assert trip_kind(s) in ("counter", "masquerade") or "counter" in s["cause"], s["cause"]
