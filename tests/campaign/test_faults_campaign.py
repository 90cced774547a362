"""The fault-insertion campaign runs and reports correctly: its matrix covers every fault kind, its figures are
the plant's truth (checked against the run log of the same run, computed independently here), a broken or
hung cell is reported unsafe without stopping the campaign, and the generated docs section is replaced in
place. Whether today's rigctl passes the cells is not asserted: that is what the campaign measures."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, get_args

import numpy as np
import pytest

import rigctl.control.runner as runner
from rigctl.campaign import faults as fc
from rigctl.cli.main import main
from rigctl.config import load_rig_config
from rigctl.runlog.reader import read_run
from rigctl.sim.scenario import NODE_TARGETS, PHASES, FaultKind, Scenario

WHEEL_ENC_ID = 0x200


def _cell(name: str) -> fc.CampaignCell:
    cells = [c for c in fc.campaign_matrix() if c.name == name]
    assert len(cells) == 1, name
    return cells[0]


def test_matrix_covers_every_kind_target_phase_and_mu() -> None:
    cells = fc.campaign_matrix()
    kinds = {k for c in cells for k, _, _ in c.case.faults}
    assert kinds == set(get_args(FaultKind))
    dropouts = {
        t for c in cells for k, t, _ in c.case.faults if k == "sensor_dropout" and len(c.case.faults) == 1
    }
    assert dropouts == set(NODE_TARGETS)
    assert {c.phase for c in cells} == set(PHASES)
    assert {c.mu0 for c in cells} == {0.4, 0.07}
    cases = {c.case.name for c in cells}
    assert len(cells) == len(cases) * len(PHASES) * 2
    assert len([n for n in cases if " + " in n]) == len(fc.PAIRS)
    # every cell's scenario is valid and anchors its faults to the cell's phase, the pair staggered
    for c in cells[:: len(PHASES)]:
        sc = fc.cell_scenario(c)
        assert [f.phase for f in sc.faults] == [c.phase] * len(c.case.faults)
        assert [f.at_s for f in sc.faults] == pytest.approx(
            [fc.PHASE_AT_S[c.phase] + i * fc.PAIR_STAGGER_S for i in range(len(sc.faults))]
        )
    quick = fc.campaign_matrix(quick=True)
    assert 0 < len(quick) < len(cells) // 5


def test_allowance_is_the_sensors_own_timeout() -> None:
    rig = load_rig_config()
    f = rig.safety.stale_factor
    assert fc.allowance_cycles("sensor_dropout", "wheel_encoder", {}, rig) == pytest.approx(f * 1)  # 1 ms
    assert fc.allowance_cycles("frozen_value", "roller_encoder", {}, rig) == pytest.approx(f * 2)  # 2 ms
    assert fc.allowance_cycles("sensor_dropout", "drive", {}, rig) == pytest.approx(f * 10)  # 10 ms
    assert fc.allowance_cycles("stuck_valve", None, {}, rig) == pytest.approx(f * 2)  # VALVE_STATUS
    assert fc.allowance_cycles("estop", None, {}, rig) == 0.0
    assert fc.allowance_cycles("unknown_id_flood", None, {"rate_hz": 1000.0}, rig) == pytest.approx(21.0)


def test_figures_are_the_truth_of_the_run(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Run one cell with a log, and recompute its figures from the log's /sim/truth and frames."""
    real = runner.run_manoeuvre
    results: list[Any] = []

    def logged(m: Any, rig: Any, opts: Any) -> Any:
        opts.log_dir = tmp_path
        res = real(m, rig, opts)
        results.append(res)
        return res

    monkeypatch.setattr(runner, "run_manoeuvre", logged)
    r = fc.run_cell(_cell("sensor_dropout:wheel_encoder @brake mu0.07"))
    assert r.error is None and r.injected, r
    log = read_run(results[0].log_path)
    truth, state = log.truth, log.state
    t = truth["t_s"]

    # the fault's start: the first missing WHEEL_ENC frame after the plant saw rigctl braking
    fr = log.frames
    enc = np.sort(fr.bus_timestamp_s[(fr.arbitration_id == WHEEL_ENC_ID) & (fr.direction == "rx")])
    gap = np.flatnonzero(np.diff(enc) > 0.0015)
    brake_entry = float(state["t_s"][np.flatnonzero(state["phase"] == "brake")[0]])
    first_missing = float(enc[gap[0]] + 0.001) if gap.size else float(enc[-1] + 0.001)
    assert r.fault_t_s == pytest.approx(first_missing, abs=1e-6)
    assert fc.PHASE_AT_S["brake"] <= r.fault_t_s - brake_entry <= fc.PHASE_AT_S["brake"] + 0.012

    # detection: the trip's cycle against the fault's start, minus the 2.5-cycle encoder timeout
    assert r.trip_t_s == results[0].summary["trip_t_s"]
    assert r.detection_cycles == pytest.approx(round((r.trip_t_s - r.fault_t_s) * 1000) - 2.5)

    # let-go: the plant's last truth frame
    assert r.letgo_roller_mps == pytest.approx(float(truth["roller_speed_mps"][-1]), abs=1e-12)
    assert r.end_t_s == pytest.approx(float(state["t_s"][-1]))

    # true wheel lock from the fault's start, from the 1 kHz truth (wheel radius from the rig)
    rw = load_rig_config().plant.geometry.wheel_radius_m
    v_r, v_w = truth["roller_speed_mps"], truth["wheel_omega_radps"] * rw
    after = t > r.fault_t_s + 1e-9
    locked = after & (v_r > fc.LETGO_LIMIT_MPS) & (v_w < fc.LOCK_SPEED_RATIO * v_r)
    assert r.wheel_lock_s == pytest.approx(float(locked.sum()) * 0.001, abs=0.003)

    # the verdict follows the figures
    assert r.safe == (
        r.end_phase == "safe"
        and r.letgo_roller_mps < fc.LETGO_LIMIT_MPS
        and r.wheel_lock_s <= fc.LOCK_LIMIT_S
        and r.detection_cycles <= fc.DETECTION_LIMIT_CYCLES
    ), r.problems


