"""``antiskid.controller: external``: the example WSP ECU (examples/ecu/wsp_ecu.py) as a separate node on
the run's in-process bus, in lockstep — rigctl waits for each answer within the cycle, so these runs are
deterministic. An ECU that answers every cycle; one that goes silent mid-brake; one that commands an
implausible pressure. And on the wall clock (the plant and the ECU each in their own thread, rigctl waiting
at most ``realtime_wait_s`` for an answer and using a late one next cycle). On real SocketCAN, the ECU as its
own process: tests/vcan/test_vcan_ecu.py."""

from __future__ import annotations

import importlib.util
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cantools
import numpy as np
import pytest
import yaml
from vcan_helpers import held_up, unless_stalled

from rigctl.config import RigConfig, load_rig_config
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.runner import RunOptions, RunResult, run_manoeuvre
from rigctl.runlog.reader import read_run
from rigctl.sim.bus import LeanVirtualBus
from rigctl.sim.scenario import Scenario

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("wsp_ecu_example", REPO / "examples" / "ecu" / "wsp_ecu.py")
assert _spec is not None and _spec.loader is not None
ecu_mod = importlib.util.module_from_spec(_spec)
sys.modules["wsp_ecu_example"] = ecu_mod
_spec.loader.exec_module(ecu_mod)

M = Manoeuvre.model_validate(
    {"name": "ext", "v0_kmh": 50, "axle_load_t": 12, "antiskid": {"enabled": True, "controller": "external"}}
)
WET = Scenario(friction_law="fingberg", mu0=0.14)


def _run(
    tmp_path: Path,
    misbehave: Any = None,
    scenario: Scenario = WET,
    clock: str = "lockstep",
    rig: RigConfig | None = None,
) -> tuple[RunResult, Any]:
    db = cantools.database.load_file(str(REPO / "drivers" / "rig.dbc"))
    ecu = ecu_mod.WspEcu(db, misbehave=misbehave or ecu_mod.Misbehaviour())
    stop = threading.Event()
    threads: list[threading.Thread] = []
    buses: list[LeanVirtualBus] = []

    def start_ecu(backend: Any) -> None:  # the ECU joins the run's bus as its own node
        bus = LeanVirtualBus(channel=backend.hw.bus.channel_id, preserve_timestamps=True)
        buses.append(bus)
        th = threading.Thread(target=ecu_mod.serve, args=(bus, ecu, stop), daemon=True)
        th.start()
        threads.append(th)

    try:
        res = run_manoeuvre(
            M,
            rig or load_rig_config(),
            RunOptions(clock=clock, scenario=scenario, seed=0, log_dir=tmp_path, on_backend=start_ecu),  # type: ignore[arg-type]
        )
    finally:
        stop.set()
        for th in threads:
            th.join(timeout=5)
        for b in buses:
            b.shutdown()
    return res, ecu


@pytest.fixture(scope="module")
def ok_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[RunResult, Any]]:
    yield _run(tmp_path_factory.mktemp("ecu-ok"))


def test_ecu_answers_every_cycle_and_the_valve_gets_its_commands(ok_run: tuple[RunResult, Any]) -> None:
    res, ecu = ok_run
    s = res.summary
    assert s["result"] == "ok", s["cause"]
    assert s["controller"] == "external"
    run = read_run(res.log_path)  # type: ignore[arg-type]
    ctl = run.control["external"]
    n = len(ctl["t_s"])
    assert n > 1000 and len(ecu.sent) >= n // 2  # an answer every 2 ms of the brake
    # every cycle's command is the ECU's latest answer, matched by the echoed counter
    answered = {c for _, c, _ in ecu.sent}
    assert set(ctl["ecu_counter"].astype(int)) <= answered
    assert np.all(ctl["ecu_late"] == 0)  # lockstep: never a late answer
    last = {}
    for t, c, p in ecu.sent:
        last[round(t, 6)] = (c, p)
    sent_times = sorted(last)
    idx = np.searchsorted(sent_times, np.round(ctl["t_s"], 6), side="right") - 1
    expected = np.array([last[sent_times[i]][1] for i in idx])
    assert np.allclose(ctl["command_bar"], expected, atol=1e-9)
    # and what the valve got: the /rig/state command during the brake is the ECU's, through the interlocks
    st = run.state
    brake = st["phase"] == "brake"
    cmd = st["pressure_cmd_bar"][brake]
    ecu_cmd = expected[: len(cmd)]
    assert np.allclose(cmd, np.where(ecu_cmd < 1.0, 0.0, np.minimum(ecu_cmd, 8.0)), atol=2e-3)
    assert s["interlocks"]["clamped_high"] == 0


def test_the_ecu_controls_the_slide(ok_run: tuple[RunResult, Any]) -> None:
    res, _ = ok_run
    assert res.summary["wheel_lock_s"] < 0.1  # at μ0 0.14 an 8 bar demand locks the wheel without it


