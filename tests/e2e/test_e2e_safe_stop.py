"""The safe state is safe at any adhesion and rigctl does not let go of a moving rig (docs/safety.md).

Each test runs the whole stack in lockstep and judges it by the simulated plant's ground truth, never by what
the loop believed: the true roller speed when rigctl let go, the true wheel lock.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from rigctl.base.errors import ConfigError
from rigctl.config import RigConfig
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.runner import RunOptions, RunResult, run_manoeuvre
from rigctl.sim.plant import make_lockstep
from rigctl.sim.scenario import Scenario, load_scenario


def _scenario(tmp_path: Path, name: str, data: dict[str, Any]) -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def _truth_wheel_lock_s(res: RunResult) -> float:
    """Longest time the wheel truly stood nearly still on a moving roller, from the plant's truth columns."""
    t, vw, vr = res.truth["t_s"], res.truth["wheel_speed_mps"], res.truth["roller_speed_mps"]
    locked = (vr > 0.5) & (np.abs(vw) < 0.2 * vr)
    best = run = 0.0
    for i in range(1, len(t)):
        run = run + (t[i] - t[i - 1]) if locked[i] else 0.0
        best = max(best, run)
    return best


@pytest.fixture
def run_with_truth(rig: RigConfig) -> Callable[..., Any]:
    """A lockstep run whose plant truth (wheel and roller speed per plant frame) is kept for judging."""

    def _run(m: Manoeuvre, scenario_path: Path, **kw: Any) -> Any:
        cols: dict[str, list[float]] = {"t_s": [], "wheel_speed_mps": [], "roller_speed_mps": []}
        scenario = load_scenario(scenario_path)
        plant, _clock, bus = make_lockstep(rig, scenario, mass_kg=96.0)

        def sink(truth: Any, extras: dict[str, Any]) -> None:
            cols["t_s"].append(truth.t_s)
            cols["wheel_speed_mps"].append(truth.wheel_speed_mps)
            cols["roller_speed_mps"].append(truth.roller_speed_mps)

        plant.truth_sink = sink
        try:
            res = run_manoeuvre(m, rig, RunOptions(clock="lockstep", scenario=scenario, plant=plant, **kw))
        finally:
            bus.shutdown()
            plant.bus.shutdown()
        res.truth = {k: np.asarray(v) for k, v in cols.items()}  # type: ignore[attr-defined]
        return res

    return _run


@pytest.mark.parametrize("mu0", [0.4, 0.07])
def test_wheel_dropout_while_braking_stops_without_locking(
    tmp_path: Path, run_with_truth: Callable[..., Any], manoeuvre: Callable[..., Manoeuvre], mu0: float
) -> None:
    """The case that locked the wheel for 9.5 s and let go at 10 m/s: a short wheel-encoder drop-out."""
    path = _scenario(
        tmp_path,
        "wheel-dropout",
        {
            "friction_law": "fingberg",
            "mu0": mu0,
            "faults": [{"at_s": 1.5, "kind": "sensor_dropout", "target": "wheel_encoder", "duration_s": 0.1}],
        },
    )
    res = run_with_truth(manoeuvre(v0_kmh=100), path)
    s = res.summary
    assert s["result"] == "fault" and "wheel_encoder" in s["cause"], s["cause"]
    assert s["rest_confirmed"], s["safe_state"]
    assert abs(res.plant_end["roller_speed_mps"]) < 0.2, res.plant_end
    assert _truth_wheel_lock_s(res) <= 0.5


def test_frozen_roller_encoder_in_spinup_is_not_taken_for_rest(
    tmp_path: Path, run_with_truth: Callable[..., Any], manoeuvre: Callable[..., Manoeuvre]
) -> None:
    """A frozen roller encoder must not end the safe state while the roller (and the drive) still turn."""
    path = _scenario(
        tmp_path,
        "frozen-roller",
        {
            "friction_law": "fingberg",
            "mu0": 0.4,
            "faults": [{"at_s": 1.0, "kind": "frozen_value", "target": "roller_encoder", "time_base": "run"}],
        },
    )
    res = run_with_truth(manoeuvre(v0_kmh=100), path)
    assert res.summary["result"] == "fault"
    assert abs(res.plant_end["roller_speed_mps"]) < 0.2, res.plant_end


def test_manoeuvre_without_antiskid_section_does_not_lock(
    run_with_truth: Callable[..., Any], rig: RigConfig
) -> None:
    """Anti-skid is on unless a manoeuvre says ``enabled: false``: an 8 bar brake at μ0 0.07 is protected."""
    from rigctl.base.paths import sim_dir

    m = Manoeuvre.model_validate(
        {"name": "plain", "v0_kmh": 50, "axle_load_t": 12, "spinup": {"settle_s": 0.2, "coast_s": 0.05}}
    )
    assert m.antiskid.enabled
    res = run_with_truth(m, sim_dir() / "scenarios" / "very-low-adhesion.yaml")
    assert res.summary["result"] == "ok", res.summary["cause"]
    assert _truth_wheel_lock_s(res) <= 0.1


