"""The external WSP ECU as the device under test on real SocketCAN: three processes as on the rig —
``rigctl sim --channel vcan0`` (the plant), ``examples/ecu/wsp_ecu.py --channel vcan0`` (the ECU) and
``rigctl run`` of a manoeuvre with ``antiskid.controller: external`` — on the wall clock.

No fixed sleeps: the plant announces itself by publishing (``wait_for_plant``), the ECU by the line it
prints once its bus is open; rigctl starts after both. The checks are on content: the run ends ``ok``, and
every pressure command the loop took from the bus is one the ECU sent (its ``--record``); an ECU that goes
silent mid-brake trips the safe state as a stale node of source ``wsp_ecu``. A run that a measured stall of
the machine spoiled is run again (``vcan_helpers.unless_stalled``). Inside the User-Mode Linux guest the rig
runs in slow motion (``wallclock_rig_yaml``): the ECU reads the same slowed DBC, so WSP_INPUTS comes every
20 ms there instead of 2.
"""

from __future__ import annotations

import contextlib
import json
import selectors
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml
from vcan_helpers import (
    GUARD_S,
    VCAN0,
    held_up,
    hil_manoeuvre_yaml,
    needs_vcan,
    run_process,
    sim_process,
    trip_kind,
    unless_stalled,
    wallclock_rig_yaml,
)

from rigctl.base.paths import dbc_path
from rigctl.runlog.reader import read_run

pytestmark = needs_vcan

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "ecu" / "wsp_ecu.py"


@contextlib.contextmanager
def ecu_process(rig_yaml: Path, record: Path, *extra: str) -> Iterator[subprocess.Popen[str]]:
    """The example ECU as its own process on vcan0, with the rig's DBC; returns once it says it listens."""
    dbc = yaml.safe_load(rig_yaml.read_text()).get("can", {}).get("dbc") or str(dbc_path())
    argv = [sys.executable, str(EXAMPLE), "--interface", "socketcan", "--channel", VCAN0, "--dbc", dbc]
    proc = subprocess.Popen(
        [*argv, "--record", str(record), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + GUARD_S
        line = ""
        while not line.startswith("wsp_ecu: listening"):
            if proc.poll() is not None or time.monotonic() > deadline:
                err = proc.stderr.read() if proc.stderr and proc.poll() is not None else ""
                pytest.fail(f"the example ECU never said it listens (status {proc.poll()}): {line} {err}")
            if sel.select(timeout=0.5):
                line = proc.stdout.readline()
        sel.close()
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()  # SIGTERM: it stops serving and writes its record
        try:
            proc.wait(timeout=GUARD_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@dataclass
class EcuRun:
    returncode: int
    summary: dict[str, Any]
    stderr: str
    answers: list[tuple[float, int, float]]
    """The ECU's record: (inputs' timestamp, counter, command bar) of every answer it sent."""
    ecu_status: int


def ecu_manoeuvre_yaml(path: Path) -> Path:
    """The HIL manoeuvre (gentler brake inside the guest) with the anti-skid controller on the bus."""
    data = yaml.safe_load(hil_manoeuvre_yaml(path).read_text())
    data["name"] = "vcan-ecu"
    data["antiskid"] = {"enabled": True, "controller": "external"}
    path.write_text(yaml.safe_dump(data))
    return path


def ecu_run(root: Path, *ecu_args: str, good: Any) -> EcuRun:
    rig = wallclock_rig_yaml(root / "rig.yaml")
    manoeuvre = ecu_manoeuvre_yaml(root / "vcan-ecu.yaml")

    def attempt(k: int) -> EcuRun:
        d = root / f"attempt-{k}"
        d.mkdir()
        record = d / "ecu.csv"
        with sim_process(rig), ecu_process(rig, record, *ecu_args) as ecu:
            run = run_process(rig, manoeuvre, d)
            try:
                out, err = run.communicate(timeout=GUARD_S * 2)
            finally:
                if run.poll() is None:
                    run.kill()
                    run.wait()
            ecu.terminate()
            ecu.wait(timeout=GUARD_S)
        assert out.strip(), f"rigctl run printed no summary (status {run.returncode}): {err}"
        answers = [
            (float(t), int(c), float(p))
            for t, c, p in (ln.split(",") for ln in record.read_text().splitlines() if ln)
        ]
        return EcuRun(run.returncode, json.loads(out), err, answers, ecu.returncode)

    return unless_stalled(attempt, good, "ECU run", explained=lambda r, watch: held_up(r.summary, watch))


def test_the_ecu_as_its_own_process_answers_and_the_valve_gets_its_commands(tmp_path: Path) -> None:
    r = ecu_run(tmp_path, good=lambda r: r.returncode == 0)
    s = r.summary
    assert r.returncode == 0, (s.get("cause"), s.get("trip"), r.stderr)
    assert s["result"] == "ok" and s["controller"] == "external" and s["backend"] == "can"
    assert r.ecu_status == 0 and len(r.answers) > 20
    run = read_run(s["log"])
    assert not run.truncated
    ctl = run.control["external"]
    assert ctl["ecu_commands"][-1] > 20  # rigctl accepted that many of its commands
    # every command the loop applied during the brake is one the ECU sent (or 0 before its first answer)
    sent = {round(p, 4) for _, _, p in r.answers} | {0.0}
    applied = {round(float(p), 4) for p in ctl["command_bar"]}
    assert applied <= sent, sorted(applied - sent)[:10]
    # and the counters rigctl matched are counters the ECU answered
    assert set(ctl["ecu_counter"].astype(int)) - {-1} <= {c for _, c, _ in r.answers}


def test_an_ecu_process_that_goes_silent_trips_the_safe_state_naming_it(tmp_path: Path) -> None:
    def named(r: EcuRun) -> bool:
        t = r.summary.get("trip") or {}
        return r.returncode == 1 and t.get("source") == "wsp_ecu"

    r = ecu_run(tmp_path, "--silent-after", "1.0", good=named)
    s = r.summary
    assert r.returncode == 1, (s.get("cause"), r.stderr)
    assert s["result"] == "fault" and s["phase"] == "safe"
    assert trip_kind(s) in ("stale", "heartbeat") and s["trip"]["source"] == "wsp_ecu", s.get("trip")
    assert "WSP_ECU" in s["cause"]
    assert r.answers  # it did answer before it went silent
    run = read_run(s["log"])
    assert not run.truncated and any(e.message == f"safe state: {s['cause']}" for e in run.events)
