"""Faults on the real stack while a run is under way: ``rigctl sim`` and ``rigctl run --backend can`` as two
processes (as an operator runs them), the fault made from outside as a rig engineer would — ``ip link set
down``, ``cangen`` (can-utils' repeating ``cansend``) — and the run must end in the safe state with the right cause.

No timing: the fault is made once rigctl's own heartbeat on the bus says it is in spin-up, and the test
then waits for the heartbeat to say SAFE (or the run to end). The waits have guards against a hung process,
nothing else. A run that ends with another cause while the machine measurably stood still (the guest losing
the host's CPU for seconds trips a heartbeat before the fault) is run again, at most three times
(``vcan_helpers.unless_stalled``); one that does so without a stall fails at once.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from vcan_helpers import (
    DB,
    GUARD_S,
    HEARTBEAT_ID,
    VCAN0,
    held_up,
    ip,
    need_can_utils,
    needs_vcan,
    open_socketcan,
    run_process,
    scratch_iface,
    short_manoeuvre_yaml,
    sim_process,
    trip_kind,
    unless_stalled,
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


Fault = Callable[[subprocess.Popen[str], Any], None]
"""What a test does to the bus once rigctl is in spin-up: ``fault(run process, heartbeat watcher)``."""


def faulted_run(
    tmp_path: Path, fault: Fault, expected: Callable[[dict[str, Any]], bool], channel: str = VCAN0
) -> tuple[int, dict[str, Any], str]:
    """A live run of the short manoeuvre with ``fault`` made once rigctl's heartbeat says spin-up; returns
    (exit status, summary, stderr). A run whose cause is not ``expected`` and during which the machine
    measurably stood still (the guest losing the host's CPU: it then trips on a heartbeat or staleness
    before the fault) is run again, at most ``vcan_helpers.ATTEMPTS`` times (``unless_stalled``)."""

    def attempt(k: int) -> tuple[int, dict[str, Any], str]:
        d = tmp_path / f"attempt-{k}"
        d.mkdir()
        if channel != VCAN0:
            ip("link", "set", channel, "up")  # the scratch bus, which an earlier attempt may have taken down
        with live_run(d, channel) as (run, watcher):
            wait_for_rigctl_state(watcher, {SPINUP}, run)
            fault(run, watcher)
            return finish(run)

    return unless_stalled(
        attempt,
        lambda r: r[0] == 1 and expected(r[1]),
        "live run",
        explained=lambda r, watch: held_up(r[1], watch),
    )


def test_interface_down_mid_run_ends_in_the_safe_state_with_a_clear_cause(tmp_path: Path) -> None:
    with scratch_iface() as iface:
        rc, s, err = faulted_run(
            tmp_path,
            lambda _run, _watcher: ip("link", "set", iface, "down"),
            lambda s: str(s.get("cause")).startswith("bus fault: bus gone ("),
            iface,
        )
    _assert_safe_end(rc, s, err)
    assert s["cause"].startswith("bus fault: bus gone (") and "Network is down" in s["cause"]


def _inject_until_safe(name: str, gap_ms: int = 20, **values: float) -> Fault:
    def fault(run: subprocess.Popen[str], watcher: Any) -> None:
        with injecting(VCAN0, name, gap_ms, **values):
            wait_for_rigctl_state(watcher, {SAFE}, run)

    return fault


def test_estop_frames_injected_with_cansend_trip_the_running_loop(tmp_path: Path) -> None:
    need_can_utils()

    def is_estop(s: dict[str, Any]) -> bool:
        return s.get("cause") == "e-stop (button)" or trip_kind(s) == "estop"

    rc, s, err = faulted_run(
        tmp_path, _inject_until_safe("SAFETY_ESTOP", EstopActive=1, SrcButton=1), is_estop
    )
    _assert_safe_end(rc, s, err)
    assert is_estop(s), s["cause"]


def test_rogue_valve_command_injected_with_cansend_is_a_masquerade_fault(tmp_path: Path) -> None:
    """rigctl's kernel filters pass its own transmit IDs too (``rigctl.can.bus.watched_frame_ids``), and it
    never receives its own frames: a VALVE_CMD on the bus that it did not send is another sender's."""
    need_can_utils()

    def is_masquerade(s: dict[str, Any]) -> bool:
        return trip_kind(s) == "masquerade" or "masquerade" in str(s.get("cause"))

    rc, s, err = faulted_run(
        tmp_path, _inject_until_safe("VALVE_CMD", PressureSetpoint=8.0, Vent=0), is_masquerade
    )
    _assert_safe_end(rc, s, err)
    assert is_masquerade(s), s["cause"]
    assert "0x100" in s["cause"]  # the ID named


def test_malformed_counter_from_a_second_sender_is_a_fault(tmp_path: Path) -> None:
    """A second SAFETY node whose counter is stuck at 5, faster than the real one (``cangen`` every 2 ms
    against the node's cycle): every SAFETY_ESTOP frame rigctl sees then repeats or breaks the sequence."""
    need_can_utils()

    def is_counter(s: dict[str, Any]) -> bool:
        return trip_kind(s) in ("counter", "masquerade") or "counter" in str(s.get("cause"))

    rc, s, err = faulted_run(tmp_path, _inject_until_safe("SAFETY_ESTOP", gap_ms=2, Counter=5), is_counter)
    _assert_safe_end(rc, s, err)
    assert is_counter(s), s["cause"]
