"""The two-process HIL path as an operator runs it, on real SocketCAN: ``rigctl sim --channel vcan0`` in one
process, ``rigctl run --backend can --channel vcan0`` in another, on the wall clock, with ``candump -L``
recording the bus beside them (as a rig engineer would).

One run, several checks: it ends ``ok`` with a complete MCAP log, and its ``candump -L`` capture decodes
completely with ``cantools decode drivers/rig.dbc``. No fixed sleeps: rigctl starts once the plant has
published every one of its messages (``wait_for_plant``). A run that a measured stall of the machine
(the User-Mode Linux guest losing the host's CPU for seconds) tripped is run again, at most three times
(``vcan_helpers.unless_stalled``); one that goes wrong without a stall fails at once.
"""

from __future__ import annotations

import json
import re
import subprocess
from collections import Counter
from dataclasses import dataclass
from typing import Any

import pytest
from vcan_helpers import (
    DB,
    GUARD_S,
    PLANT_IDS,
    RIGCTL_IDS,
    VCAN0,
    Candump,
    cantools_decode,
    held_up,
    hil_manoeuvre_yaml,
    need_can_utils,
    needs_vcan,
    run_argv,
    sim_process,
    unless_stalled,
    wallclock_rig_yaml,
)

from rigctl.runlog.reader import read_run

pytestmark = needs_vcan


@dataclass
class HilRun:
    returncode: int
    summary: dict[str, Any]
    stderr: str
    sim_summary: dict[str, Any]
    dump: Candump


@pytest.fixture(scope="module")
def hil(tmp_path_factory: pytest.TempPathFactory) -> HilRun:
    need_can_utils()
    root = tmp_path_factory.mktemp("hil")
    rig = wallclock_rig_yaml(root / "rig.yaml")
    manoeuvre = hil_manoeuvre_yaml(root / "vcan-hil.yaml")

    def attempt(k: int) -> HilRun:
        d = root / f"attempt-{k}"
        d.mkdir()
        with Candump(VCAN0, d / "run.log") as dump:
            dump.started()
            with sim_process(rig) as sim:
                proc = subprocess.run(
                    run_argv(rig, manoeuvre, d),
                    capture_output=True,
                    text=True,
                    timeout=GUARD_S * 2,
                )
                sim.terminate()
                sim_out, sim_err = sim.communicate(timeout=GUARD_S)
            dump.stop()
        assert sim.returncode == 0, sim_err
        summary = json.loads(proc.stdout) if proc.stdout.strip() else {}
        return HilRun(proc.returncode, summary, proc.stderr, json.loads(sim_out), dump)

    # a run that a measured stall of the machine tripped (or during which candump's socket overflowed) is
    # run again (vcan_helpers.unless_stalled); every check below is made on the accepted one
    return unless_stalled(
        attempt,
        lambda r: r.returncode == 0 and not r.dump.drops,
        "HIL run",
        explained=lambda r, watch: held_up(r.summary, watch) or bool(r.dump.drops),
    )


def test_two_processes_over_vcan0_end_ok_with_a_complete_log(hil: HilRun) -> None:
    s = hil.summary
    assert hil.returncode == 0, (s.get("cause"), s.get("loop"), hil.stderr)
    assert s["result"] == "ok" and s["backend"] == "can" and s["clock"] == "realtime"
    assert s["cause"] is None and s["phase"] == "done"
    assert s["wheel_lock_s"] <= 0.1 and s["s_stop_m"] > 0
    assert hil.sim_summary["commands_received"] > 0 and hil.sim_summary["brake_t_s"] is not None
    run = read_run(s["log"])
    assert not run.truncated
    assert run.summary is not None and run.summary["result"] == "ok"
    # one /rig/state row per cycle, every phase of the manoeuvre in order
    assert len(run.state["t_s"]) == s["cycles"]
    phases = list(dict.fromkeys(run.state["phase"]))
    assert phases[0] == "preflight" and phases[-1] == "done" and "brake" in phases
    # both directions of the bus are in the log: every plant message received, every rigctl message sent
    f = run.frames
    rx = {int(i) for i, d in zip(f.arbitration_id, f.direction, strict=True) if d == "rx"}
    tx = {int(i) for i, d in zip(f.arbitration_id, f.direction, strict=True) if d == "tx"}
    cyclic = {DB.get_message_by_name(n).frame_id for n in ("RIGCTL_HEARTBEAT", "VALVE_CMD", "DRIVE_CMD")}
    assert rx >= PLANT_IDS and cyclic <= tx <= RIGCTL_IDS


LINE = re.compile(r"^\((\d+\.\d+)\) (\S+) ([0-9A-F]{3,8})#([0-9A-F]*)( :: (\w+)\(.*\))?$")


def test_candump_of_the_run_decodes_completely_with_cantools(hil: HilRun) -> None:
    lines = hil.dump.frames
    assert not hil.dump.drops, hil.dump.drops  # the kernel dropped none of candump's frames
    # everything rigctl sent and received, as its log has it, is in the capture (which has more: the plant's
    # frames before and after the run, and those rigctl's kernel filters keep out)
    f = read_run(hil.summary["log"]).frames
    logged = Counter(
        f"{int(i):03X}#{bytes(data).hex().upper()}" for i, data in zip(f.arbitration_id, f.data, strict=True)
    )
    captured = Counter(ln.split(" ", 2)[2] for ln in lines)
    missing = logged - captured
    assert not missing, f"{sum(missing.values())} logged frames not in the capture, e.g. {list(missing)[:5]}"
    assert len(lines) >= len(f) > 1000
    decoded = cantools_decode(lines)
    names: set[str] = set()
    for line in decoded:
        m = LINE.match(line)
        assert m is not None and m.group(6) is not None, f"not decoded: {line}"
        assert m.group(2) == VCAN0
        frame_id = int(m.group(3), 16)
        assert DB.get_message_by_frame_id(frame_id).name == m.group(6)
        names.add(m.group(6))
    # every message of the contract was on the bus: the plant's nodes and rigctl
    assert {DB.get_message_by_frame_id(i).name for i in PLANT_IDS} <= names
    assert {"RIGCTL_HEARTBEAT", "VALVE_CMD", "DRIVE_CMD"} <= names
