"""One truth for the valve's time constant: every model of the valve inside the loop (the anti-skid's
context, the watchdog's tracking model, the safe state's pulse shaper) takes the rig config's
``plant.valve.time_constant_s``, none its own default (the safe state's shaper had 0.05 s of its own)."""

from __future__ import annotations

from rigctl.config import load_rig_config
from rigctl.control.loop import ControlLoop
from rigctl.control.manoeuvre import Manoeuvre
from rigctl.control.runner import RunOptions, run_manoeuvre


def test_every_valve_model_in_the_loop_takes_the_rig_configs_time_constant() -> None:
    rig = load_rig_config()
    tau_s = 0.08  # not any model's default (0.05)
    rig = rig.model_copy(
        update={
            "plant": rig.plant.model_copy(
                update={"valve": rig.plant.valve.model_copy(update={"time_constant_s": tau_s})}
            )
        }
    )
    m = Manoeuvre.model_validate(
        {"name": "tau", "v0_kmh": 30, "axle_load_t": 12, "spinup": {"settle_s": 0.2, "coast_s": 0.05}}
    )
    seen: list[ControlLoop] = []

    def first(lp: ControlLoop) -> None:
        if not seen:
            seen.append(lp)

    res = run_manoeuvre(m, rig, RunOptions(backend="sim", clock="lockstep", on_cycle=first))
    assert res.summary["result"] == "ok", res.summary.get("cause")
    loop = seen[0]
    assert loop.ctx.valve_time_constant_s == tau_s
    assert loop.wd.p.valve_time_constant_s == tau_s
    assert loop.safe.p.valve_tau_s == tau_s
