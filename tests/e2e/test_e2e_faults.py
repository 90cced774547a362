"""Every fault kind the simulated plant can inject ends in the safe state, with its cause reported, and the
safe command leaves in the very cycle the cause is detected (the issue asks within 3 cycles)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from rigctl.base.paths import sim_dir
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.runner import RunResult
from rigctl.sim.scenario import load_scenario

FAULT_SCENARIOS = sorted((sim_dir() / "scenarios").glob("fault-*.yaml"))

EXPECTED_CAUSE = {
    "sensor_dropout": ("stale",),
    "counter_reset": ("stale", "implausible", "invalid"),
    "frozen_value": ("frozen", "implausible"),
    "noise_burst": ("implausible",),
    "spike": ("implausible",),
    "stuck_valve": ("valve",),
    "slow_valve": ("valve",),
    "unknown_id_flood": ("unknown-ID flood",),
    "estop": ("e-stop",),
    "rogue_command": ("masquerade",),
    "rogue_estop_clear": ("counter fault",),
}


@pytest.mark.parametrize("path", FAULT_SCENARIOS, ids=[p.stem for p in FAULT_SCENARIOS])
def test_fault_ends_in_safe_state(
    path: object, run_lockstep: Callable[..., RunResult], manoeuvre: Callable[..., Manoeuvre]
) -> None:
    scenario = load_scenario(path)  # type: ignore[arg-type]
    fault = scenario.faults[0]
    res = run_lockstep(manoeuvre(antiskid={"enabled": True, "controller": "default"}), path)
    s = res.summary
    assert s["result"] == "fault" and s["exit_code"] == 1, s
    assert s["phase"] == "safe"
    assert any(word in s["cause"] for word in EXPECTED_CAUSE[fault.kind]), s["cause"]
    loop = res.loop
    assert loop.brake_start_s is not None and loop.trip_t_s is not None and loop.trip_cycle is not None
    assert loop.trip_t_s >= loop.brake_start_s + fault.at_s - 1e-9, "tripped before the fault"
    cols = {k: np.asarray(v) for k, v in loop.columns.items()}
    k = loop.trip_cycle
    assert cols["phase"][k] == "safe"
    assert cols["phase"][k - 1] != "safe"
    # the safe stop (docs/safety.md, "Safe stop by failure class"): never more than the fail-safe
    # pressure, and rigctl lets go only once the plant truly stands
    assert np.all(cols["pressure_cmd_bar"][k:] <= 3.0)
    assert res.plant_end is not None and abs(res.plant_end["roller_speed_mps"]) < 0.2, res.plant_end
    assert s["rest_confirmed"] or s["safe_state"]["estop_requested"], s["safe_state"]
    assert any(e.level == "error" and s["cause"] in e.text for e in loop.events)


@pytest.mark.parametrize("follow", [True, False], ids=["follow-check", "no-follow-check"])
def test_a_wheel_encoder_frozen_at_standstill_is_caught_in_the_spin_up(
    run_lockstep: Callable[..., RunResult],
    manoeuvre: Callable[..., Manoeuvre],
    tmp_path: object,
    follow: bool,
) -> None:
    """An encoder whose count froze while the rig stood (from pre-flight on) reads 0 m/s through the whole
    spin-up: it never jumps, so no frame-to-frame check sees it, and the wheel-lock check runs only while
    braking — it tripped one second into the brake, ~5 s after the wheel began to turn. With the brake released
    the roller drives the wheel, so a wheel that does not follow it trips in the spin-up; with that check off
    (``unbraked_follow_limit_s: 0``) the brake is reached, which is what this test guards against."""
    import dataclasses
    from pathlib import Path

    import yaml

    from rigctl.control.loop import ControlLoop

    path = Path(str(tmp_path)) / "frozen-wheel-preflight.yaml"
    fault = {"at_s": 0.05, "kind": "frozen_value", "target": "wheel_encoder", "time_base": "run"}
    path.write_text(yaml.safe_dump({"mu0": 0.4, "faults": [fault]}))
    seen: list[str] = []

    def on_cycle(loop: ControlLoop) -> None:
        if not follow and loop.wd.p.unbraked_follow_limit_s:
            loop.wd.p = dataclasses.replace(loop.wd.p, unbraked_follow_limit_s=0.0)
        seen.append(str(loop.seq.phase))

    res = run_lockstep(manoeuvre(), path, on_cycle=on_cycle)
    s = res.summary
    assert s["phase"] == "safe", s
    if follow:
        assert s["trip"]["kind"] == "implausible" and s["trip"]["source"] == "wheel_encoder", s["trip"]
        assert "brake" not in seen
    else:
        assert "brake" in seen