def test_unprotected_lock_is_caught_by_the_wheel_lock_watchdog(
    run_with_truth: Callable[..., Any], manoeuvre: Callable[..., Manoeuvre]
) -> None:
    from rigctl.base.paths import sim_dir

    m = manoeuvre(antiskid={"enabled": False}, wheel_lock_limit_s=0.3)
    res = run_with_truth(m, sim_dir() / "scenarios" / "very-low-adhesion.yaml")
    s = res.summary
    assert s["result"] == "fault" and s["trip"]["kind"] == "wheel_lock", s["cause"]
    assert abs(res.plant_end["roller_speed_mps"]) < 0.2
    assert _truth_wheel_lock_s(res) <= 0.3 + 0.5


def test_unknown_controller_is_an_error_even_when_disabled(
    run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre]
) -> None:
    with pytest.raises(ConfigError):
        run_lockstep(manoeuvre(antiskid={"enabled": False, "controller": "no-such-controller"}))


def test_exception_in_the_cycle_writes_the_safe_command_in_that_cycle(
    run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre], monkeypatch: Any
) -> None:
    """A bug anywhere in a cycle (here: the estimator, 1 s into the brake) must not leave the valve high."""
    from rigctl.control.estimator import Estimator
    from rigctl.drivers.hardware import RigHardware

    real_update = Estimator.update
    state = {"brake_t": None, "raised_at": None}
    written: list[tuple[float, float, bool]] = []
    real_write = RigHardware.write

    def update(self: Estimator, t_s: float, **kw: Any) -> Any:
        if self._brake_angle0 is not None:
            state["brake_t"] = state["brake_t"] or t_s
            if t_s - state["brake_t"] > 1.0 and state["raised_at"] is None:
                state["raised_at"] = t_s
                raise RuntimeError("injected bug")
        return real_update(self, t_s, **kw)

    def write(self: RigHardware, cmd: Any, now_s: float) -> Any:
        written.append((now_s, cmd.pressure_cmd_bar, cmd.drive_torque_off))
        return real_write(self, cmd, now_s)

    monkeypatch.setattr(Estimator, "update", update)
    monkeypatch.setattr(RigHardware, "write", write)
    res = run_lockstep(manoeuvre(brake={"pressure_bar": 6.0, "ramp_s": 0.2}))
    s = res.summary
    assert s["result"] == "fault" and "injected bug" in s["cause"]
    assert s["trip"]["kind"] == "software"
    t_bug = state["raised_at"]
    same_cycle = [w for w in written if w[0] == t_bug]
    assert same_cycle, "no command written in the failing cycle"
    assert same_cycle[-1][1] <= 3.0 and same_cycle[-1][2], same_cycle
    # the log says where it broke (once), for whoever fixes the bug
    tracebacks = [e.text for e in res.loop.events if e.text.startswith("software fault traceback")]
    assert len(tracebacks) == 1, tracebacks
    assert "injected bug" in tracebacks[0] and "test_e2e_safe_stop.py" in tracebacks[0], tracebacks[0]


def test_two_runs_in_a_row_on_one_plant_both_pass_preflight(
    rig: RigConfig, manoeuvre: Callable[..., Manoeuvre]
) -> None:
    """A rig that is not restarted: rigctl's exit latches the e-stop (its heartbeat stops); the next run resets
    it at pre-flight (the rig at rest, the operator starting a run) and runs."""
    from rigctl.base.paths import sim_dir

    scenario: Scenario = load_scenario(sim_dir() / "scenarios" / "dry.yaml")
    plant, _clock, bus = make_lockstep(rig, scenario, mass_kg=96.0)
    try:
        first = run_manoeuvre(manoeuvre(), rig, RunOptions(clock="lockstep", scenario=scenario, plant=plant))
        assert first.summary["result"] == "ok", first.summary["cause"]
        plant.advance_to(plant.truth.t_s + 2.0)  # time passes with no rigctl on the bus
        assert plant.estop, "the safety chain should have latched when rigctl's heartbeat stopped"
        second = run_manoeuvre(manoeuvre(), rig, RunOptions(clock="lockstep", scenario=scenario, plant=plant))
        assert second.summary["result"] == "ok", second.summary["cause"]
    finally:
        bus.shutdown()
        plant.bus.shutdown()


@pytest.mark.parametrize("held_s", [0.002, 0.2, None], ids=["2ms", "200ms", "held"])
def test_an_e_stop_pressed_during_preflight_aborts_the_run(
    run_lockstep: Callable[..., RunResult],
    manoeuvre: Callable[..., Manoeuvre],
    tmp_path: Path,
    held_s: float | None,
) -> None:
    """In pre-flight rigctl resets a latched e-stop (the latch left by an earlier run's exit): that reset undid a
    press made during pre-flight too, and the rig spun up as soon as the button was let go. Once the chain has read
    clear in this pre-flight, a press is a trip: the run ends in the safe state and the roller never turns."""
    faults = [{"at_s": 0.1, "kind": "estop", "time_base": "run", "duration_s": held_s}]
    path = tmp_path / "estop-in-preflight.yaml"
    path.write_text(yaml.safe_dump({"mu0": 0.4, "faults": faults}))
    res = run_lockstep(manoeuvre(), path)
    s = res.summary
    assert s["result"] == "fault" and s["phase"] == "safe", s
    assert s["trip"]["kind"] == "estop", s["trip"]
    assert s["trip_t_s"] < 0.12, s["trip_t_s"]
    assert max(abs(v) for v in res.loop.columns["roller_speed_mps"]) < 0.05