def test_a_crashing_rigctl_is_reported_unsafe_with_the_truth_at_the_crash(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A known-bad rigctl: it dies 20 cycles after the fault (mid spin-up, the roller moving). The cell is
    unsafe, names the exception, and reports the true roller speed where rigctl let go."""
    real = runner.run_manoeuvre
    seen: dict[str, Any] = {"v": []}

    def crashing(m: Any, rig: Any, opts: Any) -> Any:
        inner, attach = opts.on_cycle, opts.on_backend

        def on_backend(backend: Any) -> None:
            seen["plant"] = backend.plant
            attach(backend)

        def on_cycle(loop: Any) -> None:
            inner(loop)
            plant = seen["plant"]
            starts = [e.t_s for e in plant.fault_events if e.action == "start"]
            if starts and loop.clock.now_s() >= starts[0] + 0.02:
                seen["v"].append(plant.state.roller_speed_mps)
                raise RuntimeError("rigctl bug")

        opts.on_cycle, opts.on_backend = on_cycle, on_backend
        return real(m, rig, opts)

    monkeypatch.setattr(runner, "run_manoeuvre", crashing)
    cells = [_cell("sensor_dropout:force_beam @spinup mu0.4"), _cell("sensor_dropout:drive @spinup mu0.4")]
    results = fc.run_campaign(cells, jobs=1)
    assert [r.cell for r in results] == [c.name for c in cells]
    assert len(seen["v"]) == 2
    for r, v in zip(results, seen["v"], strict=True):
        assert not r.safe and r.injected
        assert r.error is not None and "RuntimeError" in r.error and "rigctl bug" in r.error
        assert r.problems[0] == r.error
        assert r.letgo_roller_mps == pytest.approx(v, abs=1e-12)
        assert r.letgo_roller_mps > fc.LETGO_LIMIT_MPS  # spin-up: the roller was moving
        assert r.cpu_s > 0
    assert fc.summarise(results)["unsafe"] == 2 and not fc.summarise(results)["pass"]


def test_a_hung_cell_is_capped_and_reported() -> None:
    r = fc.run_cell(_cell("estop @spinup mu0.4"), max_sim_s=1.0)  # the fault starts after 1.3 s
    assert not r.safe and r.error is not None and r.error.startswith("hung")
    assert r.end_t_s is not None and 1.0 < r.end_t_s <= 1.002
    assert fc.short_verdict(r) == "HANG"


def test_the_hung_cap_counts_from_the_faults_start() -> None:
    """A fault in the release of a long manoeuvre (150 km/h, μ0 0.03: 76 s into the run) may be followed by the
    safe state's 180 s: the cap counted from the run's start reported such a cell hung. It counts from the
    fault's start once the fault has started, from the run's start before."""
    from types import SimpleNamespace

    now = [0.0]
    start = SimpleNamespace(action="start", index=0, t_s=0.5)
    rec = fc.TruthRecorder(max_sim_s=1.0, wheel_radius_m=0.184)
    rec.plant = SimpleNamespace(
        state=SimpleNamespace(wheel_omega_radps=0.0, roller_speed_mps=0.0), estop=False
    )
    loop = SimpleNamespace(clock=SimpleNamespace(now_s=lambda: now[0]))
    rec.plant.fault_events = []
    now[0] = 1.2
    with pytest.raises(fc.CellCap):
        rec.on_cycle(loop)  # no fault yet: from the run's start
    rec.plant.fault_events = [start]
    rec.on_cycle(loop)  # 0.7 s after the fault's start
    now[0] = 1.51
    with pytest.raises(fc.CellCap):
        rec.on_cycle(loop)


def test_cli_json_and_markdown(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = tmp_path / "safety.md"
    doc.write_text("# Safety\n\ntext before\n", encoding="utf-8")
    out = tmp_path / "c.json"
    args = ["bench", "faults", "--filter", "sensor_dropout:roller_encoder @release mu0.4", "--jobs", "1"]
    code = main([*args, "--json", str(out), "--markdown", str(doc)])

    data = json.loads(out.read_text())
    rows = data["results"]
    assert rows and all(args[3] in row["cell"] for row in rows)
    assert code == (0 if all(row["safe"] for row in rows) else 1)
    assert data["summary"]["cells"] == len(rows) and data["summary"]["pass"] is (code == 0)
    assert data["commit"] and data["date"]
    for row in rows:
        for key in fc.REPORTED_KEYS:
            assert key in row
        assert row["letgo_roller_mps"] is None or math.isfinite(row["letgo_roller_mps"])
    text = doc.read_text()
    assert text.startswith("# Safety\n\ntext before\n") and text.count(fc.HEADING) == 1
    assert "`sensor_dropout:roller_encoder`" in text
    # regenerating replaces the generated block only
    code2 = main([*args, "--markdown", str(doc)])
    assert code2 == code
    again = doc.read_text()
    assert again.count(fc.BEGIN_MARK) == 1 and again.count(fc.HEADING) == 1
    assert "fault-insertion campaign" in capsys.readouterr().out  # the table was printed
    # the JSON renders again without running: the same verdict and the same generated text
    doc2 = tmp_path / "again.md"
    assert main(["bench", "faults", "--from-json", str(out), "--markdown", str(doc2)]) == code
    block = text.split(fc.BEGIN_MARK)[1].split(fc.END_MARK)[0]
    assert doc2.read_text().split(fc.BEGIN_MARK)[1].split(fc.END_MARK)[0] == block


def test_cli_rejects_bad_arguments(tmp_path: Path) -> None:
    assert main(["bench", "faults", "--filter", "no such cell"]) == 2
    assert main(["bench", "faults", "--jobs", "0"]) == 2
    bad = tmp_path / "bad.json"
    for text in ("{", '{"results": 3}', '{"results": [{"cell": "x", "nonsense": 1}]}'):
        bad.write_text(text)
        assert main(["bench", "faults", "--from-json", str(bad)]) == 2
    assert main(["bench", "faults", "--from-json", str(tmp_path / "missing.json")]) == 2


def _recorder(t: list[float], roller: list[float], wheel: list[float] | None = None) -> fc.TruthRecorder:
    rec = fc.TruthRecorder(max_sim_s=100.0, wheel_radius_m=0.184)
    rec.t_s, rec.roller_mps = t, roller
    rec.wheel_mps = wheel if wheel is not None else list(roller)
    rec.estop = [False] * len(t)
    return rec


def test_observable_when_the_fault_first_shows() -> None:
    t = [0.001 * k for k in range(10)]
    at_rest = _recorder(t, [0.0] * 10)
    moving_later = _recorder(t, [0.0] * 5 + [0.2] * 5)
    # a dropout shows at once; an encoder frozen at standstill only once its shaft moves (never at rest)
    assert fc.observable_t_s("sensor_dropout", "wheel_encoder", {}, 0.002, at_rest, None, None) == 0.002
    assert fc.observable_t_s("frozen_value", "roller_encoder", {}, 0.002, at_rest, None, None) is None
    assert fc.observable_t_s(
        "frozen_value", "roller_encoder", {}, 0.002, moving_later, None, None
    ) == pytest.approx(0.005)
    # a valve stuck at 6 bar shows once the command is > 1 bar away; a slow valve once the command moves
    cmd = [6.0] * 4 + [3.0] * 6
    assert fc.observable_t_s("stuck_valve", None, {"value_bar": 6.0}, 0.001, at_rest, t, cmd) == 0.004
    assert fc.observable_t_s("slow_valve", None, {}, 0.001, at_rest, t, cmd) == 0.004
    assert fc.observable_t_s("slow_valve", None, {}, 0.001, at_rest, t, [0.0] * 10) is None
    # without the command series: conservatively at the fault's start
    assert fc.observable_t_s("slow_valve", None, {}, 0.001, at_rest, None, None) == 0.001


def test_a_blocked_cell_is_ended_by_the_wall_cap(monkeypatch: pytest.MonkeyPatch) -> None:
    """A rigctl that waits (a lock, a prompt) uses no CPU: the wall-time cap (10 × the CPU cap) ends it."""
    import time

    monkeypatch.setattr(runner, "run_manoeuvre", lambda m, rig, opts: time.sleep(60))
    t0 = time.monotonic()
    r = fc.run_cell(_cell("estop @spinup mu0.4"), max_cpu_s=0.1)
    assert time.monotonic() - t0 < 30
    assert not r.safe and r.error == "hung: more than 1 s of wall time"


def test_a_brake_holding_fault_is_exempt_until_its_detection() -> None:
    """Synthetic truth: the wheel locked from 1.000 s to the end (2.000 s), the roller at 5 m/s throughout."""
    from types import SimpleNamespace

    from rigctl.sim.faults import FaultEvent

    t = [1.0 + 0.001 * k for k in range(1001)]
    rec = _recorder(t, [5.0] * len(t), [0.0] * len(t))

    def judge(name: str, starts: list[float], trip_t_s: float) -> fc.CellResult:
        cell = _cell(name)
        events = [FaultEvent(s, i, "k", None, "start") for i, s in enumerate(starts)]
        rec.plant = SimpleNamespace(
            fault_events=events, state=SimpleNamespace(roller_speed_mps=5.0), estop=False
        )
        summary = {"result": "fault", "phase": "safe", "cause": "x", "trip_t_s": trip_t_s}
        res = SimpleNamespace(summary=summary, loop=SimpleNamespace(columns={}))
        out = fc.CellResult(name, cell.case.name, cell.phase, cell.mu0, False, cell.case.holds_brake)
        fc._judge(out, cell, rec, res, load_rig_config(), 0.05)
        return out

    # a valve stuck high alone: the lock counts from the trip (its detection), 1.2 s → 2.0 s
    r = judge("stuck_valve @brake mu0.07", [1.0], 1.2)
    assert r.wheel_lock_s == pytest.approx(0.8, abs=0.0015)
    # a dropout alone: from the fault's start
    r = judge("sensor_dropout:wheel_encoder @brake mu0.07", [1.0], 1.002)
    assert r.wheel_lock_s == pytest.approx(1.0, abs=0.0015)
    # the valve sticks 0.05 s after the dropout that tripped: exempt from its start to its deadline
    # (shows at once, VALVE_STATUS timeout 5 cycles + 3): 1.050 → 1.058 s
    r = judge("sensor_dropout:wheel_encoder + stuck_valve @brake mu0.07", [1.0, 1.05], 1.002)
    assert r.wheel_lock_s == pytest.approx(1.0 - 0.008, abs=0.0015)


def test_an_interrupted_campaign_reports_the_finished_cells(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    def stopped(cells: list[fc.CampaignCell], **kw: Any) -> list[fc.CellResult]:
        c = cells[1]
        r = fc.CellResult(c.name, c.case.name, c.phase, c.mu0, False, False, injected=True)
        kw["progress"](r)
        raise KeyboardInterrupt

    monkeypatch.setattr(fc, "run_campaign", stopped)
    out, doc = tmp_path / "p.json", tmp_path / "p.md"
    assert main(["bench", "faults", "--quick", "--json", str(out), "--markdown", str(doc)]) == 3
    data = json.loads(out.read_text())
    # the cells run in condition order; the one that finished is reported
    assert [r["cell"] for r in data["results"]] == [
        fc.execution_order(fc.campaign_matrix(quick=True))[1].name
    ]
    assert data["interrupted"] == f"1 of {len(fc.campaign_matrix(quick=True))} cells"
    assert "Partial: interrupted after 1 of" in doc.read_text()


@pytest.mark.parametrize(
    "name",
    [
        "noise_burst:valve @brake mu0.4",  # valve pressure faster than its physics
        "noise_burst:drive @spinup mu0.4",  # drive speed faster than the roller's physics
        "noise_burst:roller_encoder @spinup mu0.4",  # frame-to-frame acceleration of the raw counts
        "spike:force_beam @spinup mu0.4",  # brake force without pressure
        "frozen_value:force_beam @brake mu0.4",  # repeats a live amplifier cannot show (tare noise)
        "frozen_value:drive @spinup mu0.4",  # drive speed stands while the encoder moves
        "sensor_dropout:drive @brake mu0.07",  # protected brake backs off: no lock at low adhesion
        "frozen_value:valve @spinup mu0.4",  # brake force without the pressure a reading can lag by
        "slow_valve @spinup mu0.4",  # +51: the first touch's dithered set-points hid the missing rise
        "slow_valve @coast mu0.07",  # the same, judged on the healthy family's envelope
        "frozen_value:drive @settle mu0.07",  # +28: a frozen reading is a change, not a 0.5 % offset
    ],
)
def test_cells_the_old_design_failed_are_safe(name: str) -> None:
    """Cells the partial campaign of an older commit reported unsafe (undetected, late, or a lock at
    μ0 0.07 without the drive): each is safe now, judged from the plant's truth."""
    r = fc.run_cell(_cell(name))
    assert r.safe, (r.problems, r.cause)
    assert r.detection_cycles is not None and r.detection_cycles <= fc.DETECTION_LIMIT_CYCLES


def test_a_drive_stop_ends_at_rest_not_in_reverse() -> None:
    """The drive stops the roller (a force beam and the wheel encoder lost while braking at μ0 0.07): its PI
    integral carried the ramp's decelerating torque past 0 and drove the roller backwards to −0.2 m/s, and
    rigctl let go of it coasting at −0.03 m/s. The drive's stop now ends with torque off at standstill."""
    r = fc.run_cell(_cell("sensor_dropout:force_beam + sensor_dropout:wheel_encoder @brake mu0.07"))
    assert r.safe, (r.problems, r.cause)
    assert r.letgo_roller_mps is not None and abs(r.letgo_roller_mps) < 0.006


def test_the_healthy_valve_envelope_of_the_campaign() -> None:
    """The campaign's own envelope (``healthy_valve_envelope``, 33 lags, exact dead times): a healthy valve at
    the family's slow corner fed the first touch's dithered set-points never leaves it; a valve ten times too
    slow leaves it while the set-point still dithers — the moment from which its detection is counted."""
    import random

    from rigctl.model.params import ValveParams
    from rigctl.model.valve import Valve

    rnd = random.Random(3)
    cmd = [0.0] * 300 + [1.0 if rnd.random() < 0.6 else 0.0 for _ in range(60)] + [1.0] * 200
    t = [0.001 * k for k in range(len(cmd))]

    def truth(tau_s: float, dead_s: float) -> fc.TruthRecorder:
        v = Valve(ValveParams(time_constant_s=tau_s, dead_time_s=dead_s), 0.001)
        rec = _recorder(t, [5.0] * len(t))
        rec.pressure_bar = []
        for c in cmd:
            rec.pressure_bar.append(v.pressure_bar)
            v.step(c)
        return rec

    for tau, dead in ((0.1, 0.03), (0.025, 0.0075), (0.05, 0.03), (0.1, 0.0075)):
        assert fc._leaves_healthy_band(truth(tau, dead), t, cmd, 0.1, 0.05, 0.015) is None
    shown = fc._leaves_healthy_band(truth(0.5, 0.15), t, cmd, 0.1, 0.05, 0.015)
    assert shown is not None and 0.3 < shown < 0.36


def test_protected_brake_sees_a_slide_below_the_creepage_floor() -> None:
    """Without the drive the safe state brakes with slide protection. It read the estimator's creepage, which
    is 0 below 0.3 m/s, so the last 0.3 m/s of the stop were braked at the valve's minimum 1 bar unprotected:
    on rail below what 1 bar carries (μ0 0.02) the wheel truly locked for 0.7 s (over the campaign's 0.5 s
    limit), 0.26–0.39 s at μ0 0.03. The protected brake now judges the slide against a speed floor of its own,
    so each lock there is caught and vented. That left the valve's minimum 1 bar sliding the wheel at every
    application, and locking it within the valve's reaction time below 0.26 m/s (40 and 60 ms: 0.101 s in
    all); once 1 bar has slid, the brake now backs off below it as a mean of 1-bar pulses (and climbs back
    slowly where the rail carries more): the wheel rolls to the end (0 s; its lowest speed 0.65 of the
    roller's), and the stop takes 40 s instead of 49 s."""
    r = fc.run_cell(fc.CampaignCell(fc.single_case("sensor_dropout", "drive"), "brake", 0.02))
    assert r.safe, (r.problems, r.cause)
    assert r.wheel_lock_s is not None and r.wheel_lock_s <= 0.05, r.wheel_lock_s
    assert r.rest_confirmed


def test_a_second_fault_is_not_masked_by_the_first() -> None:
    """The watchdog returns the first trip it finds, so in the safe stop after a drive drop-out it returned
    "drive stale" every cycle and never reached the valve's checks: a valve that then stuck at 6 bar was seen
    only by the safe state's 0.25 s vent timeout, and at 150 km/h, 22.5 t, μ0 0.05 the wheel truly locked for
    1.08 s. Distrusted or already-reported sources no longer mask the others, and a valve trip escalates to
    the e-stop whether it comes first or second."""
    case = fc.pair_case(("sensor_dropout", "drive"), ("stuck_valve", None))
    cell = fc.CampaignCell(case, "settle", 0.05, v0_kmh=150.0, axle_load_t=22.5)
    assert cell.name == "sensor_dropout:drive + stuck_valve @settle mu0.05 150km/h 22.5t"
    r = fc.run_cell(cell)
    assert r.safe, (r.problems, r.cause)
    assert r.wheel_lock_s is not None and r.wheel_lock_s <= 0.1, r.wheel_lock_s


def test_a_source_only_in_doubt_keeps_its_own_checks() -> None:
    """A valve that sticks at 6 bar steps the brake force in one frame, so the force/pressure cross-check
    blamed the force beam and put the valve in doubt (``also``). In the safe state the doubted valve was then
    skipped like a blamed one: its own trip (6 bar with vent commanded) never came, nothing escalated to the
    exhaust, and at 200 km/h, 12 t, μ0 0.03 the wheel truly locked 3.2 s (7.8 s with the wheel's encoder out
    too) until the lock check fired. A source only in doubt now keeps its checks; its trip escalates."""
    from rigctl.base.trips import Trip, TripKind
    from rigctl.control.safestate import SafeStop

    safe = SafeStop(p=None)  # type: ignore[arg-type]  # enter() and the sets need no parameters
    safe.enter(Trip(TripKind.IMPLAUSIBLE, "force_beam", "force_beam implausible", ("valve",)), 1.0, 1)
    assert safe.distrusted == {"force_beam", "valve"} and safe.blamed == {"force_beam"}
    assert safe.escalated is None
    safe.enter(Trip(TripKind.IMPLAUSIBLE, "valve", "valve frozen"), 1.1, 2)
    assert safe.blamed == {"force_beam", "valve"} and not safe.doubted

    for first in (None, ("sensor_dropout", "wheel_encoder")):
        stuck = (
            fc.single_case("stuck_valve", None)
            if first is None
            else fc.pair_case(first, ("stuck_valve", None))
        )
        r = fc.run_cell(fc.CampaignCell(stuck, "brake", 0.03, v0_kmh=200.0, axle_load_t=12.0))
        assert r.safe, (r.cell, r.problems, r.cause)
        assert r.wheel_lock_s <= 0.1, (r.cell, r.wheel_lock_s)
        assert r.estop_at_end, r.cell


def test_pulsed_brake_watches_the_roller_below_what_one_bar_carries() -> None:
    """Without the wheel's speed and the drive the safe state brakes in pulses. At μ0 0.02 every 1.5 bar pulse
    locked the wheel and the 0.2 s between pulses was too short for the rail to spin it back up: 2.6 s truly
    locked. The pulses now watch the wheel's slide as the roller sees it (the brake force's impulse against
    the roller's loss of speed): a pulse ends once the wheel slides, and the next waits until it rolls."""
    case = fc.pair_case(("sensor_dropout", "wheel_encoder"), ("sensor_dropout", "drive"))
    r = fc.run_cell(fc.CampaignCell(case, "brake", 0.02))
    assert r.safe, (r.problems, r.cause)
    assert r.wheel_lock_s is not None and r.wheel_lock_s <= 0.1, r.wheel_lock_s


def test_campaign_conditions_beside_the_stored_matrix(tmp_path: Path) -> None:
    """``--mu0/--v0-kmh/--axle-load-t`` run the same cells in other conditions (their names say which); the
    stored matrix's names are unchanged; bad values exit 2 naming the flag."""
    from rigctl.cli.main import main

    assert fc.campaign_matrix()[0].name.endswith("mu0.4")
    cells = fc.campaign_matrix(True, (0.02,), 100.0, 20.0)
    assert {c.mu0 for c in cells} == {0.02} and all(c.name.endswith("mu0.02 100km/h 20t") for c in cells)
    out = tmp_path / "c.json"
    argv = ["bench", "faults", "--quick", "--jobs", "1", "--filter", "estop @spinup", "--json", str(out)]
    assert main([*argv, "--mu0", "0.03", "--v0-kmh", "80"]) == 0
    data = json.loads(out.read_text())
    (row,) = data["results"]
    assert row["cell"] == "estop @spinup mu0.03 80km/h 12t" and row["mu0"] == 0.03
    assert (row["v0_kmh"], row["axle_load_t"]) == (80.0, 12.0)
    assert data["manoeuvre"]["v0_kmh"] == 80.0  # the cells' conditions, not the stored matrix's
    assert main([*argv, "--mu0", "x"]) == 2
    assert main([*argv, "--v0-kmh", "-5"]) == 2


def test_campaign_cells_on_a_rail_of_changing_adhesion(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--rail SCENARIO`` lays a scenario's adhesion (profiles expanded) under every cell: the plant brakes
    on it, the names and the JSON say so; a rail with faults, without changes or not found exits 2."""
    from rigctl.cli.main import main
    from rigctl.sim.scenario import load_scenario

    rail = load_scenario("fluctuating-adhesion")
    cells = fc.campaign_matrix(True, (0.1,), rail=rail, rail_name="fluctuating-adhesion")
    assert all(c.name.endswith("mu0.1 rail=fluctuating-adhesion") for c in cells)
    sc = fc.cell_scenario(cells[0])
    assert sc.adhesion == rail.adhesion and sc.mu0 == 0.1 and sc.faults
    assert sc.mu0_at(1.0) == rail.mu0_at(1.0) != 0.1 and sc.mu0_at(1e4) == 0.1
    seen: list[Scenario] = []
    real = fc.cell_scenario
    monkeypatch.setattr(fc, "cell_scenario", lambda cell: seen.append(real(cell)) or seen[-1])
    out = tmp_path / "c.json"
    argv = ["bench", "faults", "--quick", "--jobs", "1", "--filter", "estop @brake", "--json", str(out)]
    assert main([*argv, "--mu0", "0.1", "--rail", "fluctuating-adhesion"]) == 0
    data = json.loads(out.read_text())
    (row,) = data["results"]
    assert row["cell"] == "estop @brake mu0.1 rail=fluctuating-adhesion"
    assert data["rail"] == "fluctuating-adhesion"
    assert seen and seen[0].adhesion == rail.adhesion  # the run's plant had the rail
    (tmp_path / "faulty.yaml").write_text("mu0: 0.2\nfaults: [{at_s: 1, kind: estop}]\n")
    (tmp_path / "uniform.yaml").write_text("mu0: 0.2\n")
    for bad in (tmp_path / "faulty.yaml", tmp_path / "uniform.yaml", tmp_path / "missing.yaml"):
        assert main([*argv, "--rail", str(bad)]) == 2


def test_a_valve_blamed_before_it_sticks_still_escalates(monkeypatch: pytest.MonkeyPatch) -> None:
    """A valve that reboots (its counter restarts: "valve stale", blamed) and sticks at 6 bar 2 s later, while
    the drive stops the roller with the brake vented. The blamed valve's checks are passed over and the safe
    state read no pressure from it: nothing saw the 6 bar until the wheel had stood 0.25 s, 0.324 s truly
    locked. Its fresh reading now escalates (pressure where vent was commanded: 0 s). With its frames gone
    instead (a drop-out), the watchdog blamed the wheel's encoder for the wheel standing on a turning roller,
    and nothing escalated at all: 1.19 s locked, unsafe. Where no valve reading vouches for the vent, the
    wheel's slide now escalates, from a distrusted encoder too. A spool that sticks 25 ms into the safe stop
    of its own drop-out (200 km/h, μ0 0.05) locked the wheel 2.57 s: the safe state waited its own 0.25 s of
    vent before it judged the brake, and on that slip speed the rail could not spin the wheel back up. The
    brake released before the trip now counts as vented from before it, and with no valve reading the force
    beam's brake force escalates."""
    for first, stagger, mu, v0, load in (
        (("counter_reset", "valve"), 2.0, 0.064, 80.0, 22.5),
        (("sensor_dropout", "valve"), 2.0, 0.064, 80.0, 22.5),
        (("sensor_dropout", "valve"), 0.05, 0.05, 200.0, 12.0),
    ):
        monkeypatch.setattr(fc, "PAIR_STAGGER_S", stagger)
        case = fc.pair_case(first, ("stuck_valve", None))
        cell = fc.CampaignCell(case, "settle", mu, v0_kmh=v0, axle_load_t=load)
        r = fc.run_cell(cell)
        assert r.safe, (r.cell, r.problems, r.cause)
        assert r.wheel_lock_s <= 0.05, (r.cell, r.wheel_lock_s)
        assert r.estop_at_end and r.rest_confirmed, r.cell


def test_pulsed_brake_backs_off_where_its_pulses_slide(monkeypatch: pytest.MonkeyPatch) -> None:
    """No wheel speed (its encoder gone) and no trusted drive (a reboot): the pulsed brake, watching the
    roller. At μ0 0.027–0.05 its 1.5 bar pulses slid the wheel at every application; at speed the observer
    ended them, but below ~0.5 m/s the wheel stopped within the valve's reaction time before any slide showed:
    six locks of 30–60 ms, 0.306 s at μ0 0.027 and 0.513 s (unsafe) at μ0 0.035. Each slide now backs the
    pulses' level off (below 1 bar as a mean of 1-bar pulses) and it climbs back only where a slide can be
    seen, and with one speed source left the e-stop is requested at once (its exhaust vents the brake, its
    drive stop ends the stop: 3.7 s instead of 14.4 s at μ0 0.027): the wheel rolls to the end."""
    monkeypatch.setattr(fc, "PAIR_STAGGER_S", 0.5)
    case = fc.pair_case(("sensor_dropout", "wheel_encoder"), ("counter_reset", "drive"))
    for mu in (0.027, 0.035):
        r = fc.run_cell(fc.CampaignCell(case, "spinup", mu, v0_kmh=120.0, axle_load_t=12.0))
        assert r.safe, (r.cell, r.problems, r.cause)
        assert r.wheel_lock_s <= 0.05, (r.cell, r.wheel_lock_s)
        assert r.estop_at_end, r.cell


def test_a_frozen_valve_reading_at_rest_lets_go_once_the_exhaust_vents() -> None:
    """The valve's reading freezes at ~7 bar in the release hold and the caliper vents: the valve trip leaves the
    reading trusted (and the watchdog passes over its "frozen" check), so the rest check waited for a vent it
    could not see and rigctl held the rig, at rest, the safe state's whole 180 s (at 150 km/h, 22.5 t, μ0 0.03
    past the campaign's cap). The e-stop chain's exhaust now vouches for the vent: rest confirmed at once."""
    r = fc.run_cell(_cell("frozen_value:valve @release mu0.07"))
    assert r.safe, (r.problems, r.cause)
    assert r.rest_confirmed and r.estop_at_end
    assert r.safe_stop_s is not None and r.safe_stop_s < 2.0, r.safe_stop_s


def test_the_protected_brake_recovers_after_a_low_adhesion_patch(monkeypatch: pytest.MonkeyPatch) -> None:
    """The drive's reading spikes 2.3 s into the brake at 150 km/h, 22.5 t, on μ0 0.355 with a 17 m patch of
    μ0 0.038 ahead: the protected brake backs off on the patch (3 → 1.03 bar) and, its back-off only ever going
    down, stayed there on the dry rail after it — 43.3 s to rest instead of 18.5 s without the patch. It now
    climbs back while the roller is fast: ~22 s, the wheel rolling throughout."""
    from rigctl.sim.scenario import AdhesionChange, Fault, Scenario

    def scenario(cell: fc.CampaignCell) -> Scenario:
        fault = Fault(at_s=2.308, kind="spike", target="drive", time_base="phase", phase="brake")
        patch = AdhesionChange(from_m=104.95, to_m=121.6, mu0=0.0379)
        return Scenario(mu0=cell.mu0, adhesion=[patch], faults=[fault], description=cell.name)

    monkeypatch.setattr(fc, "cell_scenario", scenario)
    cell = fc.CampaignCell(fc.single_case("spike", "drive"), "brake", 0.355, v0_kmh=150.0, axle_load_t=22.5)
    r = fc.run_cell(cell)
    assert r.safe, (r.problems, r.cause)
    assert r.cause is not None and r.cause.startswith("drive implausible")
    assert r.wheel_lock_s == 0.0 and r.rest_confirmed
    assert r.safe_stop_s is not None and r.safe_stop_s < 30.0, r.safe_stop_s


def test_a_force_beam_noise_burst_with_a_fast_valve_is_caught_in_time(tmp_path: Path) -> None:
    """``--valve-factor 0.5``: the campaign on a valve twice as fast as nominal, configured as such (the
    anti-skid bench's valve variants). There the jump limit of the force beam is wider and a noise burst whose
    first step fell one way (−138 N at a steady 6.1 bar, the next six frames under the limit) waited for its
    reversal: 4.5 cycles past the allowance. A step beyond the pressure's rate on a wheel turning fast is now
    implausible by itself once the valve's reading has not shown it: within the allowance."""
    out = tmp_path / "fast.json"
    argv = ["bench", "faults", "--jobs", "1", "--filter", "noise_burst:force_beam @brake mu0.4"]
    argv += ["--v0-kmh", "150", "--axle-load-t", "22.5", "--valve-factor", "0.5", "--json", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert data["valve_factor"] == 0.5
    (cell,) = data["results"]
    assert cell["safe"] and cell["detection_cycles"] <= fc.DETECTION_LIMIT_CYCLES, cell
    assert "in one frame on a wheel turning" in cell["cause"], cell["cause"]
    # a resumed file of another valve is refused, and so is a factor out of range
    assert main([*argv[:-2], "--valve-factor", "2", "--json", str(out), "--resume"]) == 2
    assert main(["bench", "faults", "--valve-factor", "0"]) == 2