def test_silent_ecu_trips_the_safe_state_naming_it(tmp_path: Path) -> None:
    res, ecu = _run(tmp_path, ecu_mod.Misbehaviour(silent_after_s=1.0))
    s = res.summary
    assert s["result"] == "fault"
    assert "WSP_ECU" in s["cause"] and "silent" in s["cause"]
    # judged like every node: a stale input of source wsp_ecu, not a software fault of the controller
    assert s["trip"]["kind"] == "stale" and s["trip"]["source"] == "wsp_ecu", s["trip"]
    run = read_run(res.log_path)  # type: ignore[arg-type]
    brake_t = run.state["t_s"][run.state["phase"] == "brake"][0]
    last_answer_s = ecu.sent[-1][0]  # the inputs' time of the last answer: sim time
    assert last_answer_s == pytest.approx(brake_t + 1.0, abs=0.01)
    rig = load_rig_config()
    hb_timeout_s = rig.safety.stale_factor * 0.1
    cycle_s = 1.0 / rig.loop.rate_hz
    assert s["trip_t_s"] <= last_answer_s + hb_timeout_s + 3 * cycle_s
    assert s["trip_t_s"] > last_answer_s


def test_implausible_command_is_clamped_and_logged(tmp_path: Path) -> None:
    res, ecu = _run(
        tmp_path, ecu_mod.Misbehaviour(implausible_bar=12.0, implausible_at_s=0.5, implausible_count=3)
    )
    s = res.summary
    assert s["result"] == "ok", s["cause"]
    assert s["interlocks"]["clamped_high"] >= 3
    run = read_run(res.log_path)  # type: ignore[arg-type]
    ctl = run.control["external"]
    assert (ctl["ecu_cmd_bar"] == 12.0).sum() >= 3  # what the ECU asked for, in the log
    assert run.state["pressure_cmd_bar"].max() <= 8.0  # what the valve got
    assert [p for _, _, p in ecu.sent].count(12.0) == 3


def test_realtime_ecu_on_the_virtual_bus(tmp_path: Path, tolerant_rig_yaml: Path) -> None:
    """Wall clock: no determinism to check, but the mechanism — the ECU's commands (answered, late or on
    time) are what the valve got, the run ends ``ok``; then the ECU goes silent and the trip names it."""
    # the valve 4x slower (lag and dead time): a plant thread held back by a loaded machine lags the valve's
    # commands; rigctl's valve checks allow a reading that old only up to the stale floor, and at the valve's
    # real speed a held-back plant's pressure moves further from the commands in that time (the same reason
    # the vcan tests' guest slows it; what is checked here is the ECU's path to the valve)
    data = yaml.safe_load(tolerant_rig_yaml.read_text())
    valve = data.setdefault("plant", {}).setdefault("valve", {})
    valve["time_constant_s"] = 4 * float(valve.get("time_constant_s", 0.05))
    valve["dead_time_s"] = 4 * float(valve.get("dead_time_s", 0.015))
    sim_valve = data.setdefault("sim", {}).setdefault("valve", {})  # and the simulated valve's fault timer
    sim_valve["tracking_timeout_s"] = 4 * float(sim_valve.get("tracking_timeout_s", 0.5))
    slow = tmp_path / "rig-slow-valve.yaml"
    slow.write_text(yaml.safe_dump(data))
    rig = load_rig_config(slow)
    # a host stall longer than the wall-clock tolerances trips the run, as it must; such a run is run again
    # when (and only when) the stall is measured (vcan_helpers.unless_stalled)
    res, ecu = unless_stalled(
        lambda k: _run(tmp_path / f"ok{k}", clock="realtime", rig=rig),
        lambda r: r[0].summary["result"] == "ok",
        "realtime ECU run",
        explained=lambda r, watch: held_up(r[0].summary, watch),
    )
    s = res.summary
    assert s["result"] == "ok", s["cause"]
    assert s["clock"] == "realtime" and s["controller"] == "external"
    run = read_run(res.log_path)  # type: ignore[arg-type]
    ctl = run.control["external"]
    assert len(ecu.sent) > 100 and ctl["ecu_commands"][-1] > 100
    # every command the loop applied is one the ECU sent (or 0 before its first answer)
    sent = {round(p, 3) for _, _, p in ecu.sent} | {0.0}
    assert {round(float(p), 3) for p in ctl["command_bar"]} <= sent
    silent, ecu2 = unless_stalled(
        lambda k: _run(
            tmp_path / f"silent{k}", ecu_mod.Misbehaviour(silent_after_s=0.5), clock="realtime", rig=rig
        ),
        lambda r: r[0].summary["result"] == "fault" and "WSP_ECU" in str(r[0].summary["cause"]),
        "realtime silent-ECU run",
        explained=lambda r, watch: held_up(r[0].summary, watch),
    )
    t = silent.summary
    assert t["result"] == "fault" and "WSP_ECU" in t["cause"], t["cause"]
    assert t["trip"]["kind"] in ("stale", "heartbeat") and t["trip"]["source"] == "wsp_ecu", t["trip"]
    assert ecu2.sent and t["trip_t_s"] > ecu2.sent[-1][0]
